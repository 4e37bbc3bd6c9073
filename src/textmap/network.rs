//! ψ: object shapes and poses -> a unit vector in a text-embedding space (thesis eq. 3.6).
//!
//! Token per object: `h0 = W_s·PointNet(cloud) + MLP_p(x)` (x: normalised 9-D pose), then per
//! block (pre-norm) `h += SelfAttn(LN h)` (padding masked), `h += FFN(LN h)`; the arrangement
//! vector is the masked mean `ḡ = Σ_n m_n h_n / Σ_n m_n`, and `ψ = W_o·LN(ḡ) / ‖W_o·LN(ḡ)‖`.
//! Nothing here knows which embedder produced the targets: only their width
//! ([`TextMapConfig::embedding_dim`]) and name are recorded.

use crate::model::network::{Attention, Mlp, PointNet};
use burn::nn::{LayerNorm, LayerNormConfig, Linear, LinearConfig};
use burn::prelude::*;
use serde::{Deserialize, Serialize};

/// Smallest norm divided by when normalising ψ.
pub const MIN_OUTPUT_NORM: f32 = 1.0e-6;
/// Smallest object count divided by in the mean pooling (an all-padding row pools to zero).
pub const MIN_POOL_OBJECTS: f32 = 1.0;

/// Architecture of ψ (stored as JSON next to the weights).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TextMapConfig {
    /// Token width.
    pub d_model: usize,
    /// Self-attention blocks.
    pub layers: usize,
    /// Attention heads.
    pub heads: usize,
    /// FFN hidden width.
    pub ffn_hidden: usize,
    /// PointNet widths of the shape encoder.
    pub shape_widths: Vec<usize>,
    /// Points per object cloud (must match the scene preparation, see `PreparedScene`).
    pub points_per_object: usize,
    /// Width of the text embedding ψ maps into (384 for MiniLM).
    pub embedding_dim: usize,
    /// Which text embedder produced the training targets (informational, e.g. `all-MiniLM-L6-v2`).
    pub embedder: String,
}

impl TextMapConfig {
    /// The shipped size: d=128, 3 blocks.
    pub fn default_for(embedding_dim: usize, embedder: &str) -> TextMapConfig {
        TextMapConfig { d_model: 128, layers: 3, heads: 4, ffn_hidden: 256, shape_widths: vec![64, 128, 256], points_per_object: 256, embedding_dim, embedder: embedder.into() }
    }

    /// A tiny size for tests.
    pub fn tiny(embedding_dim: usize) -> TextMapConfig {
        TextMapConfig { d_model: 16, layers: 1, heads: 2, ffn_hidden: 32, shape_widths: vec![8, 16], points_per_object: 256, embedding_dim, embedder: "test".into() }
    }

    /// Checks sizes (positive, heads divide the width).
    pub fn validate(&self) -> Result<(), String> {
        if [self.d_model, self.layers, self.heads, self.ffn_hidden, self.points_per_object, self.embedding_dim].contains(&0) || self.shape_widths.is_empty() || self.shape_widths.contains(&0) {
            return Err("every size of the text-map config must be positive".into());
        }
        if self.d_model % self.heads != 0 {
            return Err(format!("d_model {} is not divisible by heads {}", self.d_model, self.heads));
        }
        Ok(())
    }
}

/// One pre-norm self-attention + FFN block.
#[derive(Module, Debug)]
pub struct SetBlock {
    norm_attn: LayerNorm,
    attn: Attention,
    norm_ffn: LayerNorm,
    ffn: Mlp,
}

/// The map ψ (see the module docs).
#[derive(Module, Debug)]
pub struct TextMapper {
    shape_encoder: PointNet,
    shape_proj: Linear,
    pose_mlp: Mlp,
    blocks: Vec<SetBlock>,
    out_norm: LayerNorm,
    head: Linear,
}

impl TextMapper {
    /// A freshly initialised ψ (parameters from the device RNG; seed it first).
    pub fn new(config: &TextMapConfig, device: &Device) -> TextMapper {
        let d = config.d_model;
        let shape_dim = *config.shape_widths.last().unwrap_or(&d);
        TextMapper {
            shape_encoder: PointNet::new(&config.shape_widths, device),
            shape_proj: LinearConfig::new(shape_dim, d).init(device),
            pose_mlp: Mlp::new(9, d, d, device),
            blocks: (0..config.layers)
                .map(|_| SetBlock {
                    norm_attn: LayerNormConfig::new(d).init(device),
                    attn: Attention::new(d, config.heads, device),
                    norm_ffn: LayerNormConfig::new(d).init(device),
                    ffn: Mlp::new(d, config.ffn_hidden, d, device),
                })
                .collect(),
            out_norm: LayerNormConfig::new(d).init(device),
            head: LinearConfig::new(d, config.embedding_dim).init(device),
        }
    }

    /// Device of the parameters.
    pub fn device(&self) -> Device {
        self.head.weight.val().device()
    }

    /// Shape tokens `[R, d]` of `R` centred clouds `[R, P, 3]` (computed once per scene).
    pub fn shape_tokens(&self, clouds: Tensor<3>) -> Tensor<2> {
        let feats = self.shape_encoder.forward(clouds); // [R, 1, F]
        let [r, _, f] = feats.dims();
        self.shape_proj.forward(feats.reshape([r, f]))
    }

    /// ψ of poses `x` `[B, N, 9]` with shape tokens `[B, N, d]` and object mask `[B, N]`
    /// (1 real, 0 padding): unit vectors `[B, E]`.
    pub fn forward(&self, shapes: Tensor<3>, x: Tensor<3>, mask: Tensor<2>) -> Tensor<2> {
        let [b, n, d] = shapes.dims();
        let bias = mask.clone().ones_like().sub(mask.clone()).mul_scalar(crate::model::scene::PAD_BIAS);
        let mut h = shapes + self.pose_mlp.forward(x);
        for block in &self.blocks {
            h = h.clone() + block.attn.self_attention(block.norm_attn.forward(h.clone()), Some(bias.clone()));
            h = h.clone() + block.ffn.forward(block.norm_ffn.forward(h));
        }
        let m = mask.reshape([b, n, 1]);
        let pooled = (h * m.clone().expand([b, n, d])).sum_dim(1).reshape([b, d]) / m.sum_dim(1).reshape([b, 1]).clamp_min(MIN_POOL_OBJECTS).expand([b, d]);
        let y = self.head.forward(self.out_norm.forward(pooled));
        let e = y.dims()[1];
        let norm = y.clone().powi_scalar(2).sum_dim(1).sqrt().clamp_min(MIN_OUTPUT_NORM);
        y / norm.expand([b, e])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outputs_are_unit_and_ignore_padding() {
        let device = Device::flex();
        device.seed(1);
        let cfg = TextMapConfig::tiny(8);
        let m = TextMapper::new(&cfg, &device);
        let clouds = Tensor::<3>::random([2, 16, 3], burn::tensor::Distribution::Normal(0.0, 1.0), &device);
        let tokens = m.shape_tokens(clouds); // [2, d]
        let x = Tensor::<3>::random([1, 2, 9], burn::tensor::Distribution::Normal(0.0, 0.5), &device);
        let two = m.forward(tokens.clone().reshape([1, 2, 16]), x.clone(), Tensor::ones([1, 2], &device));
        let v: Vec<f32> = two.into_data().iter::<f32>().collect();
        let norm: f32 = v.iter().map(|a| a * a).sum::<f32>().sqrt();
        assert!((norm - 1.0).abs() < 1e-4);
        // object 1 as padding == object 0 alone
        let padded: Vec<f32> = m.forward(tokens.clone().reshape([1, 2, 16]), x.clone(), Tensor::from_floats([[1.0, 0.0]], &device)).into_data().iter::<f32>().collect();
        let alone: Vec<f32> = m.forward(tokens.slice([0..1]).reshape([1, 1, 16]), x.slice([0..1, 0..1]), Tensor::ones([1, 1], &device)).into_data().iter::<f32>().collect();
        for (a, b) in padded.iter().zip(&alone) {
            assert!((a - b).abs() < 1e-4, "{a} vs {b}");
        }
        // poses matter
        assert!(padded.iter().zip(&v).any(|(a, b)| (a - b).abs() > 1e-4));
    }
}
