//! The training loop: AdamW with linear warm-up and cosine learning-rate decay, global-norm
//! gradient clipping, EMA weights, validation each epoch, checkpoint + resume, several noise
//! levels per scene encoding, determinism by seed, progress bar, CSV loss curve and PNG plot.
//!
//! Learning rate at progress `p ∈ [0, 1]` (fraction of steps, or of the time budget, whichever
//! is further) and step `i`: `lr = lr0 · min(1, (i+1)/warmup) · (r + (1-r)·½(1 + cos πp))`,
//! `r = min_lr_ratio`. Gradient clipping rescales all gradients by `min(1, c / ‖g‖₂)` with
//! `‖g‖₂` over every parameter. EMA: `θ̄ ← β θ̄ + (1-β) θ`, `β = min(decay, (1+i)/(10+i))`.
//!
//! Determinism: parameters are drawn from a private ChaCha stream of `seed`; shuffling and noise use
//! ChaCha streams derived from `(seed, epoch)` and `(seed, step)`, so a run (and a run resumed
//! from an epoch checkpoint) is reproducible — except when a time budget stops it.

use super::objective::{batch_loss, noisy_batch, prepare_examples, scene_batch, PoseLossWeights, TrainingScene, DEFAULT_TILT_POWER, DEFAULT_WALL_POWER};
use crate::diffusion::CosineSchedule;
use crate::model::io::{load_weights_adding, load_weights_into};
use crate::model::{save_model, ModelConfig, ModelError, PoseModel};
use crate::dataset::Example;
use burn::module::{ModuleMapper, ModuleVisitor, Param, ParamId};
use burn::optim::{AdamWConfig, GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use burn::store::{BurnpackStore, ModuleSnapshot};
use indicatif::{ProgressBar, ProgressStyle};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// File name of the final (EMA) weights inside the output directory.
pub const WEIGHTS_FILE: &str = "model.bpk";
/// File name of the training config written next to the weights.
pub const TRAIN_CONFIG_FILE: &str = "train_config.json";
/// Per-epoch loss curve.
pub const LOSS_CSV_FILE: &str = "loss.csv";
/// Per-step (smoothed) training loss.
pub const STEP_CSV_FILE: &str = "loss_steps.csv";
/// Loss-curve plot.
pub const PLOT_FILE: &str = "loss.png";
/// Sub-directory holding the resumable checkpoint.
pub const CHECKPOINT_DIR: &str = "checkpoint";
/// Training steps averaged into one row of the step CSV.
pub const LOG_EVERY: usize = 20;
/// Seed of the fixed validation noise stream. It is the same for every training seed, so the
/// validation losses of runs at different seeds are measured on the same noise and compare.
pub const VALIDATION_SEED: u64 = 0x5eed_0f_7a1;
/// Odd multiplier that spreads step/epoch indices over ChaCha seeds.
const SEED_MIX: u64 = 0x9e37_79b9_7f4a_7c15;

/// Errors of the training loop.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// Model inputs, configs or weight files.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// An unusable training configuration.
    #[error("invalid training config: {0}")]
    Config(String),
    /// No training (or validation) scenes.
    #[error("no {0} examples")]
    NoData(&'static str),
    /// A file could not be written or read.
    #[error("i/o error on {}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A checkpoint that cannot be resumed from.
    #[error("checkpoint {} cannot be resumed: {reason}", path.display())]
    Checkpoint {
        /// The checkpoint directory.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// The loss became NaN or infinite.
    #[error("training diverged at step {step} (loss {loss})")]
    Diverged {
        /// Step index.
        step: usize,
        /// The offending loss value.
        loss: f32,
    },
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> TrainError + '_ {
    move |source| TrainError::Io { path: path.to_path_buf(), source }
}

/// Training hyper-parameters (JSON; every field has a default).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// Architecture, objective (DDPM/flow) and DDPM's T.
    pub model: ModelConfig,
    /// Number of passes over the training scenes.
    pub epochs: usize,
    /// Stop (and finish cleanly) after this many minutes; `None` = run all epochs.
    pub time_budget_minutes: Option<f64>,
    /// Hard cap on optimiser steps (for tests and quick runs); `None` = no cap.
    pub max_steps: Option<usize>,
    /// Scenes per optimiser step.
    pub batch_size: usize,
    /// Noise levels evaluated per scene encoding (K).
    pub noise_levels: usize,
    /// Peak learning rate.
    pub lr: f64,
    /// Final learning rate as a fraction of the peak.
    pub min_lr_ratio: f64,
    /// AdamW decoupled weight decay.
    pub weight_decay: f64,
    /// Linear warm-up steps.
    pub warmup_steps: usize,
    /// Global gradient-norm clip (`<= 0` disables).
    pub grad_clip: f64,
    /// EMA decay β.
    pub ema_decay: f64,
    /// Seed of everything random.
    pub seed: u64,
    /// Weight `λ` of the overlap loss of the clean-pose estimates (`objective::overlap_loss`)
    /// added to the denoising loss; 0 trains on denoising alone.
    pub overlap_weight: f64,
    /// Power `p` of the overlap loss's row weight `ᾱ^p` (1, the default, is the weight the
    /// shipped prior was trained with).
    pub overlap_power: f64,
    /// Weight `μ` of the support loss of the clean-pose estimates (`objective::support_loss`):
    /// objects farther from a board or object top than in the data; 0 = off.
    pub support_weight: f64,
    /// Power `p` of the support loss's row weight `ᾱ^p` (1 weighs rows as the overlap loss
    /// does; larger keeps only the nearly clean rows).
    pub support_power: f64,
    /// Weight `ν` of the tilt loss of the clean-pose estimates (`objective::tilt_loss`):
    /// objects' resting faces tilted off the data's; 0 = off.
    pub tilt_weight: f64,
    /// Power `p` of the tilt loss's row weight `ᾱ^p` (`objective::DEFAULT_TILT_POWER`).
    pub tilt_power: f64,
    /// Weight `κ` of the wall loss of the clean-pose estimates (`objective::wall_loss`):
    /// objects' boxes reaching deeper into the shelf's walls than in the data; 0 = off. Needs
    /// a model with `wall_features` (the others are not given the walls).
    pub wall_weight: f64,
    /// Power `p` of the wall loss's row weight `ᾱ^p` (`objective::DEFAULT_WALL_POWER`).
    pub wall_power: f64,
    /// Weights (`model.bpk` of the same architecture) a fresh run starts from instead of a
    /// seeded initialisation: a fine-tune, e.g. at a finer DDPM T. Ignored when resuming.
    pub init_weights: Option<PathBuf>,
    /// Resume from `out_dir/checkpoint` when present.
    pub resume: bool,
    /// Show a progress bar on stderr.
    pub progress: bool,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            model: ModelConfig::default(),
            epochs: 200,
            time_budget_minutes: None,
            max_steps: None,
            batch_size: 16,
            noise_levels: 4,
            lr: 5e-4,
            min_lr_ratio: 0.05,
            weight_decay: 1e-2,
            warmup_steps: 200,
            grad_clip: 1.0,
            ema_decay: 0.999,
            seed: 0,
            overlap_weight: 0.0,
            overlap_power: 1.0,
            support_weight: 0.0,
            support_power: 1.0,
            tilt_weight: 0.0,
            tilt_power: DEFAULT_TILT_POWER,
            wall_weight: 0.0,
            wall_power: DEFAULT_WALL_POWER,
            init_weights: None,
            resume: true,
            progress: true,
        }
    }
}

impl TrainConfig {
    /// Checks the hyper-parameters; names the offending field.
    pub fn validate(&self) -> Result<(), TrainError> {
        self.model.validate()?;
        if self.epochs == 0 || self.batch_size == 0 || self.noise_levels == 0 {
            return Err(TrainError::Config("`epochs`, `batch_size` and `noise_levels` must be positive".into()));
        }
        if !(self.lr > 0.0 && self.lr.is_finite()) {
            return Err(TrainError::Config("`lr` must be positive".into()));
        }
        if !(0.0..1.0).contains(&self.ema_decay) {
            return Err(TrainError::Config("`ema_decay` must be in [0, 1)".into()));
        }
        if !(0.0..=1.0).contains(&self.min_lr_ratio) {
            return Err(TrainError::Config("`min_lr_ratio` must be in [0, 1]".into()));
        }
        let pose_terms = [
            (self.overlap_weight, "overlap_weight"),
            (self.overlap_power, "overlap_power"),
            (self.support_weight, "support_weight"),
            (self.support_power, "support_power"),
            (self.tilt_weight, "tilt_weight"),
            (self.tilt_power, "tilt_power"),
            (self.wall_weight, "wall_weight"),
            (self.wall_power, "wall_power"),
        ];
        for (value, field) in pose_terms {
            if !(value >= 0.0 && value.is_finite()) {
                return Err(TrainError::Config(format!("`{field}` must be >= 0")));
            }
        }
        if self.wall_weight > 0.0 && !self.model.inputs.wall_features {
            return Err(TrainError::Config("`wall_weight` needs a model with `wall_features` (only it is given the walls)".into()));
        }
        if self.weight_decay < 0.0 {
            return Err(TrainError::Config("`weight_decay` must be >= 0".into()));
        }
        if let Some(m) = self.time_budget_minutes {
            if !(m > 0.0) {
                return Err(TrainError::Config("`time_budget_minutes` must be positive".into()));
            }
        }
        Ok(())
    }

    /// The weights of the pose terms added to the denoising loss.
    pub fn pose_loss_weights(&self) -> PoseLossWeights {
        PoseLossWeights {
            overlap: self.overlap_weight,
            overlap_power: self.overlap_power,
            support: self.support_weight,
            support_power: self.support_power,
            tilt: self.tilt_weight,
            tilt_power: self.tilt_power,
            wall: self.wall_weight,
            wall_power: self.wall_power,
        }
    }

    /// Learning rate at step `step` and progress `p` (see the module docs).
    pub fn learning_rate(&self, step: usize, progress: f64) -> f64 {
        cosine_warmup_lr(self.lr, self.warmup_steps, self.min_lr_ratio, step, progress)
    }
}

/// Linear warm-up then cosine decay:
/// `lr = peak · min(1, (step+1)/warmup) · (r + (1 - r) · ½(1 + cos(π p)))`, `p ∈ [0, 1]` the
/// run's progress and `r` the final fraction of the peak.
pub fn cosine_warmup_lr(peak: f64, warmup_steps: usize, min_ratio: f64, step: usize, progress: f64) -> f64 {
    let warm = if warmup_steps == 0 { 1.0 } else { ((step + 1) as f64 / warmup_steps as f64).min(1.0) };
    let cosine = 0.5 * (1.0 + (std::f64::consts::PI * progress.clamp(0.0, 1.0)).cos());
    peak * warm * (min_ratio + (1.0 - min_ratio) * cosine)
}

/// One row of the per-epoch loss curve.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpochRecord {
    /// Epoch index (1-based).
    pub epoch: usize,
    /// Optimiser steps taken so far.
    pub step: usize,
    /// Mean training loss over the epoch.
    pub train_loss: f64,
    /// Validation loss of the EMA weights (fixed noise).
    pub val_loss: f64,
    /// Learning rate at the end of the epoch.
    pub lr: f64,
    /// Wall-clock seconds of training so far.
    pub elapsed_s: f64,
    /// Mean overlap loss over the epoch (unweighted; 0 when the run has none).
    #[serde(default)]
    pub overlap_loss: f64,
    /// Mean support loss over the epoch (unweighted; 0 when the run has none).
    #[serde(default)]
    pub support_loss: f64,
    /// Mean tilt loss over the epoch (unweighted; 0 when the run has none).
    #[serde(default)]
    pub tilt_loss: f64,
    /// Mean wall loss over the epoch (unweighted; 0 when the run has none).
    #[serde(default)]
    pub wall_loss: f64,
}

/// What a training run produced.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TrainReport {
    /// Epochs completed (including resumed ones).
    pub epochs: usize,
    /// Optimiser steps taken.
    pub steps: usize,
    /// Mean training loss of the last epoch.
    pub final_train_loss: f64,
    /// Validation loss of the final EMA weights.
    pub final_val_loss: f64,
    /// Best validation loss seen.
    pub best_val_loss: f64,
    /// Wall-clock training seconds, summed over every resumed run.
    pub elapsed_s: f64,
    /// Mean seconds per optimiser step.
    pub seconds_per_step: f64,
    /// Final EMA weights (config JSON next to it).
    pub weights: PathBuf,
    /// Per-epoch CSV.
    pub loss_csv: PathBuf,
    /// Loss plot (`None` if it could not be drawn).
    pub loss_plot: Option<PathBuf>,
    /// Whether the run resumed from a checkpoint.
    pub resumed: bool,
    /// Per-epoch history.
    pub history: Vec<EpochRecord>,
}

/// Saved progress of a run (JSON in the checkpoint directory).
#[derive(Clone, Debug, Serialize, Deserialize)]
struct CheckpointState {
    config: TrainConfig,
    epochs_done: usize,
    step: usize,
    elapsed_s: f64,
    history: Vec<EpochRecord>,
    step_log: Vec<(usize, f64)>,
}

/// Collects every float parameter of a module, flattened, by id.
struct ParamCollector {
    params: HashMap<ParamId, Tensor<1>>,
}

impl ModuleVisitor for ParamCollector {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let t = param.val().inner();
        let n = t.shape().num_elements();
        self.params.insert(param.id, t.reshape([n]));
    }
}

/// `θ̄ ← β θ̄ + (1-β) θ` for every parameter of the EMA module found in `source`.
struct EmaMapper {
    source: HashMap<ParamId, Tensor<1>>,
    decay: f64,
}

impl ModuleMapper for EmaMapper {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let (id, value, mapper) = param.consume();
        let value = match self.source.remove(&id) {
            Some(src) => {
                let dims = value.dims();
                value.mul_scalar(self.decay) + src.reshape(dims).mul_scalar(1.0 - self.decay)
            }
            None => value,
        };
        Param::from_mapped_value(id, value, mapper)
    }
}

/// Squared L2 norms of every parameter gradient.
struct GradNorm<'a> {
    grads: &'a GradientsParams,
    squares: Vec<Tensor<1>>,
}

impl ModuleVisitor for GradNorm<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if let Some(g) = self.grads.get::<D>(param.id) {
            self.squares.push(g.square().sum());
        }
    }
}

/// Multiplies every parameter gradient by `scale`.
struct GradScale<'a> {
    grads: &'a mut GradientsParams,
    scale: f64,
}

impl ModuleVisitor for GradScale<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if let Some(g) = self.grads.remove::<D>(param.id) {
            self.grads.register(param.id, g.mul_scalar(self.scale));
        }
    }
}

/// Clips gradients to global L2 norm `max_norm`; returns the norm before clipping.
fn clip_global_norm(model: &PoseModel, grads: &mut GradientsParams, max_norm: f64) -> f64 {
    let mut norm = GradNorm { grads, squares: Vec::new() };
    model.visit(&mut norm);
    if norm.squares.is_empty() {
        return 0.0;
    }
    let total = Tensor::cat(norm.squares, 0).sum().into_scalar::<f32>() as f64;
    let total = total.sqrt();
    if max_norm > 0.0 && total > max_norm {
        let mut scale = GradScale { grads, scale: max_norm / (total + 1e-12) };
        model.visit(&mut scale);
    }
    total
}

/// ChaCha stream for a (seed, index) pair.
fn stream(seed: u64, index: u64, salt: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed ^ index.wrapping_add(1).wrapping_mul(SEED_MIX) ^ salt)
}

/// Mean masked loss of `model` over `scenes` with a fixed noise stream (no gradients).
pub fn evaluate(model: &PoseModel, scenes: &[TrainingScene], config: &TrainConfig) -> Result<f64, TrainError> {
    let device = model.device();
    let schedule = CosineSchedule::new(config.model.train_steps.max(1));
    let mut rng = ChaCha8Rng::seed_from_u64(VALIDATION_SEED);
    let (mut total, mut weight) = (0.0f64, 0.0f64);
    for chunk in scenes.chunks(config.batch_size.max(1)) {
        let refs: Vec<&TrainingScene> = chunk.iter().collect();
        let batch = scene_batch(&refs, &config.model, &device)?;
        let noisy = noisy_batch(&refs, config.model.objective, &schedule, config.noise_levels, &mut rng, &device);
        let w = noisy.weight_sum as f64;
        // Validation scores denoising alone, so runs with and without pose terms compare.
        let loss = batch_loss(model, &batch, &noisy, config.model.objective, PoseLossWeights::default()).denoise.into_scalar::<f32>() as f64;
        total += loss * w;
        weight += w;
    }
    Ok(if weight > 0.0 { total / weight } else { 0.0 })
}

/// Writes `bytes` to `path` atomically (temporary file + rename).
fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), TrainError> {
    crate::scene::write_atomically(path, bytes).map_err(io_err(path))
}

/// Module weights as burnpack bytes.
fn module_bytes(model: &PoseModel, path: &Path) -> Result<Vec<u8>, TrainError> {
    let mut store = BurnpackStore::from_bytes(None);
    let fail = |e: String| TrainError::Checkpoint { path: path.to_path_buf(), reason: e };
    model.save_into(&mut store).map_err(|e| fail(e.to_string()))?;
    Ok(store.get_bytes().map_err(|e| fail(e.to_string()))?.to_vec())
}

fn save_checkpoint(dir: &Path, model: &PoseModel, ema: &PoseModel, optim: &ModuleOptimizer, state: &CheckpointState) -> Result<(), TrainError> {
    std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    write_atomic(&dir.join("model.bpk"), &module_bytes(model, dir)?)?;
    write_atomic(&dir.join("ema.bpk"), &module_bytes(ema, dir)?)?;
    let optim_bytes = optim.into_bytes().map_err(|e| TrainError::Checkpoint { path: dir.to_path_buf(), reason: e.to_string() })?;
    write_atomic(&dir.join("optim.bpk"), &optim_bytes)?;
    let json = serde_json::to_vec_pretty(state).map_err(|e| TrainError::Checkpoint { path: dir.to_path_buf(), reason: e.to_string() })?;
    write_atomic(&dir.join("state.json"), &json)
}

type Resumed = (PoseModel, PoseModel, ModuleOptimizer, CheckpointState);

fn load_checkpoint(dir: &Path, config: &TrainConfig, device: &Device, optim: ModuleOptimizer) -> Result<Option<Resumed>, TrainError> {
    let state_path = dir.join("state.json");
    if !state_path.exists() {
        return Ok(None);
    }
    let fail = |reason: String| TrainError::Checkpoint { path: dir.to_path_buf(), reason };
    let text = std::fs::read_to_string(&state_path).map_err(io_err(&state_path))?;
    let state: CheckpointState = serde_json::from_str(&text).map_err(|e| fail(e.to_string()))?;
    if state.config.model != config.model {
        return Err(fail("model architecture differs from the requested config; use a new output directory".into()));
    }
    let model = load_weights_into(PoseModel::new(&config.model, device), &dir.join("model.bpk"))?;
    let ema = load_weights_into(PoseModel::new(&config.model, &device.clone().inner()), &dir.join("ema.bpk"))?;
    let bytes = std::fs::read(dir.join("optim.bpk")).map_err(io_err(&dir.join("optim.bpk")))?;
    let optim = optim.from_bytes(burn::tensor::Bytes::from_bytes_vec(bytes)).map_err(|e| fail(e.to_string()))?;
    Ok(Some((model, ema, optim, state)))
}

fn write_csvs(out_dir: &Path, history: &[EpochRecord], step_log: &[(usize, f64)]) -> Result<(), TrainError> {
    let mut csv = String::from("epoch,step,train_loss,val_loss,lr,elapsed_s,overlap_loss,support_loss,tilt_loss,wall_loss\n");
    for r in history {
        csv.push_str(&format!(
            "{},{},{:.6},{:.6},{:.3e},{:.1},{:.6},{:.6},{:.6},{:.6}\n",
            r.epoch, r.step, r.train_loss, r.val_loss, r.lr, r.elapsed_s, r.overlap_loss, r.support_loss, r.tilt_loss, r.wall_loss
        ));
    }
    write_atomic(&out_dir.join(LOSS_CSV_FILE), csv.as_bytes())?;
    let mut steps = String::from("step,train_loss\n");
    for (s, l) in step_log {
        steps.push_str(&format!("{s},{l:.6}\n"));
    }
    write_atomic(&out_dir.join(STEP_CSV_FILE), steps.as_bytes())
}

/// Trains a pose model on `train`, validating on `val` each epoch, writing into `out_dir`:
/// `model.bpk` (EMA weights) + `model.json` (its [`ModelConfig`]), `train_config.json`,
/// `loss.csv`, `loss_steps.csv`, `loss.png`, `report.json` and `checkpoint/`.
pub fn train(config: &TrainConfig, train: &[Example], val: &[Example], out_dir: &Path) -> Result<TrainReport, TrainError> {
    config.validate()?;
    if train.is_empty() {
        return Err(TrainError::NoData("training"));
    }
    if val.is_empty() {
        return Err(TrainError::NoData("validation"));
    }
    std::fs::create_dir_all(out_dir).map_err(io_err(out_dir))?;
    let train_scenes = prepare_examples(train, &config.model)?;
    let val_scenes = prepare_examples(val, &config.model)?;

    let plain = Device::flex();
    let device = plain.clone().autodiff();
    device.seed(config.seed); // parameters come from `PoseModel::seeded`; this covers the rest
    let optim = AdamWConfig::new().with_weight_decay(config.weight_decay as f32).init();
    let checkpoint_dir = out_dir.join(CHECKPOINT_DIR);
    let resumed = if config.resume { load_checkpoint(&checkpoint_dir, config, &device, optim)? } else { None };
    let was_resumed = resumed.is_some();
    let (mut model, mut ema, mut optim, mut state) = match resumed {
        Some(r) => r,
        None => {
            let mut model = PoseModel::seeded(&config.model, &device, config.seed);
            if let Some(path) = &config.init_weights {
                // Branches the init lacks start silent. Weights without a config beside them load
                // strictly; a config that is there but unreadable is its own error.
                let added = match crate::model::io::load_config(path) {
                    Ok(base) => PoseModel::added_branches(&config.model, &base),
                    Err(ModelError::MissingFile(_)) => Vec::new(),
                    Err(e) => return Err(e.into()),
                };
                model = load_weights_adding(model, path, &added)?.with_silent_branches(&added);
            }
            let ema = model.valid();
            let optim = AdamWConfig::new().with_weight_decay(config.weight_decay as f32).init();
            let state = CheckpointState { config: config.clone(), epochs_done: 0, step: 0, elapsed_s: 0.0, history: Vec::new(), step_log: Vec::new() };
            (model, ema, optim, state)
        }
    };
    state.config = config.clone();
    let cfg_path = out_dir.join(TRAIN_CONFIG_FILE);
    let cfg_json = serde_json::to_vec_pretty(config).map_err(|e| TrainError::Config(e.to_string()))?;
    write_atomic(&cfg_path, &cfg_json)?;

    let schedule = CosineSchedule::new(config.model.train_steps.max(1));
    let steps_per_epoch = train_scenes.len().div_ceil(config.batch_size);
    // The LR schedule spans all epochs; `max_steps` only stops early (so a capped run followed
    // by a resumed uncapped one equals one uninterrupted run).
    let schedule_steps = steps_per_epoch * config.epochs;
    let total_steps = config.max_steps.map_or(schedule_steps, |cap| cap.min(schedule_steps));
    let budget_s = config.time_budget_minutes.map(|m| m * 60.0);
    let bar = if config.progress { ProgressBar::new(total_steps as u64) } else { ProgressBar::hidden() };
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:30}] {pos}/{len} ETA {eta} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.set_position(state.step as u64);

    let session_start = Instant::now();
    let elapsed_before = state.elapsed_s;
    let elapsed = |start: &Instant| elapsed_before + start.elapsed().as_secs_f64();
    let mut stop = state.step >= total_steps;
    let mut last_lr = config.learning_rate(state.step, 0.0);
    let mut final_train = state.history.last().map(|r| r.train_loss).unwrap_or(f64::NAN);
    let session_first_step = state.step;

    while !stop && state.epochs_done < config.epochs {
        let epoch = state.epochs_done;
        let mut order: Vec<usize> = (0..train_scenes.len()).collect();
        order.shuffle(&mut stream(config.seed, epoch as u64, 0));
        // Epoch sums of the overlap, support, tilt and wall terms, in that order.
        let (mut epoch_loss, mut epoch_terms, mut epoch_batches, mut window) = (0.0f64, [0.0f64; 4], 0usize, Vec::with_capacity(LOG_EVERY));
        for chunk in order.chunks(config.batch_size) {
            let refs: Vec<&TrainingScene> = chunk.iter().map(|&i| &train_scenes[i]).collect();
            let mut rng = stream(config.seed, state.step as u64, 1);
            let batch = scene_batch(&refs, &config.model, &device)?;
            let noisy = noisy_batch(&refs, config.model.objective, &schedule, config.noise_levels, &mut rng, &device);
            let losses = batch_loss(&model, &batch, &noisy, config.model.objective, config.pose_loss_weights());
            let total_value = losses.total.clone().inner().into_scalar::<f32>();
            if !total_value.is_finite() {
                return Err(TrainError::Diverged { step: state.step, loss: total_value });
            }
            // The curves record the denoising loss, comparable across pose-term weights; without
            // a pose term it is the total already read.
            let read = |term: &Option<Tensor<1>>| term.as_ref().map_or(0.0, |t| t.clone().inner().into_scalar::<f32>() as f64);
            let terms = [&losses.overlap, &losses.support, &losses.tilt, &losses.wall];
            let term_values = terms.map(read);
            let loss_value = if terms.iter().all(|t| t.is_none()) { total_value } else { losses.denoise.clone().inner().into_scalar::<f32>() };
            let mut grads = GradientsParams::from_grads(losses.total.backward(), &model);
            clip_global_norm(&model, &mut grads, config.grad_clip);
            let progress_steps = (state.step as f64) / schedule_steps.max(1) as f64;
            let progress_time = budget_s.map(|b| elapsed(&session_start) / b).unwrap_or(0.0);
            last_lr = config.learning_rate(state.step, progress_steps.max(progress_time));
            model = optim.step(last_lr, model, grads);
            let mut collector = ParamCollector { params: HashMap::new() };
            model.visit(&mut collector);
            let decay = config.ema_decay.min((1.0 + state.step as f64) / (10.0 + state.step as f64));
            ema = ema.map(&mut EmaMapper { source: collector.params, decay });

            state.step += 1;
            epoch_loss += loss_value as f64;
            for (sum, value) in epoch_terms.iter_mut().zip(term_values) {
                *sum += value;
            }
            epoch_batches += 1;
            window.push(loss_value as f64);
            if window.len() == LOG_EVERY {
                state.step_log.push((state.step, window.iter().sum::<f64>() / window.len() as f64));
                window.clear();
            }
            if let Some(b) = budget_s {
                // With a time budget the run ends at whichever comes first; size the bar so the
                // ETA tracks that end.
                let done = state.step - session_first_step;
                let spent = session_start.elapsed().as_secs_f64();
                let left = (b - elapsed(&session_start)).max(0.0);
                let estimate = state.step + (done as f64 / spent.max(1e-9) * left) as usize;
                bar.set_length(estimate.min(total_steps) as u64);
            }
            bar.set_position(state.step as u64);
            let term_msg: String = ["overlap", "support", "tilt", "wall"]
                .iter()
                .zip(terms.iter().zip(term_values))
                .filter(|(_, (term, _))| term.is_some())
                .map(|(name, (_, value))| format!(" {name} {value:.4}"))
                .collect();
            bar.set_message(format!("epoch {} loss {:.4}{term_msg} lr {:.1e}", epoch + 1, loss_value, last_lr));
            if state.step >= total_steps || budget_s.is_some_and(|b| elapsed(&session_start) >= b) {
                stop = true;
                break;
            }
        }
        if !window.is_empty() {
            state.step_log.push((state.step, window.iter().sum::<f64>() / window.len() as f64));
        }
        final_train = epoch_loss / epoch_batches.max(1) as f64;
        let val_loss = evaluate(&ema, &val_scenes, config)?;
        state.epochs_done += 1;
        state.elapsed_s = elapsed(&session_start);
        let [overlap_loss, support_loss, tilt_loss, wall_loss] = epoch_terms.map(|sum| sum / epoch_batches.max(1) as f64);
        state.history.push(EpochRecord {
            epoch: state.epochs_done,
            step: state.step,
            train_loss: final_train,
            val_loss,
            lr: last_lr,
            elapsed_s: state.elapsed_s,
            overlap_loss,
            support_loss,
            tilt_loss,
            wall_loss,
        });
        bar.println(format!("epoch {:>3}: train {:.4}  val(EMA) {:.4}  step {}  {:.0}s", state.epochs_done, final_train, val_loss, state.step, state.elapsed_s));
        write_csvs(out_dir, &state.history, &state.step_log)?;
        // A plot that cannot be drawn is not worth stopping training for.
        let _ = plot_losses(&out_dir.join(PLOT_FILE), &state.history, &state.step_log);
        save_checkpoint(&checkpoint_dir, &model, &ema, &optim, &state)?;
    }
    bar.finish_and_clear();

    let weights = out_dir.join(WEIGHTS_FILE);
    save_model(&ema, &config.model, &weights)?;
    let final_val = match state.history.last() {
        Some(r) if r.step == state.step => r.val_loss,
        _ => evaluate(&ema, &val_scenes, config)?,
    };
    let best_val = state.history.iter().map(|r| r.val_loss).fold(final_val, f64::min);
    let session_steps = state.step - session_first_step;
    let plot_path = out_dir.join(PLOT_FILE);
    let report = TrainReport {
        epochs: state.epochs_done,
        steps: state.step,
        final_train_loss: final_train,
        final_val_loss: final_val,
        best_val_loss: best_val,
        elapsed_s: state.elapsed_s.max(elapsed(&session_start)),
        seconds_per_step: if session_steps > 0 { session_start.elapsed().as_secs_f64() / session_steps as f64 } else { 0.0 },
        weights,
        loss_csv: out_dir.join(LOSS_CSV_FILE),
        loss_plot: plot_path.exists().then_some(plot_path),
        resumed: was_resumed,
        history: state.history.clone(),
    };
    let report_path = out_dir.join("report.json");
    let json = serde_json::to_vec_pretty(&report).map_err(|e| TrainError::Config(e.to_string()))?;
    write_atomic(&report_path, &json)?;
    Ok(report)
}

use crate::plotting::ensure_font;

/// Draws log10(loss) against steps: smoothed training loss (blue) and EMA validation (red).
pub fn plot_losses(path: &Path, history: &[EpochRecord], step_log: &[(usize, f64)]) -> Result<(), String> {
    use plotters::prelude::*;
    let log = |v: f64| v.max(1e-8).log10();
    let points: Vec<(f64, f64)> = step_log.iter().map(|&(s, l)| (s as f64, log(l))).collect();
    let val: Vec<(f64, f64)> = history.iter().map(|r| (r.step as f64, log(r.val_loss))).collect();
    let all = points.iter().chain(val.iter());
    let (mut x1, mut y0, mut y1) = (1.0f64, f64::INFINITY, f64::NEG_INFINITY);
    for &(x, y) in all {
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if !y0.is_finite() {
        return Err("nothing to plot".into());
    }
    let pad = ((y1 - y0) * 0.05).max(0.05);
    let text = ensure_font();
    let root = BitMapBackend::new(path, (900, 540)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let mut builder = ChartBuilder::on(&root);
    builder.margin(15);
    if text {
        builder.caption("pose model loss (log10)", ("sans-serif", 22)).x_label_area_size(40).y_label_area_size(55);
    }
    let mut chart = builder.build_cartesian_2d(0.0..x1, (y0 - pad)..(y1 + pad)).map_err(|e| e.to_string())?;
    if text {
        chart.configure_mesh().x_desc("step").y_desc("log10 loss").draw().map_err(|e| e.to_string())?;
    } else {
        chart.configure_mesh().disable_x_mesh().disable_y_mesh().x_labels(0).y_labels(0).draw().map_err(|e| e.to_string())?;
    }
    let train = chart.draw_series(LineSeries::new(points, &BLUE)).map_err(|e| e.to_string())?;
    if text {
        train.label("train").legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE));
    }
    let v = chart.draw_series(LineSeries::new(val.clone(), RED.stroke_width(2))).map_err(|e| e.to_string())?;
    if text {
        v.label("validation (EMA)").legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
    }
    chart.draw_series(val.iter().map(|&p| Circle::new(p, 3, RED.filled()))).map_err(|e| e.to_string())?;
    if text {
        chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw().map_err(|e| e.to_string())?;
    }
    root.present().map_err(|e| e.to_string())
}


#[cfg(test)]
mod tests;
