//! The nalgebra (project) <-> glam (parry3d/rapier3d) boundary.

use crate::geometry::{Iso, Point, Vec3};
use parry3d::math::{Pose, Rotation, Vector};

/// A project point as a parry vector.
pub(crate) fn to_glam(p: &Point) -> Vector {
    Vector::new(p.x, p.y, p.z)
}

/// A project vector as a parry vector.
pub(crate) fn vec_to_glam(v: &Vec3) -> Vector {
    Vector::new(v.x, v.y, v.z)
}

/// A parry vector as a project point.
pub(crate) fn to_point(v: Vector) -> Point {
    Point::new(v.x, v.y, v.z)
}

/// A project isometry as a parry pose (unit quaternion `(i, j, k, w)` copied over).
pub(crate) fn to_pose(iso: &Iso) -> Pose {
    let q = iso.rotation.quaternion();
    let rot = Rotation::from_xyzw(q.i, q.j, q.k, q.w).normalize();
    Pose::from_parts(vec_to_glam(&iso.translation.vector), rot)
}

/// A parry pose as a project isometry.
pub(crate) fn to_iso(pose: &Pose) -> Iso {
    let q = pose.rotation;
    let uq = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q.w, q.x, q.y, q.z));
    Iso::from_parts(nalgebra::Translation3::new(pose.translation.x, pose.translation.y, pose.translation.z), uq)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pose_round_trip_moves_points_alike() {
        let iso = Iso::new(Vec3::new(0.1, -0.2, 0.3), Vec3::new(0.3, -0.5, 1.1));
        let pose = to_pose(&iso);
        let p = Point::new(0.4, 0.5, -0.6);
        let a = iso.transform_point(&p);
        let b = to_point(pose.transform_point(to_glam(&p)));
        assert!((a - b).norm() < 1e-5);
        let back = to_iso(&pose);
        assert!((back.transform_point(&p) - a).norm() < 1e-5);
    }
}
