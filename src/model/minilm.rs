//! all-MiniLM-L6-v2 (a 6-layer BERT) as burn modules, with the sentence-transformers head:
//! mean pooling over the attention mask and L2 normalisation.
//!
//! Per layer (post-norm, as BERT):
//! `a = LN(x + W_o·MHA(x))`, `y = LN(a + W_2·gelu(W_1·a))`, with
//! `MHA = softmax(QKᵀ/√d_k + mask) V` over 12 heads and masked keys at [`MASKED_SCORE`].
//! Embeddings: `LN(word[id] + position[i] + token_type[0])`.
//! Sentence vector: `e = Σ_i m_i h_i / Σ_i m_i`, then `e / ‖e‖`.
//!
//! Module and field names follow the Hugging Face checkpoint (`encoder.layer.3.attention...`)
//! so `model.safetensors` loads with two key renames (see [`super::sentence`]).

use burn::nn::{Embedding, EmbeddingConfig, LayerNorm, LayerNormConfig, Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::{gelu, softmax};
use serde::Deserialize;

/// Additive attention score of a padded key: `exp` of it underflows to exactly 0.
pub const MASKED_SCORE: f32 = -1.0e9;
/// Smallest mask sum in mean pooling (an all-padding row pools to zero, not NaN).
pub const MIN_POOL_WEIGHT: f32 = 1.0e-9;
/// Smallest norm divided by in the final L2 normalisation.
pub const MIN_EMBEDDING_NORM: f32 = 1.0e-12;

/// The fields of Hugging Face's `config.json` a BERT encoder needs.
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct MiniLmConfig {
    /// Token vocabulary size (30 522 for MiniLM).
    pub vocab_size: usize,
    /// Hidden width (384).
    pub hidden_size: usize,
    /// Transformer layers (6).
    pub num_hidden_layers: usize,
    /// Attention heads (12).
    pub num_attention_heads: usize,
    /// FFN width (1 536).
    pub intermediate_size: usize,
    /// Longest input in tokens (512).
    pub max_position_embeddings: usize,
    /// Segment vocabulary (2).
    pub type_vocab_size: usize,
    /// LayerNorm epsilon (1e-12).
    pub layer_norm_eps: f64,
}

impl MiniLmConfig {
    /// Checks the sizes are usable (heads divide the width, nothing is zero).
    pub fn validate(&self) -> Result<(), String> {
        let sizes = [self.vocab_size, self.hidden_size, self.num_hidden_layers, self.num_attention_heads, self.intermediate_size, self.max_position_embeddings, self.type_vocab_size];
        if sizes.contains(&0) {
            return Err("every size in config.json must be positive".into());
        }
        if self.hidden_size % self.num_attention_heads != 0 {
            return Err(format!("hidden_size {} is not divisible by num_attention_heads {}", self.hidden_size, self.num_attention_heads));
        }
        if !(self.layer_norm_eps.is_finite() && self.layer_norm_eps > 0.0) {
            return Err("layer_norm_eps must be positive".into());
        }
        Ok(())
    }

    /// A two-layer, width-32 configuration for fast tests.
    pub fn tiny() -> MiniLmConfig {
        MiniLmConfig { vocab_size: 64, hidden_size: 32, num_hidden_layers: 2, num_attention_heads: 4, intermediate_size: 64, max_position_embeddings: 32, type_vocab_size: 2, layer_norm_eps: 1e-12 }
    }
}

/// Token, position and segment embeddings followed by LayerNorm.
#[derive(Module, Debug)]
pub struct BertEmbeddings {
    word_embeddings: Embedding,
    position_embeddings: Embedding,
    token_type_embeddings: Embedding,
    layer_norm: LayerNorm,
}

/// The query, key and value projections of one layer (`attention.self` in the checkpoint).
#[derive(Module, Debug)]
pub struct BertSelfAttention {
    query: Linear,
    key: Linear,
    value: Linear,
    heads: usize,
}

/// Output projection + residual + LayerNorm (used after attention and after the FFN).
#[derive(Module, Debug)]
pub struct BertResidualOutput {
    dense: Linear,
    layer_norm: LayerNorm,
}

/// Self-attention with its output block.
#[derive(Module, Debug)]
pub struct BertAttention {
    self_attn: BertSelfAttention,
    output: BertResidualOutput,
}

/// The FFN's first (expanding) projection.
#[derive(Module, Debug)]
pub struct BertIntermediate {
    dense: Linear,
}

/// One encoder layer.
#[derive(Module, Debug)]
pub struct BertLayer {
    attention: BertAttention,
    intermediate: BertIntermediate,
    output: BertResidualOutput,
}

/// The stack of layers.
#[derive(Module, Debug)]
pub struct BertEncoder {
    layer: Vec<BertLayer>,
}

/// BERT without the pooler: token ids -> contextual token vectors -> sentence embedding.
#[derive(Module, Debug)]
pub struct MiniLm {
    embeddings: BertEmbeddings,
    encoder: BertEncoder,
}

fn layer_norm(width: usize, config: &MiniLmConfig, device: &Device) -> LayerNorm {
    LayerNormConfig::new(width).with_epsilon(config.layer_norm_eps).init(device)
}

impl BertSelfAttention {
    /// `[B, L, d] -> [B, H, L, d/H]`.
    fn split(&self, x: Tensor<3>) -> Tensor<4> {
        let [b, l, d] = x.dims();
        x.reshape([b, l, self.heads, d / self.heads]).swap_dims(1, 2)
    }

    /// Multi-head attention context `[B, L, d]`; `mask_bias` `[B, L]` is added to key scores.
    fn forward(&self, x: Tensor<3>, mask_bias: Tensor<2>) -> Tensor<3> {
        let [b, l, d] = x.dims();
        let dk = d / self.heads;
        let q = self.split(self.query.forward(x.clone()));
        let k = self.split(self.key.forward(x.clone()));
        let v = self.split(self.value.forward(x));
        let scores = q.matmul(k.swap_dims(2, 3)).div_scalar((dk as f64).sqrt()) + mask_bias.reshape([b, 1, 1, l]).expand([b, self.heads, l, l]);
        softmax(scores, 3).matmul(v).swap_dims(1, 2).reshape([b, l, d])
    }
}

impl BertResidualOutput {
    /// `LN(residual + W·x)`.
    fn forward(&self, x: Tensor<3>, residual: Tensor<3>) -> Tensor<3> {
        self.layer_norm.forward(self.dense.forward(x) + residual)
    }
}

impl BertLayer {
    fn forward(&self, x: Tensor<3>, mask_bias: Tensor<2>) -> Tensor<3> {
        let context = self.attention.self_attn.forward(x.clone(), mask_bias);
        let a = self.attention.output.forward(context, x);
        let h = gelu(self.intermediate.dense.forward(a.clone()));
        self.output.forward(h, a)
    }
}

impl MiniLm {
    /// Randomly initialised encoder of the given shape (weights are loaded over it).
    pub fn new(config: &MiniLmConfig, device: &Device) -> MiniLm {
        let d = config.hidden_size;
        let lin = |i: usize, o: usize| LinearConfig::new(i, o).init(device);
        let layer = (0..config.num_hidden_layers)
            .map(|_| BertLayer {
                attention: BertAttention {
                    self_attn: BertSelfAttention { query: lin(d, d), key: lin(d, d), value: lin(d, d), heads: config.num_attention_heads },
                    output: BertResidualOutput { dense: lin(d, d), layer_norm: layer_norm(d, config, device) },
                },
                intermediate: BertIntermediate { dense: lin(d, config.intermediate_size) },
                output: BertResidualOutput { dense: lin(config.intermediate_size, d), layer_norm: layer_norm(d, config, device) },
            })
            .collect();
        MiniLm {
            embeddings: BertEmbeddings {
                word_embeddings: EmbeddingConfig::new(config.vocab_size, d).init(device),
                position_embeddings: EmbeddingConfig::new(config.max_position_embeddings, d).init(device),
                token_type_embeddings: EmbeddingConfig::new(config.type_vocab_size, d).init(device),
                layer_norm: layer_norm(d, config, device),
            },
            encoder: BertEncoder { layer },
        }
    }

    /// Contextual token vectors `[B, L, d]` of token ids `[B, L]` with attention mask `[B, L]`
    /// (1 for real tokens, 0 for padding); every token is in segment 0.
    pub fn token_states(&self, ids: Tensor<2, Int>, mask: Tensor<2>) -> Tensor<3> {
        let [b, l] = ids.dims();
        let device = ids.device();
        let positions = Tensor::<1, Int>::arange(0..l as i64, &device).reshape([1, l]).expand([b, l]);
        let segments = Tensor::<2, Int>::zeros([b, l], &device);
        let e = &self.embeddings;
        let x = e.word_embeddings.forward(ids) + e.position_embeddings.forward(positions) + e.token_type_embeddings.forward(segments);
        let mut x = e.layer_norm.forward(x);
        // (1 - m) · MASKED_SCORE: 0 on real tokens, a huge negative score on padding.
        let mask_bias = mask.ones_like().sub(mask).mul_scalar(MASKED_SCORE);
        for layer in &self.encoder.layer {
            x = layer.forward(x, mask_bias.clone());
        }
        x
    }

    /// Unit sentence embeddings `[B, d]`: masked mean of the token states, L2-normalised.
    pub fn embed(&self, ids: Tensor<2, Int>, mask: Tensor<2>) -> Tensor<2> {
        let [b, l] = mask.dims();
        let h = self.token_states(ids, mask.clone());
        let d = h.dims()[2];
        let m = mask.reshape([b, l, 1]);
        let summed = (h * m.clone().expand([b, l, d])).sum_dim(1).reshape([b, d]);
        let count = m.sum_dim(1).reshape([b, 1]).clamp_min(MIN_POOL_WEIGHT);
        let mean = summed / count.expand([b, d]);
        let norm = mean.clone().powi_scalar(2).sum_dim(1).sqrt().clamp_min(MIN_EMBEDDING_NORM);
        mean / norm.expand([b, d])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ids(rows: &[&[i64]], device: &Device) -> (Tensor<2, Int>, Tensor<2>) {
        let l = rows.iter().map(|r| r.len()).max().unwrap_or(0);
        let mut id = Vec::new();
        let mut m = Vec::new();
        for r in rows {
            for i in 0..l {
                id.push(r.get(i).copied().unwrap_or(0));
                m.push(if i < r.len() { 1.0f32 } else { 0.0 });
            }
        }
        (Tensor::from_data(TensorData::new(id, [rows.len(), l]), device), Tensor::from_data(TensorData::new(m, [rows.len(), l]), device))
    }

    #[test]
    fn embeddings_are_unit_and_padding_does_not_change_them() {
        let device = Device::flex();
        device.seed(3);
        let model = MiniLm::new(&MiniLmConfig::tiny(), &device);
        let (alone_ids, alone_mask) = ids(&[&[5, 9, 11]], &device);
        let alone: Vec<f32> = model.embed(alone_ids, alone_mask).into_data().iter::<f32>().collect();
        let (pair_ids, pair_mask) = ids(&[&[5, 9, 11], &[7, 8, 9, 10, 12, 13]], &device);
        let pair: Vec<f32> = model.embed(pair_ids, pair_mask).into_data().iter::<f32>().collect();
        let norm: f32 = alone.iter().map(|v| v * v).sum::<f32>().sqrt();
        assert!((norm - 1.0).abs() < 1e-5, "norm {norm}");
        // the padded copy of the first sentence equals the unpadded one
        for (a, b) in alone.iter().zip(&pair[..32]) {
            assert!((a - b).abs() < 1e-5, "{a} vs {b}");
        }
        // and the two sentences differ
        let dot: f32 = pair[..32].iter().zip(&pair[32..]).map(|(a, b)| a * b).sum();
        assert!(dot < 0.9999, "different inputs gave the same embedding");
    }

    #[test]
    fn config_validation_rejects_bad_sizes() {
        assert!(MiniLmConfig::tiny().validate().is_ok());
        assert!(MiniLmConfig { num_attention_heads: 5, ..MiniLmConfig::tiny() }.validate().is_err());
        assert!(MiniLmConfig { hidden_size: 0, ..MiniLmConfig::tiny() }.validate().is_err());
        assert!(MiniLmConfig { layer_norm_eps: 0.0, ..MiniLmConfig::tiny() }.validate().is_err());
    }
}
