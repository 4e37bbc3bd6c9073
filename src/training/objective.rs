//! Training objectives on the one pose network, chosen by [`Objective`]:
//!
//! * DDPM noise prediction (cosine schedule, `T` steps): draw `t ~ U{1..T}`, `ε ~ N(0, I)`,
//!   `x_t = √ᾱ_t x0 + √(1-ᾱ_t) ε`, regress the network output onto `ε`.
//! * Rectified flow: draw `t ~ U(0, 1)`, `x_t = (1-t) x0 + t ε`, regress onto `v = ε - x0`.
//!
//! Only moved objects are noised and scored; fixed objects are given their true pose `x0`
//! as input. The loss is the masked mean squared error
//! `L = Σ_{b,n} w_{bn} |ŷ_{bn} - y_{bn}|² / (9 Σ w_{bn})`, `w = 1` for real moved objects.
//! One scene encoding is reused at `K` noise levels (the batch is `S·K` noisy copies).
//!
//! Optionally ([`batch_loss`]'s `overlap_weight` λ) the network's clean-pose estimate `x̂0` is
//! also charged for objects overlapping more than in the data ([`overlap_loss`]):
//! `L = L_denoise + λ·L_overlap`. A third of raw prior samples put two objects into each other
//! (docs/results.md), an error the denoising loss alone weighs no more than any other.
//! Likewise ([`PoseLossWeights::support`] μ) for objects farther from any support than in the
//! data ([`support_loss`]): `L = L_denoise + λ·L_overlap + μ·L_support`. Half of the raw
//! samples float an object more than a centimetre or sink one into a board.
//! And ([`PoseLossWeights::tilt`] ν) for objects whose resting face is tilted off the data's
//! ([`tilt_loss`]): `+ ν·L_tilt`. A seventh of the objects of raw samples rest more than 5°
//! off every stable facet (docs/results.md).
//! And ([`PoseLossWeights::wall`] κ) for objects reaching deeper into the shelf's back or side
//! walls than in the data ([`wall_loss`]): `+ κ·L_wall`. Most raw samples that sink an object
//! into the shelf sink it into a wall, not a board (docs/results.md).

use crate::diffusion::{CosineSchedule, Objective};
use crate::geometry::{Pose9, Point};
use crate::model::network::{box_pairs, pose_boxes, repeat_scenes, rotation_columns, wall_gaps, SupportInputs};
use crate::model::{ModelConfig, ModelError, PoseModel, PreparedScene, SceneBatch};
use crate::dataset::Example;
use burn::prelude::*;
use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;
use rayon::prelude::*;

/// Mixed into an example's seed for its draw of "unknown" labels, a stream of its own.
const UNKNOWN_LABEL_STREAM: u64 = 0x6c61_6265_6c73; // "labels"

/// Smallest flow time drawn in training (keeps `t` away from exactly 0).
pub const MIN_TRAIN_FLOW_T: f64 = 1e-4;

/// Clean pose of padding slots: the identity at the centre. A zero pose has no rotation, and
/// Gram-Schmidt's norm `√0` would turn the (masked) gradients through it into NaN.
pub const PADDING_POSE: [f32; 9] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0];

/// A training example prepared for the network: inputs plus normalised target poses.
#[derive(Clone, Debug, PartialEq)]
pub struct TrainingScene {
    /// Network inputs (clouds, patches, normaliser, observed poses).
    pub scene: PreparedScene,
    /// Normalised target pose `x0` per object (fixed objects: their observed pose).
    pub target: Vec<[f32; 9]>,
    /// Which objects move.
    pub moved: Vec<bool>,
    /// Generator seed of the example.
    pub seed: u64,
}

/// Share of objects a label-conditioned model ([`InputFeatures::labels`](crate::model::InputFeatures::labels)) is trained on as
/// "unknown", so that a label it was not trained on still reads a trained input.
pub const UNKNOWN_LABEL_RATE: f64 = 0.1;

/// Prepares one example: clouds -> fixed-size inputs, targets -> normalised 9-D poses. With
/// [`InputFeatures::labels`](crate::model::InputFeatures::labels), each object is given its label, or "unknown" with probability
/// [`UNKNOWN_LABEL_RATE`] (drawn from the example's seed, so the same objects every epoch).
pub fn prepare_example(example: &Example, config: &ModelConfig) -> Result<TrainingScene, ModelError> {
    let clouds: Vec<&[Point]> = example.objects.iter().map(|o| o.points.as_slice()).collect();
    let completed: Vec<&[Point]> = example.objects.iter().map(|o| o.completed.as_slice()).collect();
    let mut scene = PreparedScene::with_perception(&example.env_points, &clouds, config, example.seed, &example.board_tops, &completed)?;
    if !config.inputs.labels.is_empty() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(example.seed ^ UNKNOWN_LABEL_STREAM);
        // "" is never one of a model's labels (`ModelConfig::validate`), so it reads "unknown".
        let labels: Vec<&str> = example.objects.iter().map(|o| if rng.random_bool(UNKNOWN_LABEL_RATE) { "" } else { o.label.as_str() }).collect();
        scene = scene.with_labels(&labels, config)?;
    }
    let mut target = Vec::with_capacity(example.objects.len());
    for (k, obj) in example.objects.iter().enumerate() {
        let pose = Pose9::from_rt(&obj.target_rotation, &obj.target_center.coords);
        if !pose.0.iter().all(|v| v.is_finite()) {
            return Err(ModelError::InvalidInput(format!("example {} object {k} has a non-finite target", example.seed)));
        }
        target.push(if obj.moved { scene.normalizer.to_normalized(&pose) } else { scene.observed_poses[k] });
    }
    let moved = example.objects.iter().map(|o| o.moved).collect();
    Ok(TrainingScene { scene, target, moved, seed: example.seed })
}

/// Prepares many examples in parallel; the first failing example's error is returned.
pub fn prepare_examples(examples: &[Example], config: &ModelConfig) -> Result<Vec<TrainingScene>, ModelError> {
    examples.par_iter().map(|e| prepare_example(e, config)).collect()
}

/// `S·K` noisy copies of a batch of scenes, with regression targets and loss weights.
#[derive(Clone, Debug)]
pub struct NoisyBatch {
    /// Noisy poses `[S·K, N, 9]` (scene-major: copy `k` of scene `s` is row `s·K + k`).
    pub x_t: Tensor<3>,
    /// Unit times `τ ∈ [0, 1]` fed to the network, `[S·K]`.
    pub tau: Tensor<1>,
    /// Regression target (`ε` or `v`), `[S·K, N, 9]`.
    pub target: Tensor<3>,
    /// Loss weight per slot, `[S·K, N, 9]` (1 for real moved objects).
    pub weight: Tensor<3>,
    /// `Σ w` over slots (objects, not coordinates).
    pub weight_sum: f32,
    /// Clean poses `x0` `[S·G, N, 9]` (fixed objects: their given pose; padding: [`PADDING_POSE`]).
    pub x0: Tensor<3>,
    /// Signal scale `a` of `x_t = a·x0 + b·ε` per row, `[S·K]` (DDPM `√ᾱ_t`, flow `1 − t`).
    pub signal: Tensor<1>,
    /// Noise scale `b` per row, `[S·K]` (DDPM `√(1 − ᾱ_t)`, flow `t`).
    pub noise: Tensor<1>,
}

/// Draws `k` noise levels and noise for each scene (see the module docs for the equations).
pub fn noisy_batch<R: Rng>(
    scenes: &[&TrainingScene],
    objective: Objective,
    schedule: &CosineSchedule,
    k: usize,
    rng: &mut R,
    device: &Device,
) -> NoisyBatch {
    let n_max = scenes.iter().map(|s| s.target.len()).max().unwrap_or(1);
    let rows = scenes.len() * k;
    let mut x_t = Vec::with_capacity(rows * n_max * 9);
    let mut target = Vec::with_capacity(rows * n_max * 9);
    let mut weight = Vec::with_capacity(rows * n_max * 9);
    let mut tau = Vec::with_capacity(rows);
    let mut clean = Vec::with_capacity(rows * n_max * 9);
    let (mut signal, mut noise) = (Vec::with_capacity(rows), Vec::with_capacity(rows));
    let mut weight_sum = 0.0f32;
    let steps = schedule.steps().max(1);
    for scene in scenes {
        for _ in 0..k {
            let (a, b, unit) = match objective {
                Objective::Ddpm => {
                    let t = rng.random_range(1..=steps);
                    let ab = schedule.alpha_bar(t);
                    (ab.sqrt() as f32, (1.0 - ab).sqrt() as f32, t as f64 / steps as f64)
                }
                Objective::Flow => {
                    let t = rng.random_range(MIN_TRAIN_FLOW_T..1.0);
                    ((1.0 - t) as f32, t as f32, t)
                }
            };
            tau.push(unit as f32);
            signal.push(a);
            noise.push(b);
            for n in 0..n_max {
                let real_moved = n < scene.target.len() && scene.moved[n];
                for c in 0..9 {
                    let eps: f32 = rng.sample(StandardNormal);
                    if n >= scene.target.len() {
                        x_t.push(0.0);
                        target.push(0.0);
                        weight.push(0.0);
                        clean.push(PADDING_POSE[c]);
                        continue;
                    }
                    let x0 = scene.target[n][c];
                    clean.push(x0);
                    if real_moved {
                        x_t.push(a * x0 + b * eps);
                        target.push(match objective {
                            Objective::Ddpm => eps,
                            Objective::Flow => eps - x0,
                        });
                        weight.push(1.0);
                    } else {
                        x_t.push(x0);
                        target.push(0.0);
                        weight.push(0.0);
                    }
                }
                if real_moved {
                    weight_sum += 1.0;
                }
            }
        }
    }
    NoisyBatch {
        x_t: Tensor::from_data(TensorData::new(x_t, [rows, n_max, 9]), device),
        tau: Tensor::from_data(TensorData::new(tau, [rows]), device),
        target: Tensor::from_data(TensorData::new(target, [rows, n_max, 9]), device),
        weight: Tensor::from_data(TensorData::new(weight, [rows, n_max, 9]), device),
        weight_sum,
        x0: Tensor::from_data(TensorData::new(clean, [rows, n_max, 9]), device),
        signal: Tensor::from_data(TensorData::new(signal, [rows]), device),
        noise: Tensor::from_data(TensorData::new(noise, [rows]), device),
    }
}

/// Batches the scenes' inputs (moved masks included) on `device`.
pub fn scene_batch(scenes: &[&TrainingScene], config: &ModelConfig, device: &Device) -> Result<SceneBatch, ModelError> {
    let prepared: Vec<&PreparedScene> = scenes.iter().map(|s| &s.scene).collect();
    let moved: Vec<&[bool]> = scenes.iter().map(|s| s.moved.as_slice()).collect();
    SceneBatch::new(&prepared, &moved, config, device)
}

/// Weights of the pose terms [`batch_loss`] adds to the denoising loss (0 = off).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseLossWeights {
    /// `λ` of [`overlap_loss`].
    pub overlap: f64,
    /// Power `p` of [`overlap_loss`]'s row weight `ᾱ^p`.
    pub overlap_power: f64,
    /// `μ` of [`support_loss`].
    pub support: f64,
    /// Power `p` of [`support_loss`]'s row weight `ᾱ^p`.
    pub support_power: f64,
    /// `ν` of [`tilt_loss`].
    pub tilt: f64,
    /// Power `p` of [`tilt_loss`]'s row weight `ᾱ^p`.
    pub tilt_power: f64,
    /// `κ` of [`wall_loss`].
    pub wall: f64,
    /// Power `p` of [`wall_loss`]'s row weight `ᾱ^p`.
    pub wall_power: f64,
}

impl Default for PoseLossWeights {
    fn default() -> PoseLossWeights {
        PoseLossWeights {
            overlap: 0.0,
            overlap_power: 1.0,
            support: 0.0,
            support_power: 1.0,
            tilt: 0.0,
            tilt_power: DEFAULT_TILT_POWER,
            wall: 0.0,
            wall_power: DEFAULT_WALL_POWER,
        }
    }
}

/// The losses of one batch: what is minimised and its parts.
#[derive(Clone, Debug)]
pub struct BatchLoss {
    /// `L_denoise + λ·L_overlap + μ·L_support + ν·L_tilt + κ·L_wall`, one element
    /// (differentiable on an autodiff device).
    pub total: Tensor<1>,
    /// The masked MSE of the module docs.
    pub denoise: Tensor<1>,
    /// [`overlap_loss`] of the batch's clean-pose estimates; `None` when `λ = 0`.
    pub overlap: Option<Tensor<1>>,
    /// [`support_loss`] of the batch's clean-pose estimates; `None` when `μ = 0`.
    pub support: Option<Tensor<1>>,
    /// [`tilt_loss`] of the batch's clean-pose estimates; `None` when `ν = 0`.
    pub tilt: Option<Tensor<1>>,
    /// [`wall_loss`] of the batch's clean-pose estimates; `None` when `κ = 0`.
    pub wall: Option<Tensor<1>>,
}

/// Masked MSE of the network on a noisy batch, plus the weighted [`overlap_loss`],
/// [`support_loss`], [`tilt_loss`] and [`wall_loss`] of its clean-pose estimates: encode the
/// `S` scenes once, predict all `S·K` copies.
pub fn batch_loss(model: &PoseModel, batch: &SceneBatch, noisy: &NoisyBatch, objective: Objective, weights: PoseLossWeights) -> BatchLoss {
    let encoding = model.encode(batch);
    let pred = model.denoise(&encoding, noisy.x_t.clone(), noisy.tau.clone());
    let err = (pred.clone() - noisy.target.clone()).square() * noisy.weight.clone();
    let denoise = err.sum().div_scalar((noisy.weight_sum.max(1.0) * 9.0) as f64);
    if weights.overlap <= 0.0 && weights.support <= 0.0 && weights.tilt <= 0.0 && weights.wall <= 0.0 {
        return BatchLoss { total: denoise.clone(), denoise, overlap: None, support: None, tilt: None, wall: None };
    }
    let x_hat = clean_estimate(noisy, pred, objective);
    let tilt = (weights.tilt > 0.0).then(|| tilt_loss(x_hat.clone(), noisy, weights.tilt_power));
    let (mut overlap, mut support, mut wall) = (None, None, None);
    if weights.overlap > 0.0 || weights.support > 0.0 || weights.wall > 0.0 {
        let support_inputs = &encoding.support;
        let estimate = BoxGeometry::of(support_inputs, x_hat);
        let data = BoxGeometry::of(support_inputs, noisy.x0.clone());
        overlap = (weights.overlap > 0.0).then(|| overlap_of(&estimate, &data, noisy, weights.overlap_power));
        support = (weights.support > 0.0).then(|| support_of(support_inputs, &estimate, &data, noisy, weights.support_power));
        wall = (weights.wall > 0.0).then(|| wall_of(support_inputs, &estimate, &data, noisy, weights.wall_power));
    }
    let mut total = denoise.clone();
    for (term, weight) in [(&overlap, weights.overlap), (&support, weights.support), (&tilt, weights.tilt), (&wall, weights.wall)] {
        if let Some(t) = term {
            total = total + t.clone().mul_scalar(weight);
        }
    }
    BatchLoss { total, denoise, overlap, support, tilt, wall }
}

/// Floor on the signal scale `a` when a DDPM prediction is turned into a clean pose (the
/// noisiest rows, whose overlap terms are weighted by `a² ≈ 0` anyway).
pub const MIN_SIGNAL_SCALE: f32 = 1e-2;
/// Length (metres) one unit of [`overlap_loss`]'s residuals stands for: a centimetre, twice
/// the judge's penetration tolerance.
pub const OVERLAP_SCALE_M: f32 = 0.01;

/// The network's estimate of the clean poses from its prediction `pred` at `x_t = a·x0 + b·ε`:
/// DDPM `x̂0 = (x_t − b·ε̂) / a`; flow (`v = ε − x0`, `a + b = 1`) `x̂0 = x_t − b·v̂`. Fixed
/// objects and padding keep their given `x0`.
pub fn clean_estimate(noisy: &NoisyBatch, pred: Tensor<3>, objective: Objective) -> Tensor<3> {
    let [rows, n, _] = noisy.x_t.dims();
    let per_row = |t: &Tensor<1>| t.clone().reshape([rows, 1, 1]).expand([rows, n, 9]);
    let b = per_row(&noisy.noise);
    let estimate = match objective {
        Objective::Ddpm => (noisy.x_t.clone() - pred * b) / per_row(&noisy.signal).clamp_min(MIN_SIGNAL_SCALE),
        Objective::Flow => noisy.x_t.clone() - pred * b,
    };
    let moved = noisy.weight.clone();
    estimate * moved.clone() + noisy.x0.clone() * moved.neg().add_scalar(1.0)
}

/// Overlap loss of clean-pose estimates `x̂0` `[S·K, N, 9]`: how much more the objects'
/// boxes ([`pose_boxes`]) overlap than in the data `x0`, in units of [`OVERLAP_SCALE_M`].
///
/// Overlap of a pair: `d_ij = max(0, −max_a q_a)` with `q` the box gaps of [`box_pairs`] (the
/// depth along the axis that would separate them). With `ρ(u) = √(1 + u²) − 1` (quadratic
/// near 0, linear far out, so the blurred estimates of noisy rows do not dominate), `s` =
/// [`OVERLAP_SCALE_M`] and row weight `w = a^(2p)` (`ᾱ_t^p` for DDPM, so pure-noise rows count
/// for nothing; `power` p = 1 is the shipped prior's, larger keeps only the nearly clean
/// rows): `L = Σ w·ρ(max(0, d_ij(x̂0) − d_ij(x0)) / s) / #pairs`, the pairs being real,
/// distinct slots with at least one moved object. Only overlap beyond the data's is charged,
/// because the boxes of turned or round objects overlap where the objects do not.
pub fn overlap_loss(support: &SupportInputs, estimate: Tensor<3>, noisy: &NoisyBatch, power: f64) -> Tensor<1> {
    overlap_of(&BoxGeometry::of(support, estimate), &BoxGeometry::of(support, noisy.x0.clone()), noisy, power)
}

/// The boxes of one set of poses `[S·G, N, 9]` and their pairwise gaps, shared by
/// [`overlap_loss`] and [`support_loss`] so each pose set is boxed once per batch.
struct BoxGeometry {
    /// Box centres `[S·G, N, 3]` ([`pose_boxes`]).
    centre: Tensor<3>,
    /// Box half-sizes `[S·G, N, 3]`.
    extent: Tensor<3>,
    /// Per-axis pair gaps `[S·G, N, N, 3]` ([`box_pairs`]).
    gap: Tensor<4>,
    /// Pair mask `[S·G, N, N, 1]`.
    mask: Tensor<4>,
}

impl BoxGeometry {
    fn of(support: &SupportInputs, x: Tensor<3>) -> BoxGeometry {
        let (centre, extent) = pose_boxes(support, x);
        let (_, gap, mask) = box_pairs(support, centre.clone(), extent.clone());
        BoxGeometry { centre, extent, gap, mask }
    }
}

/// [`overlap_loss`] of boxed estimates and data.
fn overlap_of(estimate: &BoxGeometry, data: &BoxGeometry, noisy: &NoisyBatch, power: f64) -> Tensor<1> {
    let [rows, n, _] = estimate.centre.dims();
    let depth = |g: &BoxGeometry| g.gap.clone().max_dim(3).neg().clamp_min(0.0).reshape([rows, n, n]);
    let (overlap, mask) = (depth(estimate), estimate.mask.clone().reshape([rows, n, n]));
    let overlap0 = depth(data);
    // A pair counts when either object moves: 1 − (1 − m_i)(1 − m_j).
    let still = noisy.weight.clone().narrow(2, 0, 1).neg().add_scalar(1.0); // [rows, N, 1]
    let either = (still.clone().reshape([rows, n, 1]).expand([rows, n, n]) * still.reshape([rows, 1, n]).expand([rows, n, n])).neg().add_scalar(1.0);
    let pairs = mask * either;
    let excess = (overlap - overlap0.detach()).clamp_min(0.0) / OVERLAP_SCALE_M;
    let row_weight = level_weight(noisy, power).reshape([rows, 1, 1]).expand([rows, n, n]);
    (pseudo_huber(excess) * pairs.clone() * row_weight).sum() / pairs.sum().clamp_min(1.0)
}

/// Length (metres) one unit of [`support_loss`]'s residuals stands for: the judge's 1 cm
/// support tolerance.
pub const SUPPORT_SCALE_M: f32 = 0.01;
/// Distance (metres) that stands for "not a support": a padding board, or an object whose
/// footprint is elsewhere. Farther than any shelf is tall, so a real support always wins.
const NOT_A_SUPPORT_M: f32 = 10.0;

/// Every object's distance (metres) from its lowest point to the nearest support under poses
/// `x` `[S·G, N, 9]`, `[S·G, N]`: `d_i = min(min_b |z_i − top_b|, min_j |z_i − top_j|)` with
/// `z_i = o_z − e_z` the bottom of its box ([`pose_boxes`]), `top_b` the real boards' tops and
/// `top_j = o_z + e_z` the top of any other object whose box footprint overlaps its own in x
/// and y (the footprint test is a mask, not differentiated).
pub fn support_distance(support: &SupportInputs, x: Tensor<3>) -> Tensor<2> {
    distance_of(support, &BoxGeometry::of(support, x))
}

/// [`support_distance`] of boxed poses.
fn distance_of(support: &SupportInputs, boxes: &BoxGeometry) -> Tensor<2> {
    let [rows, n, _] = boxes.centre.dims();
    let [s, b] = support.tops.dims();
    let g = rows / s.max(1);
    let (z, e) = (boxes.centre.clone().narrow(2, 2, 1), boxes.extent.clone().narrow(2, 2, 1));
    let (bottom, top) = ((z.clone() - e.clone()).reshape([rows, n]), (z + e).reshape([rows, n]));
    let tops = repeat_scenes(support.tops.clone(), g).reshape([rows, 1, b]).expand([rows, n, b]);
    let not_board = repeat_scenes(support.valid.clone(), g).reshape([rows, 1, b]).expand([rows, n, b]).neg().add_scalar(1.0);
    let to_board = (bottom.clone().reshape([rows, n, 1]).expand([rows, n, b]) - tops).abs() + not_board * NOT_A_SUPPORT_M;
    let footprint = boxes.gap.clone().narrow(3, 0, 2).max_dim(3).lower_elem(0.0).float() * boxes.mask.clone(); // [rows, N, N, 1]
    let not_under = footprint.reshape([rows, n, n]).detach().neg().add_scalar(1.0);
    let to_object = (bottom.reshape([rows, n, 1]).expand([rows, n, n]) - top.reshape([rows, 1, n]).expand([rows, n, n])).abs() + not_under * NOT_A_SUPPORT_M;
    Tensor::cat(vec![to_board.min_dim(2), to_object.min_dim(2)], 2).min_dim(2).reshape([rows, n])
}

/// Support loss of clean-pose estimates `x̂0` `[S·G, N, 9]`: how much farther each moved
/// object is from its nearest support ([`support_distance`]) than in the data `x0`, in units
/// of [`SUPPORT_SCALE_M`].
///
/// With `ρ(u) = √(1 + u²) − 1` and row weight `w = a^(2p)` (`ᾱ_t^p` for DDPM; `p = 1` is
/// [`overlap_loss`]'s weight): `L = Σ w·m_i·ρ(max(0, d_i(x̂0) − d_i(x0)) / s) / Σ m_i`,
/// `m_i = 1` for real moved objects. A larger `p` leaves the noisy rows out, whose estimate is
/// a posterior mean blurred between boards that no support can fit.
///
/// The distance is unsigned, so a floating object is pulled down and a sunk one up. Only the
/// excess over the data's distance is charged, because boxes of the completed shapes rest a
/// few millimetres off the boards where the objects themselves touch them, and an object on a
/// support the model is not given (another object's curved top) has its data distance as slack.
pub fn support_loss(support: &SupportInputs, estimate: Tensor<3>, noisy: &NoisyBatch, power: f64) -> Tensor<1> {
    support_of(support, &BoxGeometry::of(support, estimate), &BoxGeometry::of(support, noisy.x0.clone()), noisy, power)
}

/// [`support_loss`] of boxed estimates and data.
fn support_of(support: &SupportInputs, estimate: &BoxGeometry, data: &BoxGeometry, noisy: &NoisyBatch, power: f64) -> Tensor<1> {
    let excess = (distance_of(support, estimate) - distance_of(support, data).detach()).clamp_min(0.0) / SUPPORT_SCALE_M;
    moved_mean(pseudo_huber(excess), noisy, power)
}

/// `ρ(u) = √(1 + u²) − 1`: quadratic near 0, linear far out, so the blurred estimates of noisy
/// rows do not dominate a pose term.
fn pseudo_huber<const D: usize>(u: Tensor<D>) -> Tensor<D> {
    (u.square() + 1.0).sqrt() - 1.0
}

/// Weight of each row's noise level in a pose term, `a^(2p)` (`ᾱ_t^p` for DDPM), `[S·G]`.
fn level_weight(noisy: &NoisyBatch, power: f64) -> Tensor<1> {
    noisy.signal.clone().square().powf_scalar(power)
}

/// Mean of per-object costs `c` `[S·G, N]` over the real moved objects, each row weighted by
/// `a^(2p)` (`ᾱ_t^p` for DDPM): `Σ a^(2p)·m_i·c_i / Σ m_i`.
fn moved_mean(cost: Tensor<2>, noisy: &NoisyBatch, power: f64) -> Tensor<1> {
    let [rows, n] = cost.dims();
    let moved = noisy.weight.clone().narrow(2, 0, 1).reshape([rows, n]);
    let row_weight = level_weight(noisy, power).reshape([rows, 1]).expand([rows, n]);
    (cost * moved.clone() * row_weight).sum() / moved.sum().clamp_min(1.0)
}

/// Tilt (radians) one unit of [`tilt_loss`]'s residual stands for: the judge's 5° settle turn.
pub const TILT_SCALE_RAD: f32 = crate::sim::place::SETTLE_MAX_TURN;
/// Default power `p` of [`tilt_loss`]'s row weight `ᾱ^p`: the support loss's shipped power,
/// which keeps only the nearly clean rows (a tilt is only meaningful once a face is chosen).
pub const DEFAULT_TILT_POWER: f64 = 8.0;

/// The world's up direction in each object's own frame under poses `x` `[S·G, N, 9]`:
/// `u = Rᵀ e_z = (R_31, R_32, R_33)`, the z components of the rotation columns `[S·G, N, 3]`.
/// It says which face of the object points down, whatever its turn about the vertical.
pub fn object_up(x: Tensor<3>) -> Tensor<3> {
    let [c1, c2, c3] = rotation_columns(&x);
    Tensor::cat(vec![c1.narrow(2, 2, 1), c2.narrow(2, 2, 1), c3.narrow(2, 2, 1)], 2)
}

/// Tilt loss of clean-pose estimates `x̂0` `[S·G, N, 9]`: how far each moved object's resting
/// face is tilted from the data's, in units of [`TILT_SCALE_RAD`].
///
/// With `û_i`, `u_i` the up directions of [`object_up`] under `x̂0` and `x0`, the chord
/// `c_i = |û_i − u_i| = 2 sin(θ_i / 2)` of the tilt angle `θ_i` and `c_s = 2 sin(θ_s / 2)` for
/// `θ_s` = [`TILT_SCALE_RAD`]: `L = Σ a^(2p)·m_i·ρ(c_i / c_s) / Σ m_i`. A turn about the
/// vertical costs nothing (`u` is unchanged), so a symmetric object keeps its free yaw.
pub fn tilt_loss(estimate: Tensor<3>, noisy: &NoisyBatch, power: f64) -> Tensor<1> {
    let [rows, n, _] = estimate.dims();
    let unit = 2.0 * (TILT_SCALE_RAD / 2.0).sin();
    let chord_sq = (object_up(estimate) - object_up(noisy.x0.clone()).detach()).square().sum_dim(2).reshape([rows, n]);
    // ρ(c / c_s) = √(1 + c² / c_s²) − 1, written with c² so it stays smooth at c = 0.
    moved_mean((chord_sq / (unit * unit) + 1.0).sqrt() - 1.0, noisy, power)
}

/// Default power `p` of [`wall_loss`]'s row weight `ᾱ^p`: the support loss's shipped power, for
/// the same reason (only a nearly clean estimate stands at one place along the wall).
pub const DEFAULT_WALL_POWER: f64 = 8.0;

/// Wall loss of clean-pose estimates `x̂0` `[S·G, N, 9]`: how much deeper each moved object's
/// box reaches into the shelf's back and side walls than in the data, in units of
/// [`OVERLAP_SCALE_M`] (a penetration, like an overlap).
///
/// With `g_iw` the gap of object `i`'s box to wall `w`'s inner face ([`wall_gaps`], positive
/// inside the shelf), `v_w` the wall's validity and depth `d_iw = v_w·max(0, −g_iw)`:
/// `L = Σ a^(2p)·m_i·Σ_w ρ(max(0, d_iw(x̂0) − d_iw(x0)) / s) / Σ m_i`, `ρ` the pseudo-Huber of
/// [`overlap_loss`]. Only depth beyond the data's is charged, because the boxes of round or
/// turned objects reach past a wall their meshes stand clear of. The walls are only known to
/// a model with [`crate::model::InputFeatures::wall_features`]; without them the loss is 0.
pub fn wall_loss(support: &SupportInputs, estimate: Tensor<3>, noisy: &NoisyBatch, power: f64) -> Tensor<1> {
    wall_of(support, &BoxGeometry::of(support, estimate), &BoxGeometry::of(support, noisy.x0.clone()), noisy, power)
}

/// [`wall_loss`] of boxed estimates and data.
fn wall_of(support: &SupportInputs, estimate: &BoxGeometry, data: &BoxGeometry, noisy: &NoisyBatch, power: f64) -> Tensor<1> {
    let depth = |g: &BoxGeometry| {
        let (gap, valid) = wall_gaps(support, g.centre.clone(), g.extent.clone());
        gap.neg().clamp_min(0.0) * valid
    };
    let excess = (depth(estimate) - depth(data).detach()).clamp_min(0.0) / OVERLAP_SCALE_M;
    let [rows, n, _] = excess.dims();
    moved_mean(pseudo_huber(excess).sum_dim(2).reshape([rows, n]), noisy, power)
}

#[cfg(test)]
pub(crate) mod tests;
