//! The text-embedding guidance loss: `ℓ(x) = 1 - cos(ψ(shapes, x), e_goal)` (thesis eq. 3.7),
//! a [`GuidanceLoss`] like the relational one, so Universal Guidance uses it unchanged.

use super::network::TextMapper;
use crate::guidance::GuidanceLoss;
use burn::prelude::*;

/// ψ bound to one scene's object clouds and one goal embedding.
pub struct TextGoalLoss {
    mapper: TextMapper,
    /// Shape tokens `[N, d]`, computed once (constant during sampling).
    shapes: Tensor<2>,
    /// Unit goal embedding `[E]`.
    goal: Tensor<1>,
}

impl TextGoalLoss {
    /// Binds ψ to centred object clouds `[N, P, 3]` (scene order, as the sampler's poses) and
    /// a goal embedding (normalised here).
    pub fn new(mapper: TextMapper, clouds: Tensor<3>, goal_embedding: &[f32]) -> Result<TextGoalLoss, String> {
        let device = mapper.device();
        let dim = goal_embedding.len();
        let norm: f32 = goal_embedding.iter().map(|v| v * v).sum::<f32>().sqrt();
        if !(norm.is_finite() && norm > 0.0) {
            return Err("the goal embedding is zero or not finite".into());
        }
        let shapes = mapper.shape_tokens(clouds).detach();
        let goal = Tensor::<1>::from_data(TensorData::new(goal_embedding.iter().map(|v| v / norm).collect::<Vec<f32>>(), [dim]), &device);
        Ok(TextGoalLoss { mapper, shapes, goal })
    }

    /// `cos(ψ(x), e_goal)` per candidate `[B]` (ψ is unit, so a dot product).
    pub fn similarity(&self, x0: Tensor<3>) -> Tensor<1> {
        let [b, n, _] = x0.dims();
        let d = self.shapes.dims()[1];
        let e = self.goal.dims()[0];
        let shapes = self.shapes.clone().reshape([1, n, d]).expand([b, n, d]);
        let mask = Tensor::<2>::ones([b, n], &x0.device());
        let psi = self.mapper.forward(shapes, x0, mask);
        (psi * self.goal.clone().reshape([1, e]).expand([b, e])).sum_dim(1).reshape([b])
    }
}

impl GuidanceLoss for TextGoalLoss {
    fn loss(&self, x0: Tensor<3>) -> Tensor<1> {
        self.similarity(x0).neg().add_scalar(1.0)
    }
}
