//! Noise schedules shared by training and sampling.
//!
//! DDPM (Nichol & Dhariwal cosine schedule), integer steps `t = 1..=T`:
//! `alpha_bar(t) = f(t)/f(0)`, `f(t) = cos^2(((t/T) + s)/(1 + s) · π/2)`, `s = 0.008`,
//! clipped so `beta_t = 1 - alpha_bar(t)/alpha_bar(t-1) <= 0.999`.
//! Forward process: `z_t = sqrt(alpha_bar_t) x0 + sqrt(1 - alpha_bar_t) eps`.
//!
//! Flow matching (rectified flow), continuous `t ∈ [0, 1]`, `t = 1` is pure noise:
//! `x_t = (1 - t) x0 + t eps`, velocity target `v = eps - x0`, so `x0 = x_t - t v`.

/// Cosine-schedule offset `s`.
pub const COSINE_OFFSET: f64 = 0.008;
/// Largest per-step beta allowed by the cosine schedule.
pub const MAX_BETA: f64 = 0.999;

/// Discrete cosine schedule over `T` steps; index 0 is the clean data (`alpha_bar = 1`).
#[derive(Clone, Debug, PartialEq)]
pub struct CosineSchedule {
    /// `alpha_bar[t]` for `t = 0..=T`.
    pub alpha_bar: Vec<f64>,
}

impl CosineSchedule {
    /// Schedule with `steps` = T noise levels.
    pub fn new(steps: usize) -> CosineSchedule {
        let f = |t: f64| (((t / steps as f64) + COSINE_OFFSET) / (1.0 + COSINE_OFFSET) * std::f64::consts::FRAC_PI_2).cos().powi(2);
        let f0 = f(0.0);
        let mut alpha_bar = vec![1.0];
        for t in 1..=steps {
            let raw = f(t as f64) / f0;
            let prev: f64 = alpha_bar[t - 1];
            let beta = (1.0 - raw / prev).min(MAX_BETA);
            alpha_bar.push(prev * (1.0 - beta));
        }
        CosineSchedule { alpha_bar }
    }

    /// Number of noise levels T.
    pub fn steps(&self) -> usize {
        self.alpha_bar.len() - 1
    }

    /// `alpha_bar_t`.
    pub fn alpha_bar(&self, t: usize) -> f64 {
        self.alpha_bar[t.min(self.steps())]
    }

    /// `x0 = (z_t - sqrt(1 - alpha_bar) eps) / sqrt(alpha_bar)` coefficients `(a, b)` with
    /// `x0 = a z_t - b eps`.
    pub fn x0_coefficients(&self, t: usize) -> (f64, f64) {
        let ab = self.alpha_bar(t);
        (1.0 / ab.sqrt(), (1.0 - ab).sqrt() / ab.sqrt())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cosine_schedule_is_monotone_and_bounded() {
        let s = CosineSchedule::new(100);
        assert_eq!(s.steps(), 100);
        assert_eq!(s.alpha_bar(0), 1.0);
        for t in 1..=100 {
            assert!(s.alpha_bar(t) < s.alpha_bar(t - 1));
            assert!(s.alpha_bar(t) > 0.0);
        }
        assert!(s.alpha_bar(100) < 1e-3);
        assert!(s.alpha_bar(1) > 0.999);
    }

    #[test]
    fn x0_coefficients_invert_forward_process() {
        let s = CosineSchedule::new(100);
        let (x0, eps, t) = (0.7, -1.3, 40);
        let ab = s.alpha_bar(t);
        let z = ab.sqrt() * x0 + (1.0 - ab).sqrt() * eps;
        let (a, b) = s.x0_coefficients(t);
        assert!((a * z - b * eps - x0).abs() < 1e-12);
    }
}
