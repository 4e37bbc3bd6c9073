//! Universal Guidance (Bansal et al., 2023) over any [`GuidanceLoss`] (in progress).

use burn::tensor::Tensor;

/// A differentiable per-candidate loss on clean normalised poses.
pub trait GuidanceLoss {
    /// Loss `[B]` (>= 0) of clean normalised poses `x0` `[B, N, 9]`; differentiable in `x0`.
    fn loss(&self, x0: Tensor<3>) -> Tensor<1>;
}
