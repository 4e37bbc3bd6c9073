//! Samplers: DDPM (ancestral, all T steps), DDIM (any step count, configurable η) and flow
//! matching (Euler, Heun; any step count), each unguided or with Universal Guidance
//! ([`crate::guidance`]). Fixed objects are held at their given pose throughout.
//!
//! DDPM step `t -> t-1` (posterior `q(z_{t-1} | z_t, x̂0)`, `β_t = 1 - ᾱ_t/ᾱ_{t-1}`):
//! `μ = √ᾱ_{t-1} β_t/(1-ᾱ_t) x̂0 + √(1-β_t)(1-ᾱ_{t-1})/(1-ᾱ_t) z_t`,
//! `σ² = β_t (1-ᾱ_{t-1})/(1-ᾱ_t)`, `z_{t-1} = μ + σ ξ`.
//!
//! DDIM step `t -> s` over `S` steps at `τ_i = round(u_i T)`, `u_i = i / S` ([`Spacing::Uniform`])
//! or `(i / S)²` ([`Spacing::Quadratic`]) or `(i / S)³` ([`Spacing::Cubic`]):
//! `σ = η √((1-ᾱ_s)/(1-ᾱ_t)) √(1 - ᾱ_t/ᾱ_s)`,
//! `z_s = √ᾱ_s x̂0 + √(1-ᾱ_s-σ²) ε̂ + σ ξ` (η = 1 with `S = T` is DDPM; η = 0 deterministic).
//!
//! Flow, `t` from 1 to 0 over the same unit levels `u_i`, `x_s = x_t - (t - s) v`; Heun averages
//! `v(x_t, t)` and `v(x_t - (t-s) v, s)`, except on the last step to `s = 0` (Euler there,
//! where the velocity at pure data is not evaluated).
//!
//! Self-recurrence `k` (RePaint's resampling, Lugmayr et al. 2022; Universal Guidance's
//! per-step recurrence, Bansal et al. 2023): after each step `z_t -> z_s`, re-noise back to
//! level `t` with the forward process (`z_t = √(ᾱ_t/ᾱ_s) z_s + √(1 - ᾱ_t/ᾱ_s) ξ`,
//! [`renoise_ddpm`]; flow: [`renoise_flow`]) and step again, `k` times in all, keeping the
//! last. Each repeat is a corrector move at level `t`, so an imperfect network's
//! samples get `k` chances per level to agree with its own estimate: on the shipped prior it
//! is what makes raw samples rest on their boards (docs/results.md). With few
//! steps the repeats also compound the discretisation's narrowing of narrow modes, so the
//! samples come out a little sharper than the prior (a 1-D mixture with σ = 0.1 gives
//! σ 0.052 with DDIM-10 and 0.044 with DDIM-10 at k = 4; visiting all T = 100 levels,
//! 0.098 and 0.091). Guided
//! sampling takes `k` from the guidance settings, unguided sampling from
//! [`SamplerConfig::recurrence`] ([`recurrence_of`]).
//! With [`SamplerConfig::last_step_mean`] the sample is the mean of the last step's `k`
//! clean estimates, `x̂ = (1/k) Σ_r x̂0_r` (the last step lands on `s = 0`, so each repeat's
//! result is its clean estimate), instead of the last one.
//!
//! Randomness: all noise comes from a ChaCha8 generator seeded with `seed`, drawn in a fixed
//! order, so the same inputs and seed give the same samples.

pub use crate::diffusion::{Hold, HoldShapeError, POSE_DIM};
use crate::diffusion::{CosineSchedule, Denoiser, Objective};
use crate::guidance::{guided_prediction, renoise_ddpm, renoise_flow, Guidance, Param};
use burn::tensor::{Device, Tensor, TensorData};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Bound on DDPM/DDIM clean-pose estimates (normalised units: translations span [-1, 1]
/// over the environment's bounds, rotation entries lie in [-1, 1]).
pub const X0_CLIP: f32 = 1.5;
/// Default DDIM / flow step count.
pub const DEFAULT_STEPS: usize = 50;

/// Which sampler.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SamplerKind {
    /// Ancestral DDPM over all T training steps (`steps` and `eta` ignored).
    Ddpm,
    /// DDIM over `steps` steps with stochasticity `eta`.
    Ddim,
    /// Flow matching, Euler steps.
    FlowEuler,
    /// Flow matching, Heun (second-order) steps.
    FlowHeun,
}

impl SamplerKind {
    /// The training objective this sampler needs.
    pub fn objective(self) -> Objective {
        match self {
            SamplerKind::Ddpm | SamplerKind::Ddim => Objective::Ddpm,
            SamplerKind::FlowEuler | SamplerKind::FlowHeun => Objective::Flow,
        }
    }
}

/// How a few-step sampler spaces its noise levels between pure noise (1) and data (0).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Spacing {
    /// Equal steps: unit levels `u_i = i / S`.
    #[default]
    Uniform,
    /// Steps shrinking towards the data: `u_i = (i / S)²`. The sample is the network's clean
    /// estimate at the last level above zero, and that estimate's error grows with the level,
    /// so the last step should start close to the data.
    Quadratic,
    /// Steps shrinking faster still: `u_i = (i / S)³`. At a fine T (1000) the last step starts
    /// at t = 1 with 16 steps, where quadratic spacing starts it at t = 4.
    Cubic,
}

impl Spacing {
    /// Unit levels `u_S = 1 > … > u_0 = 0` of an `steps`-step sampler.
    pub fn unit_levels(self, steps: usize) -> Vec<f64> {
        let s = steps.max(1);
        (0..=s)
            .rev()
            .map(|i| {
                let f = i as f64 / s as f64;
                match self {
                    Spacing::Uniform => f,
                    Spacing::Quadratic => f * f,
                    Spacing::Cubic => f * f * f,
                }
            })
            .collect()
    }
}

/// Sampler settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SamplerConfig {
    /// Which sampler (default DDIM).
    pub kind: SamplerKind,
    /// Steps for DDIM and flow ([`DEFAULT_STEPS`]); DDIM clamps to T.
    pub steps: usize,
    /// DDIM η (0 = deterministic, 1 = DDPM-like); default 0.
    pub eta: f64,
    /// Seed of all sampling noise.
    pub seed: u64,
    /// Spacing of the DDIM and flow steps (full-T DDPM visits every level).
    pub spacing: Spacing,
    /// Self-recurrence `k` per step of unguided sampling (module docs); 1 = none. Guided
    /// sampling uses [`crate::guidance::GuidanceConfig::recurrence`] instead.
    pub recurrence: usize,
    /// Return the mean of the last step's clean estimates over its `k` self-recurrence repeats
    /// instead of the last repeat's (module docs); off by default.
    pub last_step_mean: bool,
    /// Highest unit noise level (t / T; flow's t) whose steps are repeated `k` times; steps
    /// above it run once. 1 (the default) repeats every step.
    pub recurrence_max_level: f64,
}

/// Network calls of one [`sample`] run with `k` = `recurrence` (DDPM needs the model's T as
/// `t_max`; DDIM without it assumes `steps` distinct levels): per step one call (Heun two,
/// except on its last step), times `k` where the step starts at or below
/// [`SamplerConfig::recurrence_max_level`].
pub fn network_calls(config: &SamplerConfig, t_max: Option<usize>, recurrence: usize) -> Option<usize> {
    let repeats = |level: f64| config.repeats_at(recurrence.max(1), level);
    let s = config.steps.max(1);
    let calls = match config.kind {
        SamplerKind::Ddpm => {
            let t = t_max?.max(1);
            (1..=t).map(|i| repeats(i as f64 / t as f64)).sum()
        }
        SamplerKind::Ddim => match t_max {
            Some(t) => ddim_timesteps(t, s, config.spacing).windows(2).map(|w| repeats(w[0] as f64 / t.max(1) as f64)).sum(),
            None => config.spacing.unit_levels(s).windows(2).map(|w| repeats(w[0])).sum(),
        },
        SamplerKind::FlowEuler | SamplerKind::FlowHeun => {
            let heun = config.kind == SamplerKind::FlowHeun;
            config.spacing.unit_levels(s).windows(2).map(|w| repeats(w[0]) * if heun && w[1] > 0.0 { 2 } else { 1 }).sum()
        }
    };
    Some(calls)
}

/// Self-recurrence `k` that [`sample`] applies: the guidance's when guided, the sampler's
/// otherwise; the one definition the samplers and the evaluation-count estimates share.
pub fn recurrence_of(sampler: &SamplerConfig, guidance: Option<&crate::guidance::GuidanceConfig>) -> usize {
    guidance.map(|g| g.recurrence).unwrap_or(sampler.recurrence)
}

/// Slack on [`SamplerConfig::recurrence_max_level`], so a step starting exactly at the level
/// (up to the rounding of `t / T`) is repeated.
pub const RECURRENCE_LEVEL_SLACK: f64 = 1e-9;

impl SamplerConfig {
    /// Repeats of a step starting at unit level `unit_level` (t / T; flow's t) under
    /// self-recurrence `k`: `k` at or below [`SamplerConfig::recurrence_max_level`], else 1.
    pub fn repeats_at(&self, k: usize, unit_level: f64) -> usize {
        if unit_level <= self.recurrence_max_level + RECURRENCE_LEVEL_SLACK {
            k
        } else {
            1
        }
    }
}

impl Default for SamplerConfig {
    fn default() -> SamplerConfig {
        SamplerConfig { kind: SamplerKind::Ddim, steps: DEFAULT_STEPS, eta: 0.0, seed: 0, spacing: Spacing::default(), recurrence: 1, last_step_mean: false, recurrence_max_level: 1.0 }
    }
}

/// Sampler failures (all from settings or shapes, never from data values).
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SamplerError {
    /// The sampler needs a network trained with another objective.
    #[error("sampler {kind:?} needs a {needs:?} network, but the network was trained for {has:?}")]
    ObjectiveMismatch {
        /// Requested sampler.
        kind: SamplerKind,
        /// Objective it needs.
        needs: Objective,
        /// The network's objective.
        has: Objective,
    },
    /// Zero steps requested, or a DDPM network with T = 0.
    #[error("the sampler needs at least one step")]
    ZeroSteps,
    /// η outside [0, 1] or not finite.
    #[error("DDIM eta must be in [0, 1], got {0}")]
    BadEta(f64),
    /// Unusable guidance settings.
    #[error("{0}")]
    BadGuidance(String),
    /// Self-recurrence of zero repeats per step.
    #[error("the self-recurrence count must be at least 1")]
    ZeroRecurrence,
    /// A highest repeated level outside [0, 1] or not finite.
    #[error("the highest repeated noise level must be in [0, 1], got {0}")]
    BadRecurrenceLevel(f64),
    /// Shapes that do not fit `[B, N, 9]`.
    #[error("shape error: {0}")]
    Shape(String),
}

/// One recorded step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TraceStep {
    /// Step index, 0 = first (noisiest).
    pub step: usize,
    /// Self-recurrence repeat within the step, 0-based (the last repeat is the one kept).
    #[serde(default)]
    pub repeat: usize,
    /// Noise level: DDPM step t or flow time t.
    pub level: f64,
    /// x0 estimate `[B, N, 9]`, row-major.
    pub x0_hat: Vec<f32>,
    /// Guidance loss per candidate of the network's x0 estimate, when guided.
    pub loss: Option<Vec<f32>>,
}

/// Per-step record of a sampling run (for visualisation).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Trace {
    /// `[B, N, 9]`.
    pub shape: [usize; 3],
    /// Steps in sampling order, one entry per self-recurrence repeat.
    pub steps: Vec<TraceStep>,
}

/// Optional parts of a sampling run.
#[derive(Clone, Copy, Default)]
pub struct SampleOptions<'a> {
    /// Fixed objects.
    pub hold: Option<&'a Hold>,
    /// Universal Guidance; `None` samples unguided.
    pub guidance: Option<Guidance<'a>>,
    /// Record a [`Trace`].
    pub trace: bool,
}

/// Result of a sampling run.
pub struct SampleOutput {
    /// Clean normalised poses `[B, N, 9]`.
    pub x0: Tensor<3>,
    /// Per-step record, when asked for.
    pub trace: Option<Trace>,
}

/// Seeded standard-normal noise into tensors.
struct NoiseSource {
    rng: ChaCha8Rng,
    shape: [usize; 3],
    device: Device,
}

impl NoiseSource {
    fn next(&mut self) -> Tensor<3> {
        let count = self.shape.iter().product();
        let v: Vec<f32> = (0..count).map(|_| StandardNormal.sample(&mut self.rng)).collect();
        Tensor::from_data(TensorData::new(v, self.shape), &self.device)
    }
}

/// Descending DDIM timesteps from T to 0 over `steps` steps: `round(u_i T)` for the unit
/// levels of `spacing`, at least 1 above the final 0, deduplicated.
pub fn ddim_timesteps(train_steps: usize, steps: usize, spacing: Spacing) -> Vec<usize> {
    let s = steps.clamp(1, train_steps.max(1));
    let levels = spacing.unit_levels(s);
    let mut ts: Vec<usize> = levels.iter().map(|&u| if u > 0.0 { ((u * train_steps as f64).round() as usize).max(1) } else { 0 }).collect();
    ts.dedup();
    ts
}

/// DDIM update `t -> s` from the x0 estimate and noise prediction (see module docs).
pub fn ddim_step(x0: Tensor<3>, eps: Tensor<3>, ab_t: f64, ab_s: f64, eta: f64, noise: Option<Tensor<3>>) -> Tensor<3> {
    let sigma = ddim_sigma(ab_t, ab_s, eta);
    let dir = (1.0 - ab_s - sigma * sigma).max(0.0).sqrt();
    let mut z = x0.mul_scalar(ab_s.sqrt()) + eps.mul_scalar(dir);
    if let (Some(n), true) = (noise, sigma > 0.0) {
        z = z + n.mul_scalar(sigma);
    }
    z
}

/// DDIM noise scale `σ = η √((1-ᾱ_s)/(1-ᾱ_t)) √(1 - ᾱ_t/ᾱ_s)`.
pub fn ddim_sigma(ab_t: f64, ab_s: f64, eta: f64) -> f64 {
    let r = ((1.0 - ab_s) / (1.0 - ab_t).max(1e-12)).max(0.0);
    eta * r.sqrt() * (1.0 - ab_t / ab_s).max(0.0).sqrt()
}

/// DDPM ancestral update `t -> s` (posterior mean and variance, see module docs).
pub fn ddpm_step(z_t: Tensor<3>, x0: Tensor<3>, ab_t: f64, ab_s: f64, noise: Option<Tensor<3>>) -> Tensor<3> {
    let beta = (1.0 - ab_t / ab_s).clamp(0.0, 1.0);
    let denom = (1.0 - ab_t).max(1e-12);
    let c0 = ab_s.sqrt() * beta / denom;
    let ct = (1.0 - beta).sqrt() * (1.0 - ab_s) / denom;
    let var = beta * (1.0 - ab_s) / denom;
    let mut z = x0.mul_scalar(c0) + z_t.mul_scalar(ct);
    if let (Some(n), true) = (noise, var > 0.0) {
        z = z + n.mul_scalar(var.sqrt());
    }
    z
}

/// Running mean of the last step's clean estimates (`SamplerConfig::last_step_mean`): at the
/// last level the posterior is one narrow mode, so averaging the `k` estimates of the
/// self-recurrence chain removes the part of each estimate's error that follows its noise draw.
#[derive(Default)]
struct RunningMean {
    sum: Option<Tensor<3>>,
    count: usize,
}

impl RunningMean {
    fn add(&mut self, x: &Tensor<3>) {
        self.sum = Some(match self.sum.take() {
            Some(s) => s + x.clone(),
            None => x.clone(),
        });
        self.count += 1;
    }

    /// The mean so far (`None` when nothing was added), and a reset.
    fn take(&mut self) -> Option<Tensor<3>> {
        let n = std::mem::take(&mut self.count);
        self.sum.take().map(|s| s.div_scalar(n as f32))
    }

    /// The chain's state after one repeat that produced `x_s`: on the step's last repeat the
    /// mean of the collected results (with `collect` on the last step), else `x_s`; on any
    /// other repeat `renoise(x_s)`, the start of the next repeat.
    fn advance(&mut self, x_s: Tensor<3>, collect: bool, last_repeat: bool, renoise: impl FnOnce(Tensor<3>) -> Tensor<3>) -> Tensor<3> {
        if collect {
            self.add(&x_s);
        }
        if last_repeat {
            self.take().unwrap_or(x_s)
        } else {
            renoise(x_s)
        }
    }
}

fn level_tensor(value: f64, batch: usize, device: &Device) -> Tensor<1> {
    Tensor::full([batch], value as f32, device)
}

fn to_vec3(t: &Tensor<3>) -> Vec<f32> {
    t.clone().try_into_vec_as::<f32>().unwrap_or_default()
}

fn to_vec1(t: &Tensor<1>) -> Vec<f32> {
    t.clone().try_into_vec_as::<f32>().unwrap_or_default()
}

/// Samples `shape = [B, N, 9]` clean normalised poses with `denoiser`.
pub fn sample(
    denoiser: &dyn Denoiser,
    config: &SamplerConfig,
    shape: [usize; 3],
    device: &Device,
    options: SampleOptions<'_>,
) -> Result<SampleOutput, SamplerError> {
    let kind = config.kind;
    if denoiser.objective() != kind.objective() {
        return Err(SamplerError::ObjectiveMismatch { kind, needs: kind.objective(), has: denoiser.objective() });
    }
    if shape[2] != POSE_DIM || shape[0] == 0 || shape[1] == 0 {
        return Err(SamplerError::Shape(format!("poses must be [B, N, 9] with B, N > 0, got {shape:?}")));
    }
    if let Some(h) = options.hold {
        if h.moved.dims() != [shape[0], shape[1], 1] || h.poses.dims() != shape {
            return Err(SamplerError::Shape(format!(
                "hold is {:?}/{:?}, expected [{}, {}, 1]/{shape:?}",
                h.moved.dims(),
                h.poses.dims(),
                shape[0],
                shape[1]
            )));
        }
    }
    if !(0.0..=1.0).contains(&config.eta) {
        return Err(SamplerError::BadEta(config.eta));
    }
    if !(0.0..=1.0).contains(&config.recurrence_max_level) {
        return Err(SamplerError::BadRecurrenceLevel(config.recurrence_max_level));
    }
    if let Some(g) = options.guidance {
        g.config.validate().map_err(SamplerError::BadGuidance)?;
    }
    let recurrence = recurrence_of(config, options.guidance.map(|g| g.config));
    if recurrence == 0 {
        return Err(SamplerError::ZeroRecurrence);
    }
    let mut noise = NoiseSource { rng: ChaCha8Rng::seed_from_u64(config.seed), shape, device: device.clone() };
    let held = |x: Tensor<3>| match options.hold {
        Some(h) => h.apply(x),
        None => x,
    };
    let mut trace = options.trace.then(|| Trace { shape, steps: Vec::new() });
    let batch = shape[0];
    let mut z = held(noise.next());
    let mut last_mean = RunningMean::default();
    let mut record = |step: usize, repeat: usize, level: f64, x0: &Tensor<3>, loss: &Option<Tensor<1>>| {
        if let Some(tr) = trace.as_mut() {
            tr.steps.push(TraceStep { step, repeat, level, x0_hat: to_vec3(x0), loss: loss.as_ref().map(to_vec1) });
        }
    };
    match kind {
        SamplerKind::Ddpm | SamplerKind::Ddim => {
            let t_max = denoiser.train_steps();
            if t_max == 0 || (kind == SamplerKind::Ddim && config.steps == 0) {
                return Err(SamplerError::ZeroSteps);
            }
            let sched = CosineSchedule::new(t_max);
            let ts: Vec<usize> = if kind == SamplerKind::Ddpm { (0..=t_max).rev().collect() } else { ddim_timesteps(t_max, config.steps, config.spacing) };
            for (i, w) in ts.windows(2).enumerate() {
                let (t, s) = (w[0], w[1]);
                let (ab_t, ab_s) = (sched.alpha_bar(t), sched.alpha_bar(s));
                let param = Param::Eps { alpha_bar: ab_t };
                let recurrence = config.repeats_at(recurrence, t as f64 / t_max as f64);
                for r in 0..recurrence {
                    let mut gp = guided_prediction(denoiser, z.clone(), level_tensor(t as f64, batch, device), param, options.guidance, options.hold);
                    // x0 = (z - sqrt(1-ab) eps)/sqrt(ab) amplifies the network's error by
                    // 1/sqrt(ab) (~200 at t = T): clip to the normalised range, as DDPM does.
                    gp.x0 = gp.x0.clamp(-X0_CLIP, X0_CLIP);
                    let step_noise = if s > 0 { Some(noise.next()) } else { None };
                    let z_s = match kind {
                        SamplerKind::Ddpm => ddpm_step(z.clone(), gp.x0.clone(), ab_t, ab_s, step_noise),
                        _ => {
                            // ε consistent with the held x0 estimate.
                            let eps = param.pred_from_x0(z.clone(), gp.x0.clone());
                            ddim_step(gp.x0.clone(), eps, ab_t, ab_s, config.eta, step_noise)
                        }
                    };
                    let z_s = held(z_s);
                    record(i, r, t as f64, &gp.x0, &gp.loss);
                    z = last_mean.advance(z_s, s == 0 && config.last_step_mean, r + 1 == recurrence, |x| held(renoise_ddpm(x, ab_t, ab_s, noise.next())));
                }
            }
        }
        SamplerKind::FlowEuler | SamplerKind::FlowHeun => {
            if config.steps == 0 {
                return Err(SamplerError::ZeroSteps);
            }
            let n = config.steps;
            let levels = config.spacing.unit_levels(n);
            for i in 0..n {
                let (t, s) = (levels[i], levels[i + 1]);
                let dt = t - s;
                let recurrence = config.repeats_at(recurrence, t);
                for r in 0..recurrence {
                    let gp = guided_prediction(denoiser, z.clone(), level_tensor(t, batch, device), Param::Velocity { t }, options.guidance, options.hold);
                    let v1 = Param::Velocity { t }.pred_from_x0(z.clone(), gp.x0.clone());
                    let euler = z.clone() - v1.clone().mul_scalar(dt);
                    let x_s = if kind == SamplerKind::FlowHeun && s > 0.0 {
                        let pred = held(euler);
                        let gp2 = guided_prediction(denoiser, pred.clone(), level_tensor(s, batch, device), Param::Velocity { t: s }, options.guidance, options.hold);
                        let v2 = Param::Velocity { t: s }.pred_from_x0(pred, gp2.x0);
                        z.clone() - (v1 + v2).mul_scalar(0.5 * dt)
                    } else {
                        euler
                    };
                    let x_s = held(x_s);
                    record(i, r, t, &gp.x0, &gp.loss);
                    z = last_mean.advance(x_s, s == 0.0 && config.last_step_mean, r + 1 == recurrence, |x| held(renoise_flow(x, t, s, noise.next())));
                }
            }
        }
    }
    Ok(SampleOutput { x0: held(z).detach(), trace })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::guidance::analytic::GaussianMixturePrior;

    fn prior(objective: Objective) -> GaussianMixturePrior {
        let mut m1 = vec![0.0f32; 18];
        m1[1] = 0.5;
        let mut m2 = vec![0.0f32; 18];
        m2[1] = -0.5;
        GaussianMixturePrior { means: vec![m1, m2], weights: vec![0.5, 0.5], std: 0.1, objects: 2, objective, steps: 100 }
    }

    fn moments(x: &Tensor<3>) -> (f32, f32) {
        // Mean |y0| and std of coordinate 0 across the batch (means are ±0.5 on y, σ 0.1).
        let v = to_vec3(x);
        let b = v.len() / 18;
        let ys: Vec<f32> = (0..b).map(|i| v[i * 18 + 1].abs()).collect();
        let xs: Vec<f32> = (0..b).map(|i| v[i * 18]).collect();
        let my = ys.iter().sum::<f32>() / b as f32;
        let mx = xs.iter().sum::<f32>() / b as f32;
        let sx = (xs.iter().map(|x| (x - mx).powi(2)).sum::<f32>() / b as f32).sqrt();
        (my, sx)
    }

    #[test]
    fn every_sampler_recovers_the_prior() {
        let device = Device::flex();
        for (kind, steps, eta, spacing) in [
            (SamplerKind::Ddpm, 0, 0.0),
            (SamplerKind::Ddim, 50, 0.0),
            (SamplerKind::Ddim, 50, 1.0),
            (SamplerKind::FlowEuler, 50, 0.0),
            (SamplerKind::FlowHeun, 10, 0.0),
        ]
        .into_iter()
        .flat_map(|(k, s, e)| [Spacing::Uniform, Spacing::Quadratic, Spacing::Cubic].map(|spacing| (k, s, e, spacing)))
        {
            let p = prior(kind.objective());
            let cfg = SamplerConfig { kind, steps, eta, seed: 3, spacing, ..SamplerConfig::default() };
            let out = sample(&p, &cfg, [256, 2, 9], &device, SampleOptions::default()).unwrap();
            let (my, sx) = moments(&out.x0);
            assert!((my - 0.5).abs() < 0.05, "{kind:?} {spacing:?}: mean |y| {my}");
            // Few-step discretisation shrinks the narrow modes a little (analytically 0.079..0.087
            // for these DDPM/DDIM settings), so the bound is loose.
            assert!((sx - 0.1).abs() < 0.03, "{kind:?} {spacing:?}: std {sx}");
        }
    }

    /// With `last_step_mean` the sample is the mean of the last step's `k` clean estimates
    /// (the trace's last-step entries), not the last one, and it still sits on the prior's modes.
    #[test]
    fn last_step_mean_averages_the_last_steps_estimates() {
        let device = Device::flex();
        for kind in [SamplerKind::Ddim, SamplerKind::FlowEuler] {
            let p = prior(kind.objective());
            let run = |mean: bool| {
                let cfg = SamplerConfig { kind, steps: 10, seed: 5, recurrence: 4, eta: 1.0, last_step_mean: mean, ..SamplerConfig::default() };
                let eta_ok = if kind == SamplerKind::Ddim { cfg } else { SamplerConfig { eta: 0.0, ..cfg } };
                sample(&p, &eta_ok, [64, 2, 9], &device, SampleOptions { trace: true, ..SampleOptions::default() }).unwrap()
            };
            let (last, mean) = (run(false), run(true));
            let trace = mean.trace.unwrap();
            let final_step = trace.steps.iter().map(|s| s.step).max().unwrap();
            let estimates: Vec<&Vec<f32>> = trace.steps.iter().filter(|s| s.step == final_step).map(|s| &s.x0_hat).collect();
            assert_eq!(estimates.len(), 4);
            let got = to_vec3(&mean.x0);
            for (i, g) in got.iter().enumerate() {
                let want = estimates.iter().map(|e| e[i]).sum::<f32>() / 4.0;
                assert!((g - want).abs() < 1e-5, "{kind:?} entry {i}: {g} vs mean {want}");
            }
            assert_eq!(to_vec3(&last.x0), *estimates[3], "{kind:?}: without it the last estimate is the sample");
            let (my, _) = moments(&mean.x0);
            assert!((my - 0.5).abs() < 0.05, "{kind:?}: mean |y| {my}");
        }
    }

    /// Only the steps at or below `recurrence_max_level` are repeated; a level outside [0, 1]
    /// is an error.
    #[test]
    fn recurrence_max_level_repeats_only_the_low_steps() {
        let device = Device::flex();
        for kind in [SamplerKind::Ddim, SamplerKind::FlowEuler] {
            let p = prior(kind.objective());
            // Uniform 10 steps: levels 1.0, 0.9, ..., 0.1; five are at or below 0.5.
            let cfg = SamplerConfig { kind, steps: 10, seed: 5, recurrence: 4, recurrence_max_level: 0.5, ..SamplerConfig::default() };
            let out = sample(&p, &cfg, [8, 2, 9], &device, SampleOptions { trace: true, ..SampleOptions::default() }).unwrap();
            let trace = out.trace.unwrap();
            assert_eq!(trace.steps.len(), 5 + 5 * 4, "{kind:?}");
            assert!(trace.steps.iter().all(|s| s.repeat == 0 || s.level <= 0.5 * if kind == SamplerKind::Ddim { 100.0 } else { 1.0 } + 1e-9), "{kind:?}");
            for bad in [1.5, -0.1, f64::NAN] {
                let cfg = SamplerConfig { recurrence_max_level: bad, ..cfg.clone() };
                assert!(matches!(sample(&p, &cfg, [1, 2, 9], &device, SampleOptions::default()), Err(SamplerError::BadRecurrenceLevel(_))), "{bad}");
            }
        }
    }

    /// Unguided self-recurrence is a corrector at each level: with an exact denoiser and
    /// every level visited (100 = T) it keeps the prior's modes and nearly its spread, and it
    /// runs `k` calls per step. (With fewer steps the repeats compound the discretisation's
    /// narrowing of the modes: std 0.052 → 0.044 at 10 DDIM steps, 0.091 → 0.076 at 50.)
    #[test]
    fn self_recurrence_keeps_the_prior() {
        let device = Device::flex();
        for kind in [SamplerKind::Ddim, SamplerKind::FlowEuler] {
            let p = prior(kind.objective());
            let run = |k: usize| {
                let cfg = SamplerConfig { kind, steps: 100, seed: 5, recurrence: k, ..SamplerConfig::default() };
                sample(&p, &cfg, [256, 2, 9], &device, SampleOptions { trace: true, ..SampleOptions::default() }).unwrap()
            };
            let (plain, repeated) = (run(1), run(4));
            let ((_, s1), (my, s4)) = (moments(&plain.x0), moments(&repeated.x0));
            assert!((my - 0.5).abs() < 0.05, "{kind:?}: mean |y| {my}");
            assert!(s4 > 0.85 * s1 && s4 < 1.15 * s1, "{kind:?}: std {s4} with k = 4 against {s1} without");
            assert_eq!(repeated.trace.unwrap().steps.len(), 100 * 4, "{kind:?}: one trace entry per call");
        }
        let zero = SamplerConfig { recurrence: 0, ..SamplerConfig::default() };
        let p = prior(Objective::Ddpm);
        assert_eq!(sample(&p, &zero, [4, 2, 9], &device, SampleOptions::default()).err(), Some(SamplerError::ZeroRecurrence));
    }

    #[test]
    fn deterministic_by_seed_and_holds_fixed_objects() {
        let device = Device::flex();
        let p = prior(Objective::Ddpm);
        let fixed = [[0.3f32, 0.2, 0.1, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0], [0.0; 9]];
        let hold = Hold::new(&[false, true], &fixed, 8, &device).unwrap();
        let cfg = SamplerConfig { kind: SamplerKind::Ddim, steps: 10, eta: 0.5, seed: 11, ..SamplerConfig::default() };
        let opts = SampleOptions { hold: Some(&hold), guidance: None, trace: true };
        let a = sample(&p, &cfg, [8, 2, 9], &device, opts).unwrap();
        let b = sample(&p, &cfg, [8, 2, 9], &device, opts).unwrap();
        assert_eq!(to_vec3(&a.x0), to_vec3(&b.x0));
        let c = sample(&p, &SamplerConfig { seed: 12, ..cfg.clone() }, [8, 2, 9], &device, opts).unwrap();
        assert_ne!(to_vec3(&a.x0), to_vec3(&c.x0));
        let v = to_vec3(&a.x0);
        for bi in 0..8 {
            assert_eq!(&v[bi * 18..bi * 18 + 9], &fixed[0]);
        }
        let tr = a.trace.unwrap();
        assert_eq!(tr.steps.len(), 10);
        assert_eq!(tr.steps[0].x0_hat.len(), 8 * 18);
    }

    #[test]
    fn ddpm_step_equals_ddim_eta_one_and_bad_configs_error() {
        let device = Device::flex();
        let s = CosineSchedule::new(100);
        let z: Tensor<3> = Tensor::from_data(TensorData::new(vec![0.3f32, -1.0, 2.0], [1, 1, 3]), &device);
        let x0: Tensor<3> = Tensor::from_data(TensorData::new(vec![0.1f32, 0.2, -0.3], [1, 1, 3]), &device);
        let n: Tensor<3> = Tensor::from_data(TensorData::new(vec![0.5f32, -0.5, 1.5], [1, 1, 3]), &device);
        let (ab_t, ab_s) = (s.alpha_bar(40), s.alpha_bar(39));
        let eps = Param::Eps { alpha_bar: ab_t }.pred_from_x0(z.clone(), x0.clone());
        let a = to_vec3(&ddpm_step(z.clone(), x0.clone(), ab_t, ab_s, Some(n.clone())));
        let b = to_vec3(&ddim_step(x0, eps, ab_t, ab_s, 1.0, Some(n)));
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).abs() < 1e-4, "{a:?} vs {b:?}");
        }
        let p = prior(Objective::Flow);
        let cfg = SamplerConfig { kind: SamplerKind::Ddim, ..SamplerConfig::default() };
        assert!(matches!(sample(&p, &cfg, [1, 2, 9], &device, SampleOptions::default()), Err(SamplerError::ObjectiveMismatch { .. })));
        let cfg = SamplerConfig { kind: SamplerKind::FlowEuler, steps: 0, ..SamplerConfig::default() };
        assert!(matches!(sample(&p, &cfg, [1, 2, 9], &device, SampleOptions::default()), Err(SamplerError::ZeroSteps)));
        let cfg = SamplerConfig { kind: SamplerKind::FlowEuler, ..SamplerConfig::default() };
        assert!(matches!(sample(&p, &cfg, [1, 2, 8], &device, SampleOptions::default()), Err(SamplerError::Shape(_))));
        assert_eq!(ddim_timesteps(100, 4, Spacing::Uniform), vec![100, 75, 50, 25, 0]);
        assert_eq!(ddim_timesteps(10, 50, Spacing::Uniform).len(), 11);
        assert_eq!(ddim_timesteps(100, 4, Spacing::Quadratic), vec![100, 56, 25, 6, 0]);
        // The last step starts at the first level, not at T / S.
        assert_eq!(ddim_timesteps(100, 16, Spacing::Quadratic).iter().rev().take(3).copied().collect::<Vec<_>>(), vec![0, 1, 2]);
        assert_eq!(Spacing::Quadratic.unit_levels(2), vec![1.0, 0.25, 0.0]);
        assert_eq!(Spacing::Cubic.unit_levels(2), vec![1.0, 0.125, 0.0]);
        assert_eq!(ddim_timesteps(1000, 16, Spacing::Cubic).iter().rev().take(4).copied().collect::<Vec<_>>(), vec![0, 1, 2, 7]);
        assert_eq!(ddim_timesteps(1000, 16, Spacing::Quadratic).iter().rev().take(3).copied().collect::<Vec<_>>(), vec![0, 4, 16]);
    }
}
