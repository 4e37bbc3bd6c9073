//! Pose normalisation shared by training, sampling and guidance.
//!
//! Translations are mapped by the environment's axis-aligned bounds into roughly `[-1, 1]`:
//! `t_n = (t - c) / h`, with `c` the centre of the environment AABB and `h` its half-extent
//! per axis (floored at [`MIN_HALF_EXTENT`]). The rotation part (two rotation columns, already
//! unit length) is left unchanged, so a normalised pose is `[t_n (3), r1 (3), r2 (3)]`.

use super::ModelError;
use crate::geometry::{Aabb, Point, Pose9};
use serde::{Deserialize, Serialize};

/// Smallest half-extent (metres) used per axis, so flat or tiny environments stay invertible.
pub const MIN_HALF_EXTENT: f32 = 0.05;

/// Maps world-frame poses to the network's normalised pose space and back.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PoseNormalizer {
    /// Centre `c` of the environment bounds (world, metres).
    pub center: [f32; 3],
    /// Half-extent `h` per axis (metres, at least [`MIN_HALF_EXTENT`]).
    pub half_extent: [f32; 3],
}

impl PoseNormalizer {
    /// Normaliser from explicit bounds.
    pub fn from_aabb(bounds: &Aabb) -> PoseNormalizer {
        let c = bounds.center();
        let e = bounds.extents() * 0.5;
        PoseNormalizer {
            center: [c.x, c.y, c.z],
            half_extent: [e.x.max(MIN_HALF_EXTENT), e.y.max(MIN_HALF_EXTENT), e.z.max(MIN_HALF_EXTENT)],
        }
    }

    /// Normaliser from the environment cloud; errors when the cloud is empty or not finite.
    pub fn from_env_points(points: &[Point]) -> Result<PoseNormalizer, ModelError> {
        if points.iter().any(|p| !p.coords.iter().all(|v| v.is_finite())) {
            return Err(ModelError::InvalidInput("environment cloud has non-finite coordinates".into()));
        }
        let bounds = Aabb::from_points(points)
            .ok_or_else(|| ModelError::InvalidInput("environment cloud is empty".into()))?;
        Ok(PoseNormalizer::from_aabb(&bounds))
    }

    /// World point -> normalised coordinates `(p - c) / h`.
    pub fn point_to_normalized(&self, p: &Point) -> [f32; 3] {
        [
            (p.x - self.center[0]) / self.half_extent[0],
            (p.y - self.center[1]) / self.half_extent[1],
            (p.z - self.center[2]) / self.half_extent[2],
        ]
    }

    /// Normalised coordinates -> world point `c + h ⊙ n`.
    pub fn point_to_world(&self, n: &[f32; 3]) -> Point {
        Point::new(
            self.center[0] + self.half_extent[0] * n[0],
            self.center[1] + self.half_extent[1] * n[1],
            self.center[2] + self.half_extent[2] * n[2],
        )
    }

    /// World pose -> normalised 9-vector (translation normalised, rotation columns unchanged).
    pub fn to_normalized(&self, pose: &Pose9) -> [f32; 9] {
        let mut out = pose.0;
        let t = self.point_to_normalized(&Point::from(pose.translation()));
        out[..3].copy_from_slice(&t);
        out
    }

    /// Normalised 9-vector -> world pose (rotation columns passed through; Gram-Schmidt is
    /// applied when the pose is turned into a rotation, see [`Pose9::rotation`]).
    pub fn to_world(&self, v: &[f32; 9]) -> Pose9 {
        let t = self.point_to_world(&[v[0], v[1], v[2]]);
        let mut out = *v;
        out[..3].copy_from_slice(&[t.x, t.y, t.z]);
        Pose9(out)
    }

}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Rotation3;

    #[test]
    fn normalizer_maps_bounds_to_unit_box_and_round_trips() {
        let env = [Point::new(0.2, -0.5, 0.0), Point::new(0.6, 0.5, 1.2)];
        let n = PoseNormalizer::from_env_points(&env).unwrap();
        let lo = n.point_to_normalized(&env[0]);
        assert!(lo.iter().all(|v| (v + 1.0).abs() < 1e-6));
        let hi = n.point_to_normalized(&env[1]);
        assert!(hi.iter().all(|v| (v - 1.0).abs() < 1e-6));
        let pose = Pose9::from_rt(&Rotation3::from_euler_angles(0.1, 0.2, 0.3), &crate::geometry::Vec3::new(0.3, 0.1, 0.4));
        let back = n.to_world(&n.to_normalized(&pose));
        for (a, b) in back.0.iter().zip(pose.0.iter()) {
            assert!((a - b).abs() < 1e-6);
        }
    }

    #[test]
    fn degenerate_environment_is_floored_or_rejected() {
        let flat = [Point::new(0.0, 0.0, 0.0), Point::new(1.0, 1.0, 0.0)];
        let n = PoseNormalizer::from_env_points(&flat).unwrap();
        assert_eq!(n.half_extent[2], MIN_HALF_EXTENT);
        assert!(PoseNormalizer::from_env_points(&[]).is_err());
        assert!(PoseNormalizer::from_env_points(&[Point::new(f32::NAN, 0.0, 0.0)]).is_err());
    }
}
