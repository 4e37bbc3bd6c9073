//! An exact denoiser for a Gaussian-mixture prior over poses (no network): the test bed of
//! the samplers and of guidance.
//!
//! Prior over the flattened pose `x0 ∈ R^D` (`D = N·9`): `Σ_k w_k N(μ_k, σ² I)`.
//! With `z = a x0 + b ε` (DDPM: `a = √ᾱ_t`, `b = √(1-ᾱ_t)`; flow: `a = 1-t`, `b = t`),
//! each component gives `z ~ N(a μ_k, v I)`, `v = a²σ² + b²`, responsibilities
//! `r_k ∝ w_k exp(-|z - a μ_k|²/(2v))`, and
//! `E[x0 | z] = Σ_k r_k (μ_k + (aσ²/v)(z - a μ_k))`. The exact noise is
//! `E[ε | z] = (z - a E[x0|z]) / b` and the exact velocity `E[ε|z] - E[x0|z]`.
//! Everything is written in tensor ops, so it is differentiable in `z`.

use crate::diffusion::{CosineSchedule, Denoiser, Objective};
use burn::tensor::activation::softmax;
use burn::tensor::{Tensor, TensorData};

/// Smallest noise scale `b` divided by.
const MIN_B: f64 = 1e-4;

/// Exact denoiser of a Gaussian mixture over `[N, 9]` poses.
#[derive(Clone, Debug)]
pub struct GaussianMixturePrior {
    /// Component means, each `N·9` values.
    pub means: Vec<Vec<f32>>,
    /// Component weights (normalised on use).
    pub weights: Vec<f32>,
    /// Shared isotropic standard deviation σ.
    pub std: f32,
    /// Objects per candidate.
    pub objects: usize,
    /// DDPM or flow.
    pub objective: Objective,
    /// DDPM steps T (cosine schedule).
    pub steps: usize,
}

impl GaussianMixturePrior {
    /// `(a, b)` of `z = a x0 + b ε` at `level`.
    pub fn coefficients(&self, level: f64) -> (f64, f64) {
        match self.objective {
            Objective::Ddpm => {
                let ab = CosineSchedule::new(self.steps).alpha_bar(level.round().max(0.0) as usize);
                (ab.sqrt(), (1.0 - ab).max(0.0).sqrt())
            }
            Objective::Flow => (1.0 - level, level),
        }
    }

    /// `E[x0 | z]` `[B, N, 9]` at `level`.
    pub fn posterior_mean(&self, z: Tensor<3>, level: f64) -> Tensor<3> {
        let [b, n, c] = z.dims();
        let d = n * c;
        let device = z.device();
        let k = self.means.len();
        let (a, bn) = self.coefficients(level);
        let s2 = (self.std as f64).powi(2);
        let v = a * a * s2 + bn * bn;
        let flat: Vec<f32> = self.means.iter().flatten().copied().collect();
        let mu: Tensor<2> = Tensor::from_data(TensorData::new(flat, [k, d]), &device);
        let wsum: f32 = self.weights.iter().sum::<f32>().max(f32::MIN_POSITIVE);
        let logw: Vec<f32> = self.weights.iter().map(|w| (w / wsum).max(1e-30).ln()).collect();
        let logw: Tensor<2> = Tensor::from_data(TensorData::new(logw, [1, k]), &device);
        let zf = z.reshape([b, d]);
        // |z - a μ|² = |z|² - 2a z·μ + a²|μ|²
        let zz = zf.clone().powi_scalar(2).sum_dim(1); // [B,1]
        let zm = zf.clone().matmul(mu.clone().transpose()); // [B,K]
        let mm = mu.clone().powi_scalar(2).sum_dim(1).reshape([1, k]); // [1,K]
        let dist = zz - zm.mul_scalar(2.0 * a) + mm.mul_scalar(a * a);
        let r = softmax(logw - dist.div_scalar(2.0 * v), 1); // [B,K]
        let shrink = a * s2 / v;
        let mean_mu = r.matmul(mu); // [B,D]
        let x0 = mean_mu.mul_scalar(1.0 - a * shrink) + zf.mul_scalar(shrink);
        x0.reshape([b, n, c])
    }
}

impl Denoiser for GaussianMixturePrior {
    fn predict(&self, x_t: Tensor<3>, level: Tensor<1>) -> Tensor<3> {
        let lv = level.try_into_vec_as::<f32>().ok().and_then(|v| v.first().copied()).unwrap_or(0.0) as f64;
        let (a, b) = self.coefficients(lv);
        let x0 = self.posterior_mean(x_t.clone(), lv);
        let eps = (x_t - x0.clone().mul_scalar(a)).div_scalar(b.max(MIN_B));
        match self.objective {
            Objective::Ddpm => eps,
            Objective::Flow => eps - x0,
        }
    }

    fn objective(&self) -> Objective {
        self.objective
    }

    fn train_steps(&self) -> usize {
        self.steps
    }
}
