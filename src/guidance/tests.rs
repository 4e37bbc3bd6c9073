//! Guidance algebra checked numerically, and guided sampling on an analytic Gaussian-mixture
//! prior (no network).

use super::analytic::GaussianMixturePrior;
use super::*;
use crate::sampler::{sample, SampleOptions, SamplerConfig, SamplerKind};
use crate::diffusion::{CosineSchedule, Objective};
use crate::geometry::Point;
use crate::language::{Goal, Relation, RelationKind};
use crate::relations::RelationalLoss;
use burn::tensor::{Device, TensorData};
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};

fn t3(v: Vec<f32>, shape: [usize; 3]) -> Tensor<3> {
    Tensor::from_data(TensorData::new(v, shape), &Device::flex())
}

fn vec3(t: &Tensor<3>) -> Vec<f32> {
    t.clone().try_into_vec_as::<f32>().unwrap()
}

fn normal(n: usize, seed: u64) -> Vec<f32> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    (0..n).map(|_| StandardNormal.sample(&mut rng)).collect()
}

fn close(a: &[f32], b: &[f32], tol: f32) {
    for (x, y) in a.iter().zip(b) {
        assert!((x - y).abs() <= tol * (1.0 + y.abs()), "{x} vs {y}");
    }
}

#[test]
fn eps_x0_conversions_invert() {
    let s = CosineSchedule::new(100);
    let x0 = normal(18, 1);
    let eps = normal(18, 2);
    for t in [1usize, 10, 50, 90] {
        let ab = s.alpha_bar(t);
        let z: Vec<f32> = x0.iter().zip(&eps).map(|(x, e)| (ab.sqrt() as f32) * x + ((1.0 - ab).sqrt() as f32) * e).collect();
        let p = Param::Eps { alpha_bar: ab };
        close(&vec3(&p.x0(t3(z.clone(), [1, 2, 9]), t3(eps.clone(), [1, 2, 9]))), &x0, 1e-3);
        close(&vec3(&p.pred_from_x0(t3(z, [1, 2, 9]), t3(x0.clone(), [1, 2, 9]))), &eps, 1e-3);
    }
    for t in [0.1f64, 0.5, 0.9] {
        let z: Vec<f32> = x0.iter().zip(&eps).map(|(x, e)| (1.0 - t as f32) * x + t as f32 * e).collect();
        let v: Vec<f32> = x0.iter().zip(&eps).map(|(x, e)| e - x).collect();
        let p = Param::Velocity { t };
        close(&vec3(&p.x0(t3(z.clone(), [1, 2, 9]), t3(v.clone(), [1, 2, 9]))), &x0, 1e-4);
        close(&vec3(&p.pred_from_x0(t3(z, [1, 2, 9]), t3(x0.clone(), [1, 2, 9]))), &v, 1e-3);
    }
}

#[test]
fn backward_update_moves_x0_by_delta() {
    let z = normal(18, 3);
    let eps = normal(18, 4);
    let delta = normal(18, 5).iter().map(|d| 0.1 * d).collect::<Vec<_>>();
    for p in [Param::Eps { alpha_bar: 0.3 }, Param::Eps { alpha_bar: 0.97 }, Param::Velocity { t: 0.4 }] {
        let x0_hat = vec3(&p.x0(t3(z.clone(), [1, 2, 9]), t3(eps.clone(), [1, 2, 9])));
        let shifted = p.shift_by_delta(t3(eps.clone(), [1, 2, 9]), t3(delta.clone(), [1, 2, 9]));
        let x0_new = vec3(&p.x0(t3(z.clone(), [1, 2, 9]), shifted));
        let expect: Vec<f32> = x0_hat.iter().zip(&delta).map(|(a, d)| a + d).collect();
        close(&x0_new, &expect, 1e-4);
    }
}

/// `|x - target|²` per candidate.
struct Quadratic {
    target: Vec<f32>,
}

impl GuidanceLoss for Quadratic {
    fn loss(&self, x0: Tensor<3>) -> Tensor<1> {
        let [b, n, c] = x0.dims();
        let t: Tensor<3> = Tensor::from_data(TensorData::new(self.target.clone(), [1, n, c]), &x0.device());
        (x0 - t).powi_scalar(2).sum_dim(2).sum_dim(1).reshape([b])
    }
}

#[test]
fn backward_delta_descends_the_loss() {
    let target = normal(18, 6);
    let q = Quadratic { target: target.clone() };
    let x0 = t3(vec![0.0; 18], [1, 2, 9]);
    // Gradient descent on |x0 + Δ - target|² with rate lr: Δ_m = (1 - (1 - 2 lr)^m) target.
    let (m, lr) = (4usize, 0.1f64);
    let d = vec3(&backward_delta(&q, &x0, m, lr, None));
    let f = 1.0 - (1.0 - 2.0 * lr).powi(m as i32);
    close(&d, &target.iter().map(|t| (f as f32) * t).collect::<Vec<_>>(), 1e-4);
}

#[test]
fn renoising_restores_the_marginal_variance() {
    let n = 40_005;
    let s = CosineSchedule::new(100);
    let v0 = 0.25f64;
    let x0: Vec<f32> = normal(n, 7).iter().map(|x| x * (v0.sqrt() as f32)).collect();
    let e1 = normal(n, 8);
    let e2 = t3(normal(n, 9), [1, n / 9, 9]);
    let var = |v: &[f32]| {
        let m = v.iter().sum::<f32>() / v.len() as f32;
        v.iter().map(|x| (x - m).powi(2)).sum::<f32>() as f64 / v.len() as f64
    };
    let (t, sm) = (60usize, 55usize);
    let (ab_t, ab_s) = (s.alpha_bar(t), s.alpha_bar(sm));
    let z_s: Vec<f32> = x0.iter().zip(&e1).map(|(x, e)| (ab_s.sqrt() as f32) * x + ((1.0 - ab_s).sqrt() as f32) * e).collect();
    let z_t = vec3(&renoise_ddpm(t3(z_s, [1, n / 9, 9]), ab_t, ab_s, e2.clone()));
    let expect = ab_t * v0 + 1.0 - ab_t;
    assert!((var(&z_t) - expect).abs() < 0.02 * expect, "ddpm: {} vs {expect}", var(&z_t));
    let (tf, sf) = (0.7f64, 0.6f64);
    let x_s: Vec<f32> = x0.iter().zip(&e1).map(|(x, e)| (1.0 - sf as f32) * x + sf as f32 * e).collect();
    let x_t = vec3(&renoise_flow(t3(x_s, [1, n / 9, 9]), tf, sf, e2));
    let expect = (1.0 - tf).powi(2) * v0 + tf * tf;
    assert!((var(&x_t) - expect).abs() < 0.02 * expect, "flow: {} vs {expect}", var(&x_t));
}

/// Two objects; 80% of the prior puts object 0 to the right of object 1.
fn two_mode_prior(objective: Objective) -> GaussianMixturePrior {
    let pose = |y0: f32, y1: f32| {
        let mut v = vec![0.0f32; 18];
        for (o, y) in [(0usize, y0), (1, y1)] {
            v[o * 9 + 1] = y;
            v[o * 9 + 3] = 1.0;
            v[o * 9 + 7] = 1.0;
        }
        v
    };
    GaussianMixturePrior { means: vec![pose(-0.3, 0.3), pose(0.3, -0.3)], weights: vec![0.8, 0.2], std: 0.05, objects: 2, objective, steps: 100 }
}

fn left_of_loss() -> RelationalLoss {
    let mut cube = Vec::new();
    for i in [-1.0f32, 1.0] {
        for j in [-1.0f32, 1.0] {
            for k in [-1.0f32, 1.0] {
                cube.push(Point::new(0.03 * i, 0.03 * j, 0.03 * k));
            }
        }
    }
    let goal = Goal { relations: vec![Relation::new(RelationKind::LeftOf, &["o0", "o1"])], ..Goal::default() };
    RelationalLoss::new(&goal, &["o0".to_string(), "o1".to_string()], &[cube.clone(), cube], &[], [0.0; 3], [1.0; 3]).unwrap()
}

fn success_rate(kind: SamplerKind, steps: usize, guidance: Option<&GuidanceConfig>, batch: usize) -> f64 {
    let device = Device::flex();
    let prior = two_mode_prior(kind.objective());
    let loss = left_of_loss();
    let cfg = SamplerConfig { kind, steps, eta: 0.0, seed: 5, ..SamplerConfig::default() };
    let opts = SampleOptions { hold: None, guidance: guidance.map(|c| Guidance { config: c, loss: &loss }), trace: false };
    let out = sample(&prior, &cfg, [batch, 2, 9], &device, opts).unwrap();
    let ok = loss.predicates(&out.x0).iter().filter(|r| r[0]).count();
    ok as f64 / batch as f64
}

/// Settings of the three guided modes used by the tests.
fn modes() -> [(&'static str, GuidanceConfig); 3] {
    [
        ("forward", GuidanceConfig::forward(2.0)),
        ("forward+backward", GuidanceConfig { forward_scale: 1.0, backward_steps: 5, recurrence: 1, ..GuidanceConfig::default() }),
        ("forward+backward+recurrence", GuidanceConfig { forward_scale: 1.0, backward_steps: 5, recurrence: 2, ..GuidanceConfig::default() }),
    ]
}

#[test]
fn guided_ddim_satisfies_the_relation() {
    let batch = 64;
    let unguided = success_rate(SamplerKind::Ddim, 20, None, batch);
    println!("ddim unguided: {unguided:.3}");
    assert!(unguided < 0.5, "unguided already satisfies: {unguided}");
    for (name, cfg) in modes() {
        let r = success_rate(SamplerKind::Ddim, 20, Some(&cfg), batch);
        println!("ddim {name}: {r:.3}");
        assert!(r >= 0.95, "{name}: {r}");
    }
}

#[test]
fn guided_flow_satisfies_the_relation() {
    let batch = 64;
    let unguided = success_rate(SamplerKind::FlowEuler, 20, None, batch);
    println!("flow unguided: {unguided:.3}");
    assert!(unguided < 0.5, "unguided already satisfies: {unguided}");
    for (name, cfg) in modes() {
        let r = success_rate(SamplerKind::FlowEuler, 20, Some(&cfg), batch);
        println!("flow {name}: {r:.3}");
        assert!(r >= 0.95, "{name}: {r}");
    }
}

#[test]
fn config_serde_defaults() {
    let c: GuidanceConfig = serde_json::from_str("{}").unwrap();
    assert_eq!(c, GuidanceConfig::default());
    let c: GuidanceConfig = serde_json::from_str(r#"{"backward_steps": 0, "scale_schedule": "constant"}"#).unwrap();
    assert_eq!(c.backward_steps, 0);
    assert_eq!(c.scale_schedule, ScaleSchedule::Constant);
    assert!(GuidanceConfig { recurrence: 0, ..GuidanceConfig::default() }.validate().is_err());
}

#[test]
fn forward_gradient_goes_through_the_network() {
    // ε̂ - ε equals ∇_z ℓ(x̂0(z)) (constant s = 1, no clipping), checked by central differences.
    let prior = two_mode_prior(Objective::Ddpm);
    let q = Quadratic { target: normal(18, 10) };
    let cfg = GuidanceConfig { forward_scale: 1.0, scale_schedule: ScaleSchedule::Constant, backward_steps: 0, recurrence: 1, max_grad_norm: 0.0, backward_lr: 0.0 };
    let t = 30usize;
    let ab = CosineSchedule::new(100).alpha_bar(t);
    let p = Param::Eps { alpha_bar: ab };
    let z = normal(18, 11);
    let level = Tensor::<1>::full([1], t as f32, &Device::flex());
    let guided = guided_prediction(&prior, t3(z.clone(), [1, 2, 9]), level.clone(), p, Some(Guidance { config: &cfg, loss: &q }), None);
    let plain = guided_prediction(&prior, t3(z.clone(), [1, 2, 9]), level.clone(), p, None, None);
    let g: Vec<f32> = vec3(&guided.pred).iter().zip(vec3(&plain.pred)).map(|(a, b)| a - b).collect();
    let f = |zv: Vec<f32>| {
        let zt = t3(zv, [1, 2, 9]);
        let eps = prior.predict(zt.clone(), level.clone());
        q.loss(p.x0(zt, eps)).try_into_vec_as::<f32>().unwrap()[0] as f64
    };
    let h = 1e-2f32;
    for k in [0usize, 1, 4, 10, 17] {
        let (mut zp, mut zm) = (z.clone(), z.clone());
        zp[k] += h;
        zm[k] -= h;
        let fd = (f(zp) - f(zm)) / (2.0 * h as f64);
        assert!((fd - g[k] as f64).abs() < 0.02 * (1.0 + fd.abs()), "coordinate {k}: finite difference {fd} vs autodiff {}", g[k]);
    }
}

#[test]
fn guided_ddpm_and_heun_satisfy_the_relation() {
    let (_, fwd) = &modes()[0];
    let (_, full) = &modes()[2];
    let r = success_rate(SamplerKind::Ddpm, 0, Some(fwd), 32);
    println!("ddpm forward: {r:.3}");
    assert!(r >= 0.95, "ddpm forward: {r}");
    let r = success_rate(SamplerKind::FlowHeun, 10, Some(full), 32);
    println!("heun forward+backward+recurrence: {r:.3}");
    assert!(r >= 0.95, "heun: {r}");
}
