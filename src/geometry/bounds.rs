//! Axis-aligned bounding boxes over point sets.

use super::{Point, Vec3};

/// Axis-aligned box `[min, max]` in world coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    pub min: Point,
    pub max: Point,
}

impl Aabb {
    /// The box of a point set; `None` when the set is empty.
    pub fn from_points<'a>(points: impl IntoIterator<Item = &'a Point>) -> Option<Aabb> {
        let mut it = points.into_iter();
        let first = *it.next()?;
        let mut b = Aabb { min: first, max: first };
        for p in it {
            b.min = b.min.inf(p);
            b.max = b.max.sup(p);
        }
        Some(b)
    }

    /// Edge lengths of the box.
    pub fn extents(&self) -> Vec3 {
        self.max - self.min
    }

    /// Centre of the box.
    pub fn center(&self) -> Point {
        nalgebra::center(&self.min, &self.max)
    }

}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_of_points_spans_them() {
        let pts = [Point::new(0.0, 1.0, 2.0), Point::new(-1.0, 3.0, 0.5)];
        let b = Aabb::from_points(&pts).unwrap();
        assert_eq!(b.min, Point::new(-1.0, 1.0, 0.5));
        assert_eq!(b.max, Point::new(0.0, 3.0, 2.0));
        assert_eq!(b.extents(), Vec3::new(1.0, 2.0, 1.5));
        assert!(Aabb::from_points(&[]).is_none());
    }
}
