//! The pose network: PointNet object encoder, environment patch encoder and the object-set
//! transformer with cross-attention to environment tokens.
//!
//! Object token (one per object, no positional encoding):
//! `h0 = W_s·shape + W_f·[moved] + MLP_p(x_t) + MLP_τ(sin/cos(τ))`,
//! then per block (pre-norm):
//! `h += SelfAttn(LN h)` (padding masked), `h += CrossAttn(LN h, env)`, `h += FFN(LN h)`,
//! and the output `y = W_o·LN(h)` (9 per object: noise for DDPM, velocity for flow).
//! Environment tokens are only keys/values of the cross-attention; their per-block key and
//! value projections are computed once per scene ([`SceneEncoding`]).
//!
//! With [`InputFeatures::support_features`](crate::model::InputFeatures::support_features) the token also gets `MLP_g(g(x_t))`, the gaps of the
//! object's lowest point to every board top (see [`support_features`]): an object must end on
//! a board within a centimetre, and a gap is far easier to drive to zero than an absolute
//! height to learn from patch tokens.
//!
//! With [`InputFeatures::pair_features`](crate::model::InputFeatures::pair_features) it also gets `Σ_j MLP_q(q_ij(x_t))`, the gaps between
//! its box and every other object's box under the same noisy poses (see [`pair_features`]):
//! objects must not overlap, and an overlap is again a quantity to drive to zero rather than
//! something to infer from two tokens' raw poses.
//!
//! With [`InputFeatures::wall_features`](crate::model::InputFeatures::wall_features) it also gets `MLP_w(w(x_t))`, the gaps of its box to the
//! shelf's back and side walls (see [`wall_features`]): most objects the prior sinks into the
//! shelf go into a wall, not a board (docs/results.md).
//!
//! With [`InputFeatures::labels`](crate::model::InputFeatures::labels) it also gets `MLP_l(onehot(l))`, `l` the object's segment
//! label among the model's labels or "unknown" ([`super::PreparedScene::label_slots`]),
//! computed once per scene with the shape feature: whether an object may rest upside down
//! depends on what it is, which its partial cloud shows poorly.
//!
//! With [`InputFeatures::footprint_frames`](crate::model::InputFeatures::footprint_frames) the shape encoder and the pose MLP read each object in
//! its footprint frame (turned by `−ψ` about z, `ψ` the yaw of its footprint rectangle,
//! [`crate::geometry::footprint`]): the pose enters as [`to_footprint_frame`]`(x_t)` and the
//! output leaves through [`from_footprint_frame`]. The board-gap and pair-gap features are
//! computed in the same frames (turned clouds, framed poses), so nothing the network reads
//! depends on the yaw a box happened to be observed at, and it never has to compose a rotation
//! with that yaw: turning a box from one face onto another is the same quarter turn whatever
//! the yaw was.

use super::scene::SceneBatch;
use crate::perception::env::WallSide;
use super::ModelConfig;
use burn::nn::{Initializer, LayerNorm, LayerNormConfig, Linear, LinearConfig};
use burn::prelude::*;
use burn::module::{ModuleMapper, Param};
use burn::tensor::activation::{gelu, relu, softmax};
use rand::{Rng, SeedableRng};

/// Base of the sinusoidal time-embedding frequencies: `ω_i = BASE^(-i/F)`.
pub const TIME_EMBEDDING_BASE: f64 = 10_000.0;
/// The unit time `τ ∈ [0, 1]` is multiplied by this before the sinusoids (DDPM convention).
pub const TIME_EMBEDDING_SCALE: f64 = 1_000.0;
/// Length scales (metres) of the two `tanh` encodings of each board gap: fine (resting within
/// a centimetre) and coarse (which board is near).
pub const SUPPORT_GAP_SCALES_M: [f32; 2] = [0.02, 0.2];
/// Length scales (metres) of the `tanh` encodings of each pair gap: fine (touching or
/// overlapping by a centimetre or two) and coarse (near each other).
pub const PAIR_GAP_SCALES_M: [f32; 2] = [0.02, 0.1];
/// Length scale (metres) of the `tanh` encoding of the offset between two objects' boxes.
pub const PAIR_OFFSET_SCALE_M: f32 = 0.1;
/// Points of each object cloud boxed by [`pair_features`]: the first ones in farthest-point
/// order, which spread over the whole cloud, so the box is nearly the full cloud's at a
/// quarter of the cost.
pub const PAIR_BOX_POINTS: usize = 64;
/// Inputs per object pair of [`pair_features`]: gaps at each scale plus the offset, per axis.
pub const PAIR_FEATURES: usize = 3 * (PAIR_GAP_SCALES_M.len() + 1);
/// Inputs per object of [`wall_features`]: each wall's gap at each scale plus its validity.
pub const WALL_FEATURES: usize = super::scene::WALL_SLOTS.len() * (SUPPORT_GAP_SCALES_M.len() + 1);
/// Floor on rotation-column norms in the feature's Gram-Schmidt (noisy columns can vanish).
const GRAM_SCHMIDT_EPS: f32 = 1e-6;

/// Shared per-point MLP followed by max-pooling over points (PointNet).
#[derive(Module, Debug)]
pub struct PointNet {
    layers: Vec<Linear>,
}

impl PointNet {
    /// MLP `3 -> widths[0] -> ... -> widths[last]`.
    pub fn new(widths: &[usize], device: &Device) -> PointNet {
        let mut layers = Vec::with_capacity(widths.len());
        let mut d_in = 3;
        for &w in widths {
            layers.push(LinearConfig::new(d_in, w).init(device));
            d_in = w;
        }
        PointNet { layers }
    }

    /// `[..., P, 3] -> [..., F]`: ReLU between layers (not after the last), max over points.
    pub fn forward<const D: usize>(&self, points: Tensor<D>) -> Tensor<D> {
        let last = self.layers.len().saturating_sub(1);
        let mut x = points;
        for (i, layer) in self.layers.iter().enumerate() {
            x = layer.forward(x);
            if i < last {
                x = relu(x);
            }
        }
        x.max_dim(D - 2)
    }
}

/// Two-layer perceptron with GELU.
#[derive(Module, Debug)]
pub struct Mlp {
    fc1: Linear,
    fc2: Linear,
}

impl Mlp {
    /// `d_in -> d_hidden -> d_out`.
    pub fn new(d_in: usize, d_hidden: usize, d_out: usize, device: &Device) -> Mlp {
        Mlp { fc1: LinearConfig::new(d_in, d_hidden).init(device), fc2: LinearConfig::new(d_hidden, d_out).init(device) }
    }

    /// This MLP with its output layer zeroed, so it adds nothing until trained.
    fn silenced(self) -> Mlp {
        let [d_hidden, d_out] = self.fc2.weight.dims();
        let device = self.fc2.weight.device();
        Mlp { fc1: self.fc1, fc2: LinearConfig::new(d_hidden, d_out).with_initializer(Initializer::Zeros).init(&device) }
    }

    /// `fc2(gelu(fc1(x)))`.
    pub fn forward<const D: usize>(&self, x: Tensor<D>) -> Tensor<D> {
        self.fc2.forward(gelu(self.fc1.forward(x)))
    }
}

/// Multi-head attention with separate projections; supports keys shared by a group of queries.
#[derive(Module, Debug)]
pub struct Attention {
    query: Linear,
    key: Linear,
    value: Linear,
    output: Linear,
    heads: usize,
}

impl Attention {
    /// Attention of width `d_model` with `heads` heads.
    pub fn new(d_model: usize, heads: usize, device: &Device) -> Attention {
        let lin = || LinearConfig::new(d_model, d_model).init(device);
        Attention { query: lin(), key: lin(), value: lin(), output: lin(), heads }
    }

    /// `[B, L, d] -> [B, H, L, d/H]`.
    fn split(&self, x: Tensor<3>) -> Tensor<4> {
        let [b, l, d] = x.dims();
        x.reshape([b, l, self.heads, d / self.heads]).swap_dims(1, 2)
    }

    /// Self-attention over `x` `[B, N, d]`: `softmax(QKᵀ/√d_k + bias) V`, `bias` `[B, N]` on keys.
    pub fn self_attention(&self, x: Tensor<3>, bias: Option<Tensor<2>>) -> Tensor<3> {
        let [b, n, d] = x.dims();
        let dk = d / self.heads;
        let q = self.split(self.query.forward(x.clone()));
        let k = self.split(self.key.forward(x.clone()));
        let v = self.split(self.value.forward(x));
        let mut scores = q.matmul(k.swap_dims(2, 3)).div_scalar((dk as f64).sqrt());
        if let Some(bias) = bias {
            scores = scores + bias.reshape([b, 1, 1, n]).expand([b, self.heads, n, n]);
        }
        let ctx = softmax(scores, 3).matmul(v).swap_dims(1, 2).reshape([b, n, d]);
        self.output.forward(ctx)
    }

    /// Keys and values of context tokens `[S, M, d]` -> two `[S, H, M, d/H]` tensors.
    pub fn context_kv(&self, ctx: Tensor<3>) -> (Tensor<4>, Tensor<4>) {
        (self.split(self.key.forward(ctx.clone())), self.split(self.value.forward(ctx)))
    }

    /// Cross-attention of `x` `[S*G, N, d]` (G query sets per scene, scene-major) to the
    /// per-scene keys/values `[S, H, M, d/H]`; the G·N queries of a scene share its keys.
    pub fn cross_attention(&self, x: Tensor<3>, k: Tensor<4>, v: Tensor<4>) -> Tensor<3> {
        let [sg, n, d] = x.dims();
        let s = k.dims()[0];
        let g = sg / s;
        let dk = d / self.heads;
        let q = self.query.forward(x).reshape([s, g * n, self.heads, dk]).swap_dims(1, 2);
        let scores = q.matmul(k.swap_dims(2, 3)).div_scalar((dk as f64).sqrt());
        let ctx = softmax(scores, 3).matmul(v).swap_dims(1, 2).reshape([sg, n, d]);
        self.output.forward(ctx)
    }
}

/// One transformer block: self-attention, cross-attention to the environment, FFN (pre-norm).
#[derive(Module, Debug)]
pub struct Block {
    norm_self: LayerNorm,
    self_attn: Attention,
    norm_cross: LayerNorm,
    cross_attn: Attention,
    norm_ffn: LayerNorm,
    ffn: Mlp,
}

impl Block {
    /// Block of width `d_model`.
    pub fn new(config: &ModelConfig, device: &Device) -> Block {
        let d = config.d_model;
        Block {
            norm_self: LayerNormConfig::new(d).init(device),
            self_attn: Attention::new(d, config.heads, device),
            norm_cross: LayerNormConfig::new(d).init(device),
            cross_attn: Attention::new(d, config.heads, device),
            norm_ffn: LayerNormConfig::new(d).init(device),
            ffn: Mlp::new(d, config.ffn_hidden, d, device),
        }
    }

    /// Applies the block to object tokens `[S*G, N, d]`.
    pub fn forward(&self, x: Tensor<3>, bias: Option<Tensor<2>>, env_k: Tensor<4>, env_v: Tensor<4>) -> Tensor<3> {
        let x = x.clone() + self.self_attn.self_attention(self.norm_self.forward(x), bias);
        let x = x.clone() + self.cross_attn.cross_attention(self.norm_cross.forward(x), env_k, env_v);
        x.clone() + self.ffn.forward(self.norm_ffn.forward(x))
    }
}

/// Re-draws every `Linear` parameter from a seeded stream (see [`PoseModel::seeded`]).
struct SeededInit {
    rng: rand_chacha::ChaCha8Rng,
    path: Vec<(String, String)>,
    fan_in: usize,
}

impl ModuleMapper for SeededInit {
    fn enter_module(&mut self, name: &str, container_type: &str) {
        self.path.push((name.to_string(), container_type.to_string()));
    }

    fn exit_module(&mut self, _name: &str, _container_type: &str) {
        self.path.pop();
    }

    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let (id, value, mapper) = param.consume();
        let value = match self.path.last() {
            Some((name, container)) if container == "Struct:Linear" => {
                let dims = value.dims();
                if name == "weight" && D == 2 {
                    // Row layout: weight is [d_input, d_output].
                    self.fan_in = dims[0].max(1);
                }
                let bound = 1.0 / (self.fan_in as f32).sqrt();
                let n: usize = dims.iter().product();
                let values: Vec<f32> = (0..n).map(|_| self.rng.random_range(-bound..bound)).collect();
                let fresh = Tensor::<D>::from_data(TensorData::new(values, dims), &value.device());
                if value.is_require_grad() { fresh.require_grad() } else { fresh }
            }
            _ => value,
        };
        Param::from_mapped_value(id, value, mapper)
    }
}

/// Everything about a batch of scenes that does not depend on the noise level: per-object
/// shape + moved/fixed tokens and per-block environment keys/values.
#[derive(Clone, Debug)]
pub struct SceneEncoding {
    /// `W_s·shape + W_f·moved` per object slot, `[S, N, d]`.
    pub object_tokens: Tensor<3>,
    /// Per block: environment keys `[S, H, M, d/H]`.
    pub env_keys: Vec<Tensor<4>>,
    /// Per block: environment values `[S, H, M, d/H]`.
    pub env_values: Vec<Tensor<4>>,
    /// Padding bias per slot `[S, N]` (`None` when no slot is padding).
    pub pad_bias: Option<Tensor<2>>,
    /// The batch's geometry in the observed frames (what the training losses on clean-pose
    /// estimates read), and the inputs of [`support_features`] and [`pair_features`] unless
    /// `frame_support` is set.
    pub support: SupportInputs,
    /// With [`InputFeatures::footprint_frames`](crate::model::InputFeatures::footprint_frames): `support` with the clouds turned into the
    /// footprint frames, which the features read with framed poses.
    pub frame_support: Option<SupportInputs>,
    /// `(cos ψ, sin ψ)` of each slot's footprint frame, `[S, N, 2]`, with
    /// [`InputFeatures::footprint_frames`](crate::model::InputFeatures::footprint_frames) (see [`to_footprint_frame`]).
    pub footprint_cos_sin: Option<Tensor<3>>,
}

/// Per-scene geometric inputs of the board-gap and pair-gap features.
#[derive(Clone, Debug)]
pub struct SupportInputs {
    /// Centred object clouds per slot (decimetres, zeros for padding), `[S, N, P, 3]`: the
    /// completed shapes with [`InputFeatures::completed_extents`](crate::model::InputFeatures::completed_extents), else the seen clouds.
    pub slot_points: Tensor<4>,
    /// Board tops relative to the environment centre (metres), `[S, B]`.
    pub tops: Tensor<2>,
    /// 1 for real boards, 0 for padding, `[S, B]`.
    pub valid: Tensor<2>,
    /// Normaliser half-extents `h` per axis (metres), `[S, 3]`.
    pub half_extent: Tensor<2>,
    /// 1 for a real object slot, 0 for padding, `[S, N]`.
    pub slot_valid: Tensor<2>,
    /// Wall inner faces relative to the environment centre (metres), `[S, 3]` in
    /// [`super::scene::WALL_SLOTS`] order (back: x, left and right: y).
    pub walls: Tensor<2>,
    /// 1 for a wall found, 0 otherwise, `[S, 3]`.
    pub wall_valid: Tensor<2>,
}

impl SupportInputs {
    fn detach(self) -> SupportInputs {
        SupportInputs {
            slot_points: self.slot_points.detach(),
            tops: self.tops.detach(),
            valid: self.valid.detach(),
            half_extent: self.half_extent.detach(),
            slot_valid: self.slot_valid.detach(),
            walls: self.walls.detach(),
            wall_valid: self.wall_valid.detach(),
        }
    }
}

/// Rotation columns `c1, c2, c3 = c1 × c2` of noisy poses `x_t` `[SG, N, 9]` by Gram-Schmidt,
/// each `[SG, N, 3]`.
pub(crate) fn rotation_columns(x_t: &Tensor<3>) -> [Tensor<3>; 3] {
    let a1 = x_t.clone().narrow(2, 3, 3);
    let a2 = x_t.clone().narrow(2, 6, 3);
    let c1 = a1.clone() / a1.square().sum_dim(2).sqrt().clamp_min(GRAM_SCHMIDT_EPS);
    let b2 = a2.clone() - c1.clone() * (c1.clone() * a2).sum_dim(2);
    let c2 = b2.clone() / b2.square().sum_dim(2).sqrt().clamp_min(GRAM_SCHMIDT_EPS);
    let comp = |t: &Tensor<3>, i: usize| t.clone().narrow(2, i, 1);
    let c3 = Tensor::cat(
        vec![
            comp(&c1, 1) * comp(&c2, 2) - comp(&c1, 2) * comp(&c2, 1),
            comp(&c1, 2) * comp(&c2, 0) - comp(&c1, 0) * comp(&c2, 2),
            comp(&c1, 0) * comp(&c2, 1) - comp(&c1, 1) * comp(&c2, 0),
        ],
        2,
    );
    [c1, c2, c3]
}

/// Pair-gap features of noisy poses `x_t` `[S·G, N, 9]`, `[S·G, N, N, PAIR_FEATURES]`, and the
/// pair mask `[S·G, N, N, 1]` (1 where both slots are real and `i ≠ j`).
///
/// Each object's cloud is turned by its noisy rotation and boxed ([`pose_boxes`]); for the
/// pair `(i, j)`, per axis `a`, the gap `q_a = |o_j,a − o_i,a| − e_i,a − e_j,a` ([`box_pairs`])
/// is negative on every axis exactly when the boxes overlap; it is encoded as
/// `[tanh(q_a / s) for s in PAIR_GAP_SCALES_M] ++ [tanh((o_j,a − o_i,a) / PAIR_OFFSET_SCALE_M)]`
/// (the offset says which way to move). The boxes are of the clouds [`SupportInputs`] holds:
/// the seen part of each object, or its completed shape with
/// [`InputFeatures::completed_extents`](crate::model::InputFeatures::completed_extents).
pub fn pair_features(inputs: &SupportInputs, x_t: Tensor<3>) -> (Tensor<4>, Tensor<4>) {
    let (centre, extent) = pose_boxes(inputs, x_t);
    pair_features_of(inputs, centre, extent)
}

/// [`pair_features`] given the boxes.
fn pair_features_of(inputs: &SupportInputs, centre: Tensor<3>, extent: Tensor<3>) -> (Tensor<4>, Tensor<4>) {
    let (offset, gap, mask) = box_pairs(inputs, centre, extent);
    let mut parts: Vec<Tensor<4>> = PAIR_GAP_SCALES_M.iter().map(|&sc| (gap.clone() / sc).tanh()).collect();
    parts.push((offset / PAIR_OFFSET_SCALE_M).tanh());
    (Tensor::cat(parts, 3), mask)
}

/// World-aligned boxes of the objects' clouds under poses `x` `[S·G, N, 9]`: centres and
/// half-sizes `[S·G, N, 3]` (metres, relative to the environment centre).
///
/// Each cloud `{p}` (centred, decimetres; its first [`PAIR_BOX_POINTS`]) is turned by the
/// pose's rotation `R`: centre `o = h ⊙ t + (max_p R p + min_p R p) / 20`, half-size
/// `e = (max_p R p − min_p R p) / 20`, `h` the normaliser's half-extents. So `o_z − e_z` is the
/// object's lowest point, the quantity the board gaps of [`support_features`] read.
pub fn pose_boxes(inputs: &SupportInputs, x: Tensor<3>) -> (Tensor<3>, Tensor<3>) {
    let columns = rotation_columns(&x);
    turned_boxes(inputs, x, columns)
}

/// [`pose_boxes`] with the rotation columns of `x` already computed.
fn turned_boxes(inputs: &SupportInputs, x: Tensor<3>, [c1, c2, c3]: [Tensor<3>; 3]) -> (Tensor<3>, Tensor<3>) {
    let [sg, n, _] = x.dims();
    let [s, _, p, _] = inputs.slot_points.dims();
    let g = sg / s.max(1);
    let p = p.min(PAIR_BOX_POINTS);
    // Rows of Rᵀ are the columns of R: (p · Rᵀ)_a = Σ_k p_k c_k,a = (R p)_a.
    let rt = Tensor::cat(vec![c1.reshape([sg, n, 1, 3]), c2.reshape([sg, n, 1, 3]), c3.reshape([sg, n, 1, 3])], 2);
    let points = inputs.slot_points.clone().narrow(2, 0, p);
    let points = if g == 1 { points } else { points.reshape([s, 1, n, p, 3]).expand([s, g, n, p, 3]).reshape([sg, n, p, 3]) };
    let turned = points.matmul(rt); // [SG, N, P, 3], decimetres
    let hi = turned.clone().max_dim(2).reshape([sg, n, 3]) / super::scene::LOCAL_SCALE;
    let lo = turned.min_dim(2).reshape([sg, n, 3]) / super::scene::LOCAL_SCALE;
    let half = repeat_scenes(inputs.half_extent.clone(), g).reshape([sg, 1, 3]).expand([sg, n, 3]);
    let centre = x.narrow(2, 0, 3) * half + (hi.clone() + lo.clone()) * 0.5;
    (centre, (hi - lo) * 0.5)
}

/// For boxes `(o, e)` `[S·G, N, 3]` of [`pose_boxes`], every pair's offset `o_j − o_i` and gap
/// per axis `q_a = |o_j,a − o_i,a| − e_i,a − e_j,a` (`[S·G, N, N, 3]`; negative on every axis
/// exactly when the boxes overlap), and the pair mask `[S·G, N, N, 1]` (1 where both slots are
/// real and `i ≠ j`).
pub fn box_pairs(inputs: &SupportInputs, centre: Tensor<3>, extent: Tensor<3>) -> (Tensor<4>, Tensor<4>, Tensor<4>) {
    let [sg, n, _] = centre.dims();
    let g = sg / inputs.slot_points.dims()[0].max(1);
    let device = centre.device();
    let offset = centre.clone().reshape([sg, 1, n, 3]).expand([sg, n, n, 3]) - centre.reshape([sg, n, 1, 3]).expand([sg, n, n, 3]);
    let reach = extent.clone().reshape([sg, n, 1, 3]).expand([sg, n, n, 3]) + extent.reshape([sg, 1, n, 3]).expand([sg, n, n, 3]);
    let gap = offset.clone().abs() - reach;
    let valid = repeat_scenes(inputs.slot_valid.clone(), g); // [SG, N]
    let both = valid.clone().reshape([sg, n, 1, 1]).expand([sg, n, n, 1]) * valid.reshape([sg, 1, n, 1]).expand([sg, n, n, 1]);
    let not_self = Tensor::<2>::eye(n, &device).neg().add_scalar(1.0).reshape([1, n, n, 1]).expand([sg, n, n, 1]);
    (offset, gap, both * not_self)
}

/// Repeats each scene's row `G` times (scene-major): `[S, d] -> [S·G, d]`.
/// (`repeat_dim(1, G)` gives `[S, G·d]`, the same memory as `[S·G, d]`.)
pub(crate) fn repeat_scenes(t: Tensor<2>, g: usize) -> Tensor<2> {
    let [s, d] = t.dims();
    if g == 1 {
        t
    } else {
        t.repeat_dim(1, g).reshape([s * g, d])
    }
}

/// Board-gap features of noisy poses `x_t` `[S·G, N, 9]` (G candidates per scene), `[S·G, N, 3B]`.
///
/// For object `n` with centred cloud `{p}` (decimetres) and rotation `R` from the noisy columns
/// by Gram-Schmidt, its lowest point in the candidate pose is
/// `z_low = h_z·z_n + min_p (R p)_z / 10` (metres, relative to the environment centre), with
/// `(R p)_z = R_31 p_x + R_32 p_y + R_33 p_z` and `R_33 = c1_x c2_y − c1_y c2_x`. The gap to
/// board `b` is `g_b = z_low − top_b` (positive above the board), encoded as
/// `[tanh(g_b / s) · v_b for s in SUPPORT_GAP_SCALES_M] ++ [v_b]`, `v_b` the board's validity.
pub fn support_features(support: &SupportInputs, x_t: Tensor<3>) -> Tensor<3> {
    let columns = rotation_columns(&x_t);
    support_features_of(support, x_t, &columns)
}

/// [`support_features`] with the rotation columns of `x_t` already computed.
fn support_features_of(support: &SupportInputs, x_t: Tensor<3>, [c1, c2, c3]: &[Tensor<3>; 3]) -> Tensor<3> {
    let [sg, n, _] = x_t.dims();
    let s = support.slot_points.dims()[0];
    let b = support.tops.dims()[1];
    let g = sg / s.max(1);
    let comp = |t: &Tensor<3>, i: usize| t.clone().narrow(2, i, 1);
    let row = Tensor::cat(vec![comp(&c1, 2), comp(&c2, 2), comp(&c3, 2)], 2); // [SG, N, 3]
    // min_p (R p)_z: points [S, N, P, 3] · rows [S, N, 3, G] -> [S, N, P, G] -> min over P.
    let rows = row.reshape([s, g, n, 3]).permute([0, 2, 3, 1]);
    let heights = support.slot_points.clone().matmul(rows).min_dim(2).reshape([s, n, g]);
    let low = heights.swap_dims(1, 2).reshape([sg, n]) / super::scene::LOCAL_SCALE;
    let z_half = repeat_scenes(support.half_extent.clone().narrow(1, 2, 1), g); // [SG, 1]
    let z = x_t.narrow(2, 2, 1).reshape([sg, n]) * z_half;
    let z_low = (z + low).reshape([sg, n, 1]).expand([sg, n, b]);
    let tops = repeat_scenes(support.tops.clone(), g).reshape([sg, 1, b]).expand([sg, n, b]);
    let valid = repeat_scenes(support.valid.clone(), g).reshape([sg, 1, b]).expand([sg, n, b]);
    let gap = z_low - tops;
    let mut parts: Vec<Tensor<3>> = SUPPORT_GAP_SCALES_M.iter().map(|&sc| (gap.clone() / sc).tanh() * valid.clone()).collect();
    parts.push(valid);
    Tensor::cat(parts, 2)
}

/// Wall-gap features of noisy poses `x_t` `[S·G, N, 9]`, `[S·G, N, 3W]` (`W` = 3 walls).
///
/// With the object's world-aligned box `(o, e)` under the pose ([`pose_boxes`], metres from
/// the environment centre), its gap to each wall's inner face `w` is, positive inside the shelf:
/// back `g = w − (o_x + e_x)`, left `g = w − (o_y + e_y)`, right `g = (o_y − e_y) − w`,
/// encoded like the board gaps: `[tanh(g / s) · v for s in SUPPORT_GAP_SCALES_M] ++ [v]`,
/// `v` the wall's validity. A wall is a plane to keep out of by a few millimetres, which the
/// translation alone, normalised by the environment's bounds, gives only to a few per cent.
pub fn wall_features(inputs: &SupportInputs, x_t: Tensor<3>) -> Tensor<3> {
    let (centre, extent) = pose_boxes(inputs, x_t);
    wall_features_of(inputs, centre, extent)
}

/// [`wall_features`] given the boxes.
fn wall_features_of(inputs: &SupportInputs, centre: Tensor<3>, extent: Tensor<3>) -> Tensor<3> {
    let (gap, valid) = wall_gaps(inputs, centre, extent);
    let mut parts: Vec<Tensor<3>> = SUPPORT_GAP_SCALES_M.iter().map(|&sc| (gap.clone() / sc).tanh() * valid.clone()).collect();
    parts.push(valid);
    Tensor::cat(parts, 2)
}

/// Each box's gap to each wall's inner face (metres, positive inside the shelf; the equations
/// of [`wall_features`]) and the wall's validity (1 found, 0 not), both `[S·G, N, W]` in
/// [`super::scene::WALL_SLOTS`] order. Boxes `(centre, extent)` as [`pose_boxes`] gives them.
pub fn wall_gaps(inputs: &SupportInputs, centre: Tensor<3>, extent: Tensor<3>) -> (Tensor<3>, Tensor<3>) {
    let [sg, n, _] = centre.dims();
    let g = sg / inputs.slot_points.dims()[0].max(1);
    let w = super::scene::WALL_SLOTS.len();
    let axis = |t: &Tensor<3>, a: usize| t.clone().narrow(2, a, 1); // [SG, N, 1]
    let faces = repeat_scenes(inputs.walls.clone(), g).reshape([sg, 1, w]).expand([sg, n, w]);
    let valid = repeat_scenes(inputs.wall_valid.clone(), g).reshape([sg, 1, w]).expand([sg, n, w]);
    // Per wall, in WALL_SLOTS order, the sign that makes its gap positive inside and the box's
    // signed reach towards it: `sign·w − reach`.
    let (signs, reaches): (Vec<f32>, Vec<Tensor<3>>) = super::scene::WALL_SLOTS
        .iter()
        .map(|side| match side {
            WallSide::Back => (1.0, axis(&centre, 0) + axis(&extent, 0)),
            WallSide::Left => (1.0, axis(&centre, 1) + axis(&extent, 1)),
            WallSide::Right => (-1.0, (axis(&centre, 1) - axis(&extent, 1)).neg()),
        })
        .unzip();
    let reach = Tensor::cat(reaches, 2);
    let sign = Tensor::<1>::from_data(TensorData::new(signs, [w]), &centre.device()).reshape([1, 1, w]).expand([sg, n, w]);
    (faces * sign - reach, valid)
}

impl SceneEncoding {
    /// Number of scenes S.
    pub fn scenes(&self) -> usize {
        self.object_tokens.dims()[0]
    }

    /// Number of object slots N.
    pub fn objects(&self) -> usize {
        self.object_tokens.dims()[1]
    }

    /// The same encoding cut from the autodiff graph (constants for guidance/sampling).
    pub fn detach(self) -> SceneEncoding {
        SceneEncoding {
            object_tokens: self.object_tokens.detach(),
            env_keys: self.env_keys.into_iter().map(|t| t.detach()).collect(),
            env_values: self.env_values.into_iter().map(|t| t.detach()).collect(),
            pad_bias: self.pad_bias.map(|t| t.detach()),
            support: self.support.detach(),
            frame_support: self.frame_support.map(|f| f.detach()),
            footprint_cos_sin: self.footprint_cos_sin.map(|t| t.detach()),
        }
    }
}

/// An optional feature branch of [`PoseModel`]: its module path (the prefix of its tensors in
/// a weights file), the config flag that adds it and the field holding it. The one list that
/// [`PoseModel::added_branches`] and [`PoseModel::with_silent_branches`] read.
struct FeatureBranch {
    path: &'static str,
    enabled: fn(&ModelConfig) -> bool,
    field: fn(&mut PoseModel) -> &mut Option<Mlp>,
}

/// The optional feature branches, in the order the forward pass adds them.
const FEATURE_BRANCHES: [FeatureBranch; 4] = [
    FeatureBranch { path: "label_mlp", enabled: |c| !c.inputs.labels.is_empty(), field: |m| &mut m.label_mlp },
    FeatureBranch { path: "support_mlp", enabled: |c| c.inputs.support_features, field: |m| &mut m.support_mlp },
    FeatureBranch { path: "pair_mlp", enabled: |c| c.inputs.pair_features, field: |m| &mut m.pair_mlp },
    FeatureBranch { path: "wall_mlp", enabled: |c| c.inputs.wall_features, field: |m| &mut m.wall_mlp },
];

/// The pose diffusion network (see the module docs for the equations).
#[derive(Module, Debug)]
pub struct PoseModel {
    shape_encoder: PointNet,
    patch_encoder: PointNet,
    patch_proj: Linear,
    centre_mlp: Mlp,
    env_norm: LayerNorm,
    shape_proj: Linear,
    flag_proj: Linear,
    pose_mlp: Mlp,
    time_mlp: Mlp,
    label_mlp: Option<Mlp>,
    support_mlp: Option<Mlp>,
    pair_mlp: Option<Mlp>,
    wall_mlp: Option<Mlp>,
    blocks: Vec<Block>,
    out_norm: LayerNorm,
    head: Linear,
    time_frequencies: usize,
}

impl PoseModel {
    /// A freshly initialised model (parameters drawn from the device's RNG; seed it first).
    pub fn new(config: &ModelConfig, device: &Device) -> PoseModel {
        let d = config.d_model;
        let shape_dim = *config.shape_widths.last().unwrap_or(&d);
        let patch_dim = *config.patch_widths.last().unwrap_or(&d);
        PoseModel {
            shape_encoder: PointNet::new(&config.shape_widths, device),
            patch_encoder: PointNet::new(&config.patch_widths, device),
            patch_proj: LinearConfig::new(patch_dim, d).init(device),
            centre_mlp: Mlp::new(3, d, d, device),
            env_norm: LayerNormConfig::new(d).init(device),
            shape_proj: LinearConfig::new(shape_dim, d).init(device),
            flag_proj: LinearConfig::new(1, d).init(device),
            pose_mlp: Mlp::new(9, d, d, device),
            time_mlp: Mlp::new(2 * config.time_frequencies, d, d, device),
            label_mlp: (!config.inputs.labels.is_empty()).then(|| Mlp::new(config.inputs.labels.len() + 1, d, d, device)),
            support_mlp: config
                .inputs.support_features
                .then(|| Mlp::new((SUPPORT_GAP_SCALES_M.len() + 1) * super::scene::MAX_SUPPORTS, d, d, device)),
            pair_mlp: config.inputs.pair_features.then(|| Mlp::new(PAIR_FEATURES, d, d, device)),
            wall_mlp: config.inputs.wall_features.then(|| Mlp::new(WALL_FEATURES, d, d, device)),
            blocks: (0..config.layers).map(|_| Block::new(config, device)).collect(),
            out_norm: LayerNormConfig::new(d).init(device),
            head: LinearConfig::new(d, 9).init(device),
            time_frequencies: config.time_frequencies,
        }
    }

    /// A freshly initialised model drawn from a private ChaCha stream of `seed`, so the result
    /// does not depend on the backend's global RNG (or on other threads using it).
    ///
    /// Every `Linear` gets burn's default `U(-1/√fan_in, 1/√fan_in)` for weight and bias;
    /// layer norms keep `γ = 1, β = 0`.
    pub fn seeded(config: &ModelConfig, device: &Device, seed: u64) -> PoseModel {
        let model = PoseModel::new(config, device);
        let mut init = SeededInit { rng: rand_chacha::ChaCha8Rng::seed_from_u64(seed), path: Vec::new(), fan_in: 1 };
        model.map(&mut init)
    }

    /// Module paths of the feature branches `config` has and `base` lacks (`"label_mlp"`,
    /// `"support_mlp"`, `"pair_mlp"`, `"wall_mlp"`): the tensors a fine-tune from `base`'s weights may miss.
    pub fn added_branches(config: &ModelConfig, base: &ModelConfig) -> Vec<&'static str> {
        FEATURE_BRANCHES.iter().filter(|b| (b.enabled)(config) && !(b.enabled)(base)).map(|b| b.path).collect()
    }

    /// This model with the output layer of each named branch (see [`Self::added_branches`])
    /// zeroed. Each branch's MLP is added to the object tokens, so a fine-tune that loads a
    /// model without them starts at exactly that model's function.
    pub fn with_silent_branches(mut self, branches: &[&str]) -> PoseModel {
        for branch in FEATURE_BRANCHES.iter().filter(|b| branches.contains(&b.path)) {
            let mlp = (branch.field)(&mut self);
            *mlp = mlp.take().map(Mlp::silenced);
        }
        self
    }

    /// The device holding the parameters.
    pub fn device(&self) -> Device {
        self.head.weight.val().device()
    }

    /// Encodes a batch of scenes once (object shapes, moved flags, environment patches).
    pub fn encode(&self, batch: &SceneBatch) -> SceneEncoding {
        let (s, n) = (batch.scenes, batch.objects);
        // Objects: PointNet over real clouds, then scatter into padded slots (pad row = 0).
        let shape_points = match &batch.footprint_turns {
            Some(turns) => batch.object_points.clone().matmul(turns.clone()),
            None => batch.object_points.clone(),
        };
        let feats = self.shape_encoder.forward(shape_points); // [R, 1, F]
        let [r, _, f] = feats.dims();
        let feats = feats.reshape([r, f]);
        let zero = Tensor::<2>::zeros([1, f], &feats.device());
        let slots = Tensor::cat(vec![feats, zero], 0).select(0, batch.slot_index.clone()).reshape([s, n, f]);
        // The features' extents: the completed shapes when the model reads them, else the seen clouds.
        let extent_points = batch.completed_points.as_ref().unwrap_or(&batch.object_points);
        let [_, p, _] = extent_points.dims();
        let zero_cloud = Tensor::<3>::zeros([1, p, 3], &extent_points.device());
        let slot_points = Tensor::cat(vec![extent_points.clone(), zero_cloud.clone()], 0)
            .select(0, batch.slot_index.clone())
            .reshape([s, n, p, 3]);
        let support = SupportInputs {
            slot_points,
            tops: batch.support_tops.clone(),
            valid: batch.support_valid.clone(),
            half_extent: batch.half_extent.clone(),
            slot_valid: batch.slot_valid.clone(),
            walls: batch.wall_faces.clone(),
            wall_valid: batch.wall_valid.clone(),
        };
        let frame_support = batch.footprint_turns.as_ref().map(|turns| SupportInputs {
            slot_points: Tensor::cat(vec![extent_points.clone().matmul(turns.clone()), zero_cloud.clone()], 0)
                .select(0, batch.slot_index.clone())
                .reshape([s, n, p, 3]),
            ..support.clone()
        });
        let mut object_tokens = self.shape_proj.forward(slots) + self.flag_proj.forward(batch.moved.clone());
        if let (Some(mlp), Some(one_hot)) = (&self.label_mlp, &batch.label_one_hot) {
            object_tokens = object_tokens + mlp.forward(one_hot.clone());
        }
        // Environment: mini-PointNet per patch + centre embedding.
        let local = self.patch_encoder.forward(batch.env_offsets.clone()); // [S, M, 1, F]
        let [_, m, _, pf] = local.dims();
        let local = local.reshape([s, m, pf]);
        let env = self.env_norm.forward(self.patch_proj.forward(local) + self.centre_mlp.forward(batch.env_centres.clone()));
        let (env_keys, env_values) = self.blocks.iter().map(|b| b.cross_attn.context_kv(env.clone())).unzip();
        SceneEncoding { object_tokens, env_keys, env_values, pad_bias: batch.pad_bias.clone(), support, frame_support, footprint_cos_sin: batch.footprint_cos_sin.clone() }
    }

    /// Sinusoidal embedding of unit times `τ` `[B]` -> `[B, 2F]`:
    /// `[sin(1000 τ ω_i), cos(1000 τ ω_i)]`, `ω_i = 10000^(-i/F)`.
    pub fn time_embedding(&self, tau: Tensor<1>) -> Tensor<2> {
        let f = self.time_frequencies;
        let [b] = tau.dims();
        let freqs: Vec<f32> = (0..f).map(|i| (TIME_EMBEDDING_SCALE * TIME_EMBEDDING_BASE.powf(-(i as f64) / f as f64)) as f32).collect();
        let freqs = Tensor::<1>::from_data(TensorData::new(freqs, [f]), &tau.device()).reshape([1, f]).expand([b, f]);
        let arg = tau.reshape([b, 1]).expand([b, f]) * freqs;
        Tensor::cat(vec![arg.clone().sin(), arg.cos()], 1)
    }

    /// Predicts noise/velocity for noisy poses `x_t` `[S*G, N, 9]` at unit times `tau` `[S*G]`
    /// given an encoding of S scenes (G candidates per scene, scene-major order).
    pub fn denoise(&self, enc: &SceneEncoding, x_t: Tensor<3>, tau: Tensor<1>) -> Tensor<3> {
        let [sg, n, _] = x_t.dims();
        let s = enc.scenes();
        let g = sg / s.max(1);
        let d = enc.object_tokens.dims()[2];
        let per_scene = |t: Tensor<3>| -> Tensor<3> {
            if g == 1 {
                t
            } else {
                let [s, n, d] = t.dims();
                t.reshape([s, 1, n, d]).expand([s, g, n, d]).reshape([s * g, n, d])
            }
        };
        let tokens = per_scene(enc.object_tokens.clone());
        let time = self.time_mlp.forward(self.time_embedding(tau)).reshape([sg, 1, d]).expand([sg, n, d]);
        let frames = enc.footprint_cos_sin.clone().map(|cs| per_scene(cs));
        let pose_in = match &frames {
            Some(cs) => to_footprint_frame(x_t.clone(), cs.clone()),
            None => x_t.clone(),
        };
        let mut h = tokens + self.pose_mlp.forward(pose_in.clone()) + time;
        // The geometric features all turn the clouds by the same noisy rotations: one Gram-Schmidt.
        let feature_support = enc.frame_support.as_ref().unwrap_or(&enc.support);
        let columns = (self.support_mlp.is_some() || self.pair_mlp.is_some() || self.wall_mlp.is_some()).then(|| rotation_columns(&pose_in));
        if let (Some(mlp), Some(cols)) = (&self.support_mlp, &columns) {
            h = h + mlp.forward(support_features_of(feature_support, pose_in.clone(), cols));
        }
        // The pair and wall gaps read the same turned boxes.
        let boxes = match (&columns, self.pair_mlp.is_some() || self.wall_mlp.is_some()) {
            (Some(cols), true) => Some(turned_boxes(feature_support, pose_in, cols.clone())),
            _ => None,
        };
        if let (Some(mlp), Some((centre, extent))) = (&self.wall_mlp, &boxes) {
            h = h + mlp.forward(wall_features_of(feature_support, centre.clone(), extent.clone()));
        }
        if let (Some(mlp), Some((centre, extent))) = (&self.pair_mlp, boxes) {
            let (pairs, mask) = pair_features_of(feature_support, centre, extent);
            h = h + (mlp.forward(pairs) * mask).sum_dim(2).reshape([sg, n, d]);
        }
        let bias = enc.pad_bias.clone().map(|b| repeat_scenes(b, g));
        for (i, block) in self.blocks.iter().enumerate() {
            h = block.forward(h, bias.clone(), enc.env_keys[i].clone(), enc.env_values[i].clone());
        }
        let out = self.head.forward(self.out_norm.forward(h));
        match frames {
            Some(cs) => from_footprint_frame(out, cs),
            None => out,
        }
    }
}

/// Poses `x` `[B, N, 9]` in each object's footprint frame, given `(cos ψ, sin ψ)` `[B, N, 2]`.
///
/// The frame turns the observed cloud by `R_z(ψ)`, so a rotation `R` of the observed cloud is
/// `R' = R·R_z(ψ)` of the frame: its columns are `r1' = c·r1 + s·r2` and `r2' = −s·r1 + c·r2`
/// (`c = cos ψ`, `s = sin ψ`). The translation is unchanged (the turn is about the centroid).
/// The map is linear and orthogonal on the 9-vector, so Gaussian noise stays Gaussian and a
/// noise or velocity prediction in the frame maps back by the transpose
/// ([`from_footprint_frame`]).
pub fn to_footprint_frame(x: Tensor<3>, cos_sin: Tensor<3>) -> Tensor<3> {
    let (t, a1, a2, c, s) = rotation_parts(x, cos_sin);
    Tensor::cat(vec![t, a1.clone() * c.clone() + a2.clone() * s.clone(), a2 * c - a1 * s], 2)
}

/// The inverse of [`to_footprint_frame`]: `r1 = c·r1' − s·r2'`, `r2 = s·r1' + c·r2'`.
pub fn from_footprint_frame(x: Tensor<3>, cos_sin: Tensor<3>) -> Tensor<3> {
    let (t, a1, a2, c, s) = rotation_parts(x, cos_sin);
    Tensor::cat(vec![t, a1.clone() * c.clone() - a2.clone() * s.clone(), a1 * s + a2 * c], 2)
}

/// Translation, the two rotation columns and `cos ψ`, `sin ψ` broadcast to `[B, N, 3]`.
fn rotation_parts(x: Tensor<3>, cos_sin: Tensor<3>) -> (Tensor<3>, Tensor<3>, Tensor<3>, Tensor<3>, Tensor<3>) {
    let [b, n, _] = x.dims();
    let c = cos_sin.clone().narrow(2, 0, 1).expand([b, n, 3]);
    let s = cos_sin.narrow(2, 1, 1).expand([b, n, 3]);
    (x.clone().narrow(2, 0, 3), x.clone().narrow(2, 3, 3), x.narrow(2, 6, 3), c, s)
}

#[cfg(test)]
mod tests;
