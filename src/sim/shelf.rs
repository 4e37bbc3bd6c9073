//! Procedural shelves, varied per seed.
//!
//! World placement (REP-103, metres): the robot stands at the origin looking along +x. The
//! boards' front edges are at `x = SHELF_FRONT_X` (0.5 m), the shelf extends to
//! `x = SHELF_FRONT_X + depth`, it is centred on `y = 0`, and it stands on the floor `z = 0`.
//! The side walls are outside the boards' usable rectangle `y ∈ [-width/2, width/2]`, the
//! optional back wall behind `x = SHELF_FRONT_X + depth`. Every board's top face is free from
//! its front edge to the back (wall), between the side walls, up to the board (or top panel)
//! above it; an open top board gets `OPEN_TOP_CLEARANCE` of headroom.

use crate::geometry::convert::to_pose;
use crate::geometry::{Board, Iso, Point, Vec3};
use nalgebra::{Translation3, UnitQuaternion};
use parry3d::math::{Pose, Vector};
use parry3d::shape::Cuboid;
use rand::Rng;
use serde::{Deserialize, Serialize};

/// x of the boards' front edges (m).
pub const SHELF_FRONT_X: f32 = 0.5;
/// Usable width range (between the side walls).
pub const WIDTH_RANGE: (f32, f32) = (0.6, 1.2);
/// Board depth range.
pub const DEPTH_RANGE: (f32, f32) = (0.25, 0.45);
/// Number of boards objects stand on.
pub const BOARD_COUNT_RANGE: (usize, usize) = (2, 4);
/// Vertical spacing between consecutive board tops.
pub const SPACING_RANGE: (f32, f32) = (0.25, 0.45);
/// Board thickness range.
pub const THICKNESS_RANGE: (f32, f32) = (0.015, 0.03);
/// Wall (side, back, top) thickness range.
pub const WALL_RANGE: (f32, f32) = (0.012, 0.025);
/// Height of the lowest board's top face above the floor.
pub const BASE_HEIGHT_RANGE: (f32, f32) = (0.05, 0.35);
/// Probability that the shelf has a back wall.
pub const BACK_WALL_PROBABILITY: f64 = 0.7;
/// Probability that the shelf has a top panel above the top board.
pub const TOP_PANEL_PROBABILITY: f64 = 0.6;
/// Headroom of the top board when there is no top panel.
pub const OPEN_TOP_CLEARANCE: f32 = 0.45;

/// One solid box of the shelf (board, wall or panel) in the world frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ShelfBox {
    /// What it is: `board_<i>`, `side_left`, `side_right`, `back`, `top`.
    pub name: String,
    /// Centre (world frame).
    pub center: [f32; 3],
    /// Half edge lengths along the box's own axes.
    pub half_extents: [f32; 3],
    /// Rotation of the box (world from box) as a quaternion `[x, y, z, w]`.
    pub rotation_xyzw: [f32; 4],
}

impl ShelfBox {
    fn axis_aligned(name: String, min: [f32; 3], max: [f32; 3]) -> ShelfBox {
        ShelfBox {
            name,
            center: [(min[0] + max[0]) / 2.0, (min[1] + max[1]) / 2.0, (min[2] + max[2]) / 2.0],
            half_extents: [(max[0] - min[0]) / 2.0, (max[1] - min[1]) / 2.0, (max[2] - min[2]) / 2.0],
            rotation_xyzw: [0.0, 0.0, 0.0, 1.0],
        }
    }

    /// The box's pose (world from box).
    pub fn iso(&self) -> Iso {
        let [x, y, z, w] = self.rotation_xyzw;
        let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z));
        Iso::from_parts(Translation3::new(self.center[0], self.center[1], self.center[2]), q)
    }

    /// parry pose and cuboid of the box.
    pub fn collider(&self) -> (Pose, Cuboid) {
        let h = self.half_extents;
        (to_pose(&self.iso()), Cuboid::new(Vector::new(h[0], h[1], h[2])))
    }
}

/// A shelf: its boxes and the boards objects stand on (bottom first).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Shelf {
    /// Usable width between the side walls (m).
    pub width: f32,
    /// Board depth (m).
    pub depth: f32,
    /// Support boards, bottom first.
    pub boards: Vec<Board>,
    /// All solid boxes (boards, side walls, optional back wall and top panel).
    pub boxes: Vec<ShelfBox>,
}

impl Shelf {
    /// A random shelf (all dimensions from the ranges above).
    pub fn random<R: Rng + ?Sized>(rng: &mut R) -> Shelf {
        let width = rng.random_range(WIDTH_RANGE.0..=WIDTH_RANGE.1);
        let depth = rng.random_range(DEPTH_RANGE.0..=DEPTH_RANGE.1);
        let n = rng.random_range(BOARD_COUNT_RANGE.0..=BOARD_COUNT_RANGE.1);
        let thick = rng.random_range(THICKNESS_RANGE.0..=THICKNESS_RANGE.1);
        let wall = rng.random_range(WALL_RANGE.0..=WALL_RANGE.1);
        let base = rng.random_range(BASE_HEIGHT_RANGE.0..=BASE_HEIGHT_RANGE.1);
        let back = rng.random_bool(BACK_WALL_PROBABILITY);
        let top = rng.random_bool(TOP_PANEL_PROBABILITY);
        let mut tops = vec![base];
        for _ in 1..n {
            let last = tops[tops.len() - 1];
            tops.push(last + rng.random_range(SPACING_RANGE.0..=SPACING_RANGE.1));
        }
        let top_panel_z = if top { Some(tops[n - 1] + rng.random_range(SPACING_RANGE.0..=SPACING_RANGE.1)) } else { None };
        Shelf::build(width, depth, &tops, thick, wall, back, top_panel_z)
    }

    /// A shelf from explicit dimensions: board top heights (ascending), board and wall
    /// thickness, back wall, and the top panel's top height (if any).
    pub fn build(width: f32, depth: f32, tops: &[f32], thick: f32, wall: f32, back: bool, top_panel_z: Option<f32>) -> Shelf {
        let (x0, x1) = (SHELF_FRONT_X, SHELF_FRONT_X + depth);
        let (y0, y1) = (-width / 2.0, width / 2.0);
        let mut boxes = Vec::new();
        let mut boards = Vec::new();
        for (i, &z) in tops.iter().enumerate() {
            boxes.push(ShelfBox::axis_aligned(format!("board_{i}"), [x0, y0, z - thick], [x1, y1, z]));
            let ceiling = match tops.get(i + 1) {
                Some(&next) => next - thick,
                None => match top_panel_z {
                    Some(tz) => tz - thick,
                    None => z + OPEN_TOP_CLEARANCE,
                },
            };
            boards.push(Board { top_z: z, min_xy: [x0, y0], max_xy: [x1, y1], clearance: ceiling - z });
        }
        let last_top = tops.last().copied().unwrap_or(0.0);
        let height = match top_panel_z {
            Some(tz) => {
                boxes.push(ShelfBox::axis_aligned("top".into(), [x0, y0, tz - thick], [x1, y1, tz]));
                tz
            }
            // Open top: the side walls rise a little above the top board.
            None => last_top + SPACING_RANGE.0,
        };
        let back_x = if back { x1 + wall } else { x1 };
        boxes.push(ShelfBox::axis_aligned("side_left".into(), [x0, y1, 0.0], [back_x, y1 + wall, height]));
        boxes.push(ShelfBox::axis_aligned("side_right".into(), [x0, y0 - wall, 0.0], [back_x, y0, height]));
        if back {
            boxes.push(ShelfBox::axis_aligned("back".into(), [x1, y0, 0.0], [x1 + wall, y1, height]));
        }
        Shelf { width, depth, boards, boxes }
    }

    /// Axis-aligned bounds of all boxes `(min, max)`.
    pub fn bounds(&self) -> (Point, Point) {
        let mut lo = Point::new(f32::INFINITY, f32::INFINITY, f32::INFINITY);
        let mut hi = Point::new(f32::NEG_INFINITY, f32::NEG_INFINITY, f32::NEG_INFINITY);
        for b in &self.boxes {
            let c = Vec3::from(b.center);
            let h = Vec3::from(b.half_extents);
            lo = lo.inf(&Point::from(c - h));
            hi = hi.sup(&Point::from(c + h));
        }
        (lo, hi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn random_shelves_respect_ranges_and_seed() {
        for seed in 0..50 {
            let s = Shelf::random(&mut ChaCha8Rng::seed_from_u64(seed));
            assert_eq!(s, Shelf::random(&mut ChaCha8Rng::seed_from_u64(seed)));
            assert!((WIDTH_RANGE.0..=WIDTH_RANGE.1).contains(&s.width));
            assert!((DEPTH_RANGE.0..=DEPTH_RANGE.1).contains(&s.depth));
            assert!((2..=4).contains(&s.boards.len()));
            for w in s.boards.windows(2) {
                let gap = w[1].top_z - w[0].top_z;
                assert!((0.25..=0.45 + 1e-6).contains(&gap));
                assert!(w[0].clearance < gap && w[0].clearance > 0.2);
            }
            assert!(s.boxes.iter().any(|b| b.name == "side_left") && s.boxes.iter().any(|b| b.name == "side_right"));
            let (lo, hi) = s.bounds();
            assert!(lo.x >= SHELF_FRONT_X - 1e-6 && lo.z >= 0.0 && hi.y > 0.3);
        }
    }

    #[test]
    fn boards_are_free_of_other_boxes() {
        let s = Shelf::random(&mut ChaCha8Rng::seed_from_u64(3));
        // A point just above each board's centre lies in no box.
        for b in &s.boards {
            let p = Vec3::new((b.min_xy[0] + b.max_xy[0]) / 2.0, 0.0, b.top_z + 0.01);
            for bx in &s.boxes {
                let d = (p - Vec3::from(bx.center)).abs() - Vec3::from(bx.half_extents);
                assert!(d.max() > 0.0, "{} holds a point above a board", bx.name);
            }
        }
    }
}
