//! The 9-D pose vector (docs/architecture.md): translation (3) followed by the first two
//! columns of the rotation matrix (6). The rotation is recovered by Gram-Schmidt:
//! `b1 = a1/|a1|`, `b2 = (a2 - (b1·a2) b1)/|..|`, `b3 = b1 × b2`.
//!
//! The transform contract (implemented once, here): an object's pose relative to its observed,
//! centred cloud. With observed points `p`, centroid `c`, rotation `R` and target centre `t`,
//! target points are `R (p - c) + t`, i.e. the world-frame matrix `T = [R | t - R c]`.

use super::{Iso, Point, Vec3};
use nalgebra::{Matrix3, Matrix4, Rotation3, Translation3, UnitQuaternion};

/// Below this norm a rotation column is treated as degenerate.
pub const DEGENERATE_NORM: f32 = 1e-6;

/// A pose as translation + 6-D rotation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose9(pub [f32; 9]);

impl Pose9 {
    /// Pose with rotation `rot` and translation `t`.
    pub fn from_rt(rot: &Rotation3<f32>, t: &Vec3) -> Pose9 {
        let m = rot.matrix();
        Pose9([t.x, t.y, t.z, m[(0, 0)], m[(1, 0)], m[(2, 0)], m[(0, 1)], m[(1, 1)], m[(2, 1)]])
    }

    /// Translation part.
    pub fn translation(&self) -> Vec3 {
        Vec3::new(self.0[0], self.0[1], self.0[2])
    }

    /// Rotation recovered by Gram-Schmidt (degenerate columns fall back to a valid frame).
    pub fn rotation(&self) -> Rotation3<f32> {
        let a1 = Vec3::new(self.0[3], self.0[4], self.0[5]);
        let a2 = Vec3::new(self.0[6], self.0[7], self.0[8]);
        gram_schmidt(&a1, &a2)
    }

    /// The rigid transform of this pose.
    pub fn to_iso(&self) -> Iso {
        Iso::from_parts(
            Translation3::from(self.translation()),
            UnitQuaternion::from_rotation_matrix(&self.rotation()),
        )
    }
}

/// Orthonormal frame from two (possibly non-orthogonal, possibly degenerate) columns.
pub fn gram_schmidt(a1: &Vec3, a2: &Vec3) -> Rotation3<f32> {
    let b1 = if a1.norm() > DEGENERATE_NORM { a1.normalize() } else { Vec3::x() };
    let mut u2 = a2 - b1 * b1.dot(a2);
    if u2.norm() <= DEGENERATE_NORM {
        // a2 parallel to a1 (or zero): take any vector orthogonal to b1.
        let helper = if b1.x.abs() < 0.9 { Vec3::x() } else { Vec3::y() };
        u2 = helper - b1 * b1.dot(&helper);
    }
    let b2 = u2.normalize();
    let b3 = b1.cross(&b2);
    Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[b1, b2, b3]))
}

/// World-frame matrix `T = [R | t - R c]` moving an observed cloud with centroid `c` so that
/// its centre lands at `t` rotated by `R` (the transform contract of docs/architecture.md).
pub fn observed_to_target(centroid: &Point, rot: &Rotation3<f32>, target_center: &Point) -> Matrix4<f32> {
    let t = target_center.coords - rot * centroid.coords;
    let iso = Iso::from_parts(Translation3::from(t), UnitQuaternion::from_rotation_matrix(rot));
    iso.to_homogeneous()
}

/// Row-major 4x4 array of a matrix (the JSON form).
pub fn matrix_rows(m: &Matrix4<f32>) -> [[f32; 4]; 4] {
    let mut out = [[0.0; 4]; 4];
    for (r, row) in out.iter_mut().enumerate() {
        for (c, v) in row.iter_mut().enumerate() {
            *v = m[(r, c)];
        }
    }
    out
}

/// Matrix from a row-major 4x4 array.
pub fn matrix_from_rows(rows: &[[f32; 4]; 4]) -> Matrix4<f32> {
    Matrix4::from_fn(|r, c| rows[r][c])
}

/// The isometry of a homogeneous rigid matrix (rotation re-orthonormalised).
pub fn iso_from_matrix(m: &Matrix4<f32>) -> Iso {
    let r = m.fixed_view::<3, 3>(0, 0).into_owned();
    let a1 = r.column(0).into_owned();
    let a2 = r.column(1).into_owned();
    let rot = gram_schmidt(&a1, &a2);
    Iso::from_parts(
        Translation3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]),
        UnitQuaternion::from_rotation_matrix(&rot),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_pose9_iso() {
        let rot = Rotation3::from_euler_angles(0.3, -1.2, 2.0);
        let t = Vec3::new(0.1, -0.2, 0.7);
        let p = Pose9::from_rt(&rot, &t);
        let back = p.to_iso();
        assert!((back.translation.vector - t).norm() < 1e-6);
        assert!(back.rotation.to_rotation_matrix().matrix().relative_eq(rot.matrix(), 1e-5, 1e-5));
    }

    #[test]
    fn gram_schmidt_handles_degenerate_columns() {
        for (a1, a2) in [
            (Vec3::zeros(), Vec3::zeros()),
            (Vec3::new(1.0, 0.0, 0.0), Vec3::new(2.0, 0.0, 0.0)),
            (Vec3::new(0.0, 0.0, 3.0), Vec3::zeros()),
        ] {
            let r = gram_schmidt(&a1, &a2);
            let m = r.matrix();
            assert!((m.transpose() * m - Matrix3::identity()).norm() < 1e-5);
            assert!((m.determinant() - 1.0).abs() < 1e-5);
        }
    }

    #[test]
    fn observed_to_target_moves_centroid() {
        let c = Point::new(1.0, 2.0, 3.0);
        let rot = Rotation3::from_euler_angles(0.0, 0.0, 0.5);
        let tgt = Point::new(-1.0, 0.0, 0.2);
        let m = observed_to_target(&c, &rot, &tgt);
        let moved = m.transform_point(&c);
        assert!((moved - tgt).norm() < 1e-6);
        let back = matrix_from_rows(&matrix_rows(&m));
        assert_eq!(back, m);
        let iso = iso_from_matrix(&m);
        assert!((iso.to_homogeneous() - m).norm() < 1e-5);
    }
}
