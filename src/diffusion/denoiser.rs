//! The network interface the samplers and guidance see: any model that, given noisy poses
//! of a batch of candidate arrangements of one scene, predicts noise (DDPM) or velocity (flow).
//!
//! Shapes: `x_t` is `[B, N, 9]` (B candidates, N objects, normalised 9-D poses), `level` is `[B]`
//! (DDPM: the integer step `t` in `1..=T` as a float; flow: `t ∈ [0, 1]`). The scene (shape and
//! environment encodings, moved/fixed mask) is bound into the implementor once per scene.
//! When `x_t` is tracked by autodiff, the prediction is differentiable with respect to it.

use burn::tensor::Tensor;

/// What the network predicts.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Objective {
    /// Noise prediction with a discrete cosine schedule of `T` steps.
    Ddpm,
    /// Rectified-flow velocity `v = eps - x0`, continuous `t ∈ [0, 1]`.
    Flow,
}

/// A denoising network bound to one scene.
pub trait Denoiser {
    /// Noise (DDPM) or velocity (flow) for noisy poses `x_t` `[B, N, 9]` at `level` `[B]`.
    fn predict(&self, x_t: Tensor<3>, level: Tensor<1>) -> Tensor<3>;
    /// Which objective the network was trained with.
    fn objective(&self) -> Objective;
    /// DDPM's number of training steps T (ignored for flow).
    fn train_steps(&self) -> usize;
}
