//! The text-embedding guidance loss: `ℓ(x) = 1 - cos(ψ(shapes, x), e_goal)` (thesis eq. 3.7),
//! a [`GuidanceLoss`] like the relational one, so Universal Guidance uses it unchanged.

use super::network::{TextMapConfig, TextMapper};
use super::TextMapError;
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
    /// Binds ψ to `n` centred object clouds (`object_points`: `n × P × 3` values as prepared for
    /// the pose model, scene order = the sampler's pose order) and a goal embedding
    /// (normalised here); the point count and embedding width must match ψ's config.
    pub fn new(mapper: TextMapper, config: &TextMapConfig, object_points: &[f32], n: usize, goal_embedding: &[f32]) -> Result<TextGoalLoss, TextMapError> {
        let device = mapper.device();
        let dim = goal_embedding.len();
        if dim != config.embedding_dim {
            return Err(TextMapError::Config(format!("ψ maps into {} dimensions but the goal embedding has {dim}", config.embedding_dim)));
        }
        let p = config.points_per_object;
        if n == 0 || object_points.len() != n * p * 3 {
            return Err(TextMapError::Config(format!("ψ expects {p} points for each of {n} objects, got {} values", object_points.len())));
        }
        let norm: f32 = goal_embedding.iter().map(|v| v * v).sum::<f32>().sqrt();
        if !(norm.is_finite() && norm > 0.0) {
            return Err(TextMapError::Embed("the goal embedding is zero or not finite".into()));
        }
        let clouds = Tensor::<3>::from_data(TensorData::new(object_points.to_vec(), [n, p, 3]), &device);
        let shapes = mapper.shape_tokens(clouds).detach();
        let goal = Tensor::<1>::from_data(TensorData::new(goal_embedding.iter().map(|v| v / norm).collect::<Vec<f32>>(), [dim]), &device);
        Ok(TextGoalLoss { mapper, shapes, goal })
    }

    /// `cos(ψ(x), e_goal)` per candidate `[B]` (ψ is unit, so a dot product); `x0` holds the
    /// poses of the `n` objects given to [`TextGoalLoss::new`].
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
