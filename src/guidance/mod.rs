//! Universal Guidance (Bansal et al., 2023, "Universal Guidance for Diffusion Models") over
//! any [`GuidanceLoss`], in DDPM/DDIM (noise prediction) and flow-matching (velocity) form.
//!
//! Notation: `ᾱ_t` is the cumulative schedule product (`alpha_bar`), `z_t = √ᾱ_t x0 + √(1-ᾱ_t) ε`.
//! The paper writes `α_t` for this same cumulative product (DDIM notation), so its factors
//! `√(α_t/(1-α_t))` are `√(ᾱ_t/(1-ᾱ_t))` here.
//!
//! - x0 estimate: `x̂0(z_t) = (z_t - √(1-ᾱ_t) ε_θ(z_t)) / √ᾱ_t`.
//! - Forward guidance: `ε̂ = ε_θ(z_t) + s(t) ∇_{z_t} ℓ(x̂0(z_t))`, the gradient taken through the
//!   network; `s(t) = s₀ · σ_t` with `σ_t = √(1-ᾱ_t)` by default (classifier guidance with
//!   `log p(c | z_t) ≈ -s₀ ℓ`), or constant.
//! - Backward guidance: `Δ = argmin_Δ ℓ(x̂0 + Δ)` by `m` steps of gradient descent with rate
//!   `lr` from `Δ = 0` (x̂0 from `ε̂`, held constant); then
//!   `ε̃ = ε̂ - √(ᾱ_t/(1-ᾱ_t)) Δ`, which makes the x0 estimate of `ε̃` exactly `x̂0 + Δ`.
//! - Self-recurrence (k times per step): after stepping `z_t -> z_s` (`s < t`), re-noise
//!   `z_t' = √(ᾱ_t/ᾱ_s) z_s + √(1 - ᾱ_t/ᾱ_s) ε'`, which restores the marginal variance of step t,
//!   and repeat the guided step from `z_t'`; the last repetition's `z_s` is kept.
//! - Flow form (`x_t = (1-t) x0 + t ε`, `v = ε - x0`): `x̂0 = x_t - t v_θ`;
//!   forward `v̂ = v_θ + s(t) ∇_{x_t} ℓ(x̂0)` with `σ_t = t`; backward `ṽ = v̂ - Δ / t` (so the
//!   endpoint estimate is `x̂0 + Δ`); re-noising along the interpolant from `s` to `t`:
//!   `x_t' = ((1-t)/(1-s)) x_s + √(t² - ((1-t) s/(1-s))²) ε'`.
//!
//! Fixed objects (moved mask 0) receive no gradient and no Δ.

pub mod analytic;

use crate::diffusion::{Denoiser, Hold};
use burn::tensor::Tensor;
use serde::{Deserialize, Serialize};

/// A differentiable per-candidate loss on clean normalised poses.
pub trait GuidanceLoss {
    /// Loss `[B]` (>= 0) of clean normalised poses `x0` `[B, N, 9]`; differentiable in `x0`.
    fn loss(&self, x0: Tensor<3>) -> Tensor<1>;
}

/// Default forward-guidance scale `s₀`.
pub const DEFAULT_FORWARD_SCALE: f64 = 1.0;
/// Default number `m` of backward gradient steps: none, because forward guidance alone meets
/// the most goals at the lowest latency (docs/results.md, guidance ablation).
pub const DEFAULT_BACKWARD_STEPS: usize = 0;
/// Default backward learning rate (normalised pose units per unit loss gradient).
pub const DEFAULT_BACKWARD_LR: f64 = 0.01;
/// Default self-recurrence count `k`: 1, no recurrence (see [`DEFAULT_BACKWARD_STEPS`]).
pub const DEFAULT_RECURRENCE: usize = 1;
/// Backward steps `m` of full Universal Guidance ([`GuidanceConfig::universal`]).
pub const UNIVERSAL_BACKWARD_STEPS: usize = 5;
/// Self-recurrence `k` of full Universal Guidance ([`GuidanceConfig::universal`]).
pub const UNIVERSAL_RECURRENCE: usize = 2;
/// Default bound on the per-candidate norm of the forward gradient.
pub const DEFAULT_MAX_GRAD_NORM: f64 = 10.0;

/// How `s(t)` varies with the noise level.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ScaleSchedule {
    /// `s(t) = s₀`.
    Constant,
    /// `s(t) = s₀ · σ_t` (`σ_t = √(1-ᾱ_t)` for DDPM, `t` for flow).
    NoiseStd,
}

/// Universal Guidance settings (serde; every field has the documented default).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct GuidanceConfig {
    /// Forward scale `s₀` ([`DEFAULT_FORWARD_SCALE`]); 0 disables forward guidance.
    pub forward_scale: f64,
    /// How `s(t)` depends on the noise level (default [`ScaleSchedule::NoiseStd`]).
    pub scale_schedule: ScaleSchedule,
    /// Backward gradient steps `m` ([`DEFAULT_BACKWARD_STEPS`]); 0 disables backward guidance.
    pub backward_steps: usize,
    /// Backward learning rate ([`DEFAULT_BACKWARD_LR`]).
    pub backward_lr: f64,
    /// Self-recurrence `k` per step ([`DEFAULT_RECURRENCE`]); 1 means no re-noising.
    pub recurrence: usize,
    /// Per-candidate bound on `|∇ℓ|` of the forward term ([`DEFAULT_MAX_GRAD_NORM`]); 0 = none.
    pub max_grad_norm: f64,
}

impl Default for GuidanceConfig {
    fn default() -> GuidanceConfig {
        GuidanceConfig {
            forward_scale: DEFAULT_FORWARD_SCALE,
            scale_schedule: ScaleSchedule::NoiseStd,
            backward_steps: DEFAULT_BACKWARD_STEPS,
            backward_lr: DEFAULT_BACKWARD_LR,
            recurrence: DEFAULT_RECURRENCE,
            max_grad_norm: DEFAULT_MAX_GRAD_NORM,
        }
    }
}

impl GuidanceConfig {
    /// Forward guidance only.
    pub fn forward(scale: f64) -> GuidanceConfig {
        GuidanceConfig { forward_scale: scale, backward_steps: 0, recurrence: 1, ..GuidanceConfig::default() }
    }

    /// Full Universal Guidance as Bansal et al. run it: forward guidance, [`UNIVERSAL_BACKWARD_STEPS`]
    /// backward steps and self-recurrence [`UNIVERSAL_RECURRENCE`]; the research baseline the
    /// planner's default is compared with.
    pub fn universal() -> GuidanceConfig {
        GuidanceConfig { backward_steps: UNIVERSAL_BACKWARD_STEPS, recurrence: UNIVERSAL_RECURRENCE, ..GuidanceConfig::default() }
    }

    /// `s(t)` for noise standard deviation `sigma`.
    pub fn scale(&self, sigma: f64) -> f64 {
        match self.scale_schedule {
            ScaleSchedule::Constant => self.forward_scale,
            ScaleSchedule::NoiseStd => self.forward_scale * sigma,
        }
    }

    /// Checks the settings are usable.
    pub fn validate(&self) -> Result<(), String> {
        if !self.forward_scale.is_finite() || self.forward_scale < 0.0 {
            return Err(format!("guidance forward_scale must be finite and >= 0, got {}", self.forward_scale));
        }
        if !self.backward_lr.is_finite() || self.backward_lr < 0.0 {
            return Err(format!("guidance backward_lr must be finite and >= 0, got {}", self.backward_lr));
        }
        if self.recurrence == 0 {
            return Err("guidance recurrence must be at least 1".into());
        }
        if !self.max_grad_norm.is_finite() || self.max_grad_norm < 0.0 {
            return Err(format!("guidance max_grad_norm must be finite and >= 0, got {}", self.max_grad_norm));
        }
        Ok(())
    }
}

/// A loss together with its settings, as handed to a sampler.
#[derive(Clone, Copy)]
pub struct Guidance<'a> {
    /// Settings.
    pub config: &'a GuidanceConfig,
    /// The loss on clean normalised poses.
    pub loss: &'a dyn GuidanceLoss,
}

/// What the network predicts at one level, with the conversions to and from x0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Param {
    /// Noise prediction at cumulative `alpha_bar`.
    Eps {
        /// `ᾱ_t`.
        alpha_bar: f64,
    },
    /// Velocity prediction at flow time `t`.
    Velocity {
        /// `t ∈ (0, 1]`.
        t: f64,
    },
}

/// Smallest `1 - ᾱ` or `t` used as a divisor.
pub const MIN_SIGMA: f64 = 1e-6;

impl Param {
    /// Noise standard deviation `σ_t`.
    pub fn sigma(self) -> f64 {
        match self {
            Param::Eps { alpha_bar } => (1.0 - alpha_bar).max(0.0).sqrt(),
            Param::Velocity { t } => t,
        }
    }

    /// x0 estimate: `(z - √(1-ᾱ) ε)/√ᾱ` or `x_t - t v`.
    pub fn x0(self, z: Tensor<3>, pred: Tensor<3>) -> Tensor<3> {
        match self {
            Param::Eps { alpha_bar } => (z - pred.mul_scalar((1.0 - alpha_bar).sqrt())).div_scalar(alpha_bar.sqrt()),
            Param::Velocity { t } => z - pred.mul_scalar(t),
        }
    }

    /// The prediction whose x0 estimate is `x0`: `(z - √ᾱ x0)/√(1-ᾱ)` or `(x_t - x0)/t`.
    pub fn pred_from_x0(self, z: Tensor<3>, x0: Tensor<3>) -> Tensor<3> {
        match self {
            Param::Eps { alpha_bar } => (z - x0.mul_scalar(alpha_bar.sqrt())).div_scalar((1.0 - alpha_bar).max(MIN_SIGMA).sqrt()),
            Param::Velocity { t } => (z - x0).div_scalar(t.max(MIN_SIGMA)),
        }
    }

    /// Backward-guidance update: `ε̂ - √(ᾱ/(1-ᾱ)) Δ` or `v̂ - Δ/t`.
    pub fn shift_by_delta(self, pred: Tensor<3>, delta: Tensor<3>) -> Tensor<3> {
        match self {
            Param::Eps { alpha_bar } => pred - delta.mul_scalar((alpha_bar / (1.0 - alpha_bar).max(MIN_SIGMA)).sqrt()),
            Param::Velocity { t } => pred - delta.div_scalar(t.max(MIN_SIGMA)),
        }
    }
}

/// DDPM re-noising from step s back to step t (`ᾱ_t < ᾱ_s`):
/// `z_t = √(ᾱ_t/ᾱ_s) z_s + √(1 - ᾱ_t/ᾱ_s) ε'`.
pub fn renoise_ddpm(z_s: Tensor<3>, alpha_bar_t: f64, alpha_bar_s: f64, noise: Tensor<3>) -> Tensor<3> {
    let ratio = (alpha_bar_t / alpha_bar_s).clamp(0.0, 1.0);
    z_s.mul_scalar(ratio.sqrt()) + noise.mul_scalar((1.0 - ratio).sqrt())
}

/// Flow re-noising from time s back to t > s along the interpolant:
/// `x_t = ((1-t)/(1-s)) x_s + √(t² - ((1-t) s/(1-s))²) ε'`.
pub fn renoise_flow(x_s: Tensor<3>, t: f64, s: f64, noise: Tensor<3>) -> Tensor<3> {
    let c = (1.0 - t) / (1.0 - s).max(MIN_SIGMA);
    let var = (t * t - (c * s).powi(2)).max(0.0);
    x_s.mul_scalar(c) + noise.mul_scalar(var.sqrt())
}

/// One (possibly guided) network prediction.
pub struct GuidedPrediction {
    /// The prediction to step with (`ε̃`/`ṽ` when guided, the network's otherwise).
    pub pred: Tensor<3>,
    /// x0 estimate of `pred` (fixed objects held).
    pub x0: Tensor<3>,
    /// Loss `[B]` of the network's own x0 estimate, when a loss is present.
    pub loss: Option<Tensor<1>>,
}

fn zeros_like(t: &Tensor<3>) -> Tensor<3> {
    Tensor::zeros(t.dims(), &t.device())
}

/// Per-candidate clipping of `g` `[B, N, 9]` to norm at most `max_norm` (0 = no clipping).
pub fn clip_per_candidate(g: Tensor<3>, max_norm: f64) -> Tensor<3> {
    if max_norm <= 0.0 {
        return g;
    }
    let norm = g.clone().powi_scalar(2).sum_dim(2).sum_dim(1).add_scalar(1e-12).sqrt();
    let factor = norm.recip().mul_scalar(max_norm).clamp_max(1.0);
    g * factor
}

/// `m` steps of gradient descent on `Δ` minimising `ℓ(x0 + Δ)`, fixed objects untouched.
pub fn backward_delta(loss: &dyn GuidanceLoss, x0: &Tensor<3>, steps: usize, lr: f64, hold: Option<&Hold>) -> Tensor<3> {
    let x0 = x0.clone().detach();
    let mut delta = zeros_like(&x0);
    for _ in 0..steps {
        let d = delta.clone().detach().autodiff().require_grad();
        let x = x0.clone() + d.clone();
        let l = loss.loss(x).sum();
        let grads = l.backward();
        let Some(g) = d.grad(&grads) else { break };
        let g = match hold {
            Some(h) => h.mask_moved(g),
            None => g,
        };
        delta = delta.detach() - g.mul_scalar(lr);
    }
    delta.detach()
}

/// The network's prediction at `z` / `level`, steered by `guidance` when given:
/// forward term through the network, then backward Δ; see the module docs.
pub fn guided_prediction(
    denoiser: &dyn Denoiser,
    z: Tensor<3>,
    level: Tensor<1>,
    param: Param,
    guidance: Option<Guidance<'_>>,
    hold: Option<&Hold>,
) -> GuidedPrediction {
    let held = |x: Tensor<3>| match hold {
        Some(h) => h.apply(x),
        None => x,
    };
    let Some(g) = guidance else {
        let pred = denoiser.predict(z.clone(), level).detach();
        let x0 = held(param.x0(z, pred.clone()));
        return GuidedPrediction { pred, x0, loss: None };
    };
    let cfg = g.config;
    let (mut pred, loss) = if cfg.forward_scale > 0.0 {
        let zl = z.clone().detach().autodiff().require_grad();
        let pred = denoiser.predict(zl.clone(), level);
        let x0 = held(param.x0(zl.clone(), pred.clone()));
        let l = g.loss.loss(x0);
        let grads = l.clone().sum().backward();
        let pred = pred.detach();
        let grad = zl.grad(&grads).unwrap_or_else(|| zeros_like(&z));
        let grad = match hold {
            Some(h) => h.mask_moved(grad),
            None => grad,
        };
        let grad = clip_per_candidate(grad, cfg.max_grad_norm);
        (pred + grad.mul_scalar(cfg.scale(param.sigma())), Some(l.detach()))
    } else {
        let pred = denoiser.predict(z.clone(), level).detach();
        let l = g.loss.loss(held(param.x0(z.clone(), pred.clone()))).detach();
        (pred, Some(l))
    };
    if cfg.backward_steps > 0 && cfg.backward_lr > 0.0 {
        let x0 = held(param.x0(z.clone(), pred.clone()));
        let delta = backward_delta(g.loss, &x0, cfg.backward_steps, cfg.backward_lr, hold);
        pred = param.shift_by_delta(pred, delta);
    }
    let x0 = held(param.x0(z, pred.clone()));
    GuidedPrediction { pred, x0, loss }
}

#[cfg(test)]
mod tests;
