//! [`Hold`]: the objects a sampler keeps fixed, applied after every step.

use super::POSE_DIM;
use burn::tensor::{Device, Tensor, TensorData};
use thiserror::Error;

/// Moved flags and poses of different lengths.
#[derive(Debug, Error, Clone, PartialEq, Eq)]
#[error("{flags} moved flags but {poses} poses")]
pub struct HoldShapeError {
    /// Number of moved flags.
    pub flags: usize,
    /// Number of poses.
    pub poses: usize,
}

/// Fixed objects: `moved` `[B, N, 1]` (1 = sampled, 0 = held) and their poses `[B, N, 9]`.
#[derive(Clone, Debug)]
pub struct Hold {
    /// 1 for objects the sampler moves, 0 for held ones, `[B, N, 1]`.
    pub moved: Tensor<3>,
    /// Poses of the held objects (normalised), `[B, N, 9]`.
    pub poses: Tensor<3>,
}

impl Hold {
    /// Hold from per-object flags and one `[N, 9]` pose set, broadcast to `batch` candidates.
    pub fn new(moved: &[bool], poses: &[[f32; POSE_DIM]], batch: usize, device: &Device) -> Result<Hold, HoldShapeError> {
        let n = moved.len();
        if poses.len() != n {
            return Err(HoldShapeError { flags: n, poses: poses.len() });
        }
        let m: Vec<f32> = (0..batch).flat_map(|_| moved.iter().map(|&f| if f { 1.0 } else { 0.0 })).collect();
        let p: Vec<f32> = (0..batch).flat_map(|_| poses.iter().flatten().copied()).collect();
        Ok(Hold {
            moved: Tensor::from_data(TensorData::new(m, [batch, n, 1]), device),
            poses: Tensor::from_data(TensorData::new(p, [batch, n, POSE_DIM]), device),
        })
    }

    /// `x ⊙ moved + poses ⊙ (1 - moved)`.
    pub fn apply(&self, x: Tensor<3>) -> Tensor<3> {
        let keep = self.moved.clone().neg().add_scalar(1.0);
        x * self.moved.clone() + self.poses.clone() * keep
    }

    /// Zeroes the rows of held objects (for gradients and Δ).
    pub fn mask_moved(&self, g: Tensor<3>) -> Tensor<3> {
        g * self.moved.clone()
    }
}

