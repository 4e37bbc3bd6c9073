//! [`SceneDenoiser`]: the model bound to one scene, implementing [`Denoiser`].
//!
//! The scene encoding (shapes, environment keys/values, moved mask) is computed once in
//! [`SceneDenoiser::new`] and broadcast over the `B` candidates of every `predict` call.
//!
//! Fixed objects: their rows of `x_t` are replaced by their true (observed) pose before the
//! network sees them, and their rows of the output are the *exact* prediction for a clean pose
//! `x0 = f`, so any sampler keeps them where they are:
//! DDPM `ε = (x_t - √ᾱ_t f) / √(1 - ᾱ_t)`, flow `v = (x_t - f) / t` (t floored at [`MIN_FLOW_T`]).

use super::{ModelConfig, ModelError, PoseModel, PreparedScene, SceneBatch, SceneEncoding};
use crate::diffusion::{CosineSchedule, Denoiser, Objective};
use burn::prelude::*;

/// Smallest flow time used when dividing by `t` for fixed objects.
pub const MIN_FLOW_T: f64 = 1e-3;

/// The pose model bound to one scene (see the module docs).
#[derive(Clone, Debug)]
pub struct SceneDenoiser {
    model: PoseModel,
    config: ModelConfig,
    encoding: SceneEncoding,
    moved_mask: Vec<bool>,
    moved: Tensor<3>,
    fixed: Tensor<3>,
    schedule: CosineSchedule,
}

impl SceneDenoiser {
    /// Encodes `scene` once with `model` and binds the moved mask (one flag per object).
    ///
    /// The model's parameters are frozen in the bound copy, so on an autodiff device only
    /// `x_t` is tracked (guidance gradients, no parameter gradients).
    pub fn new(model: &PoseModel, config: &ModelConfig, scene: &PreparedScene, moved: &[bool]) -> Result<SceneDenoiser, ModelError> {
        config.validate()?;
        let model = model.clone().no_grad();
        let device = model.device();
        let batch = SceneBatch::new(&[scene], &[moved], config, &device)?;
        let encoding = model.encode(&batch).detach();
        let n = scene.num_objects();
        let mv: Vec<f32> = moved.iter().flat_map(|&m| [if m { 1.0f32 } else { 0.0 }; 9]).collect();
        let fixed: Vec<f32> = scene.observed_poses.iter().flatten().copied().collect();
        Ok(SceneDenoiser {
            model,
            config: config.clone(),
            encoding,
            moved_mask: moved.to_vec(),
            moved: Tensor::from_data(TensorData::new(mv, [1, n, 9]), &device),
            fixed: Tensor::from_data(TensorData::new(fixed, [1, n, 9]), &device),
            schedule: CosineSchedule::new(config.train_steps.max(1)),
        })
    }

    /// The per-object moved flags this denoiser was bound with.
    pub fn moved(&self) -> &[bool] {
        &self.moved_mask
    }

    /// The model configuration.
    pub fn config(&self) -> &ModelConfig {
        &self.config
    }

    /// Per-candidate `(a, c)` so that the fixed-object oracle is `(x_t - a f) · c`.
    fn oracle_coefficients(&self, levels: &[f32]) -> (Vec<f32>, Vec<f32>) {
        levels
            .iter()
            .map(|&l| match self.config.objective {
                Objective::Ddpm => {
                    let t = (l.round().max(1.0) as usize).min(self.schedule.steps());
                    let ab = self.schedule.alpha_bar(t);
                    (ab.sqrt() as f32, (1.0 / (1.0 - ab).max(1e-12).sqrt()) as f32)
                }
                Objective::Flow => (1.0, (1.0 / (l as f64).max(MIN_FLOW_T)) as f32),
            })
            .unzip()
    }
}

impl Denoiser for SceneDenoiser {
    /// Noise/velocity for `x_t` `[B, N, 9]` at `level` `[B]`; panics if `N` differs from the
    /// bound scene's object count (a programming error, not user input).
    fn predict(&self, x_t: Tensor<3>, level: Tensor<1>) -> Tensor<3> {
        let [b, n, _] = x_t.dims();
        assert_eq!(n, self.moved_mask.len(), "x_t has {n} objects, the bound scene {}", self.moved_mask.len());
        let device = x_t.device();
        let levels: Vec<f32> = level.into_data().iter::<f32>().collect();
        let tau: Vec<f32> = levels.iter().map(|&l| self.config.level_to_unit(l as f64) as f32).collect();
        let tau = Tensor::<1>::from_data(TensorData::new(tau, [b]), &device);
        let moved = self.moved.clone().expand([b, n, 9]);
        let keep = moved.clone().neg().add_scalar(1.0);
        let fixed = self.fixed.clone().expand([b, n, 9]);
        let x_in = x_t.clone() * moved.clone() + fixed.clone() * keep.clone();
        let pred = self.model.denoise(&self.encoding, x_in, tau);
        let (a, c) = self.oracle_coefficients(&levels);
        let a = Tensor::<1>::from_data(TensorData::new(a, [b]), &device).reshape([b, 1, 1]).expand([b, n, 9]);
        let c = Tensor::<1>::from_data(TensorData::new(c, [b]), &device).reshape([b, 1, 1]).expand([b, n, 9]);
        let oracle = (x_t - fixed * a) * c;
        pred * moved + oracle * keep
    }

    fn objective(&self) -> Objective {
        self.config.objective
    }

    fn train_steps(&self) -> usize {
        self.config.train_steps
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Point;
    use crate::model::scene::tests::synthetic_clouds;

    fn setup(device: &Device, objective: Objective) -> (PoseModel, ModelConfig, PreparedScene) {
        let config = ModelConfig { objective, ..ModelConfig::tiny() };
        device.seed(11);
        let model = PoseModel::new(&config, device);
        let (env, objs) = synthetic_clouds(3, 3);
        let refs: Vec<&[Point]> = objs.iter().map(|o| o.as_slice()).collect();
        let scene = PreparedScene::new(&env, &refs, &config, 1).unwrap();
        (model, config, scene)
    }

    fn noise(b: usize, n: usize, device: &Device) -> Tensor<3> {
        let v: Vec<f32> = (0..b * n * 9).map(|i| ((i as f32) * 0.37).sin()).collect();
        Tensor::from_data(TensorData::new(v, [b, n, 9]), device)
    }

    #[test]
    fn prediction_is_differentiable_with_respect_to_x_t() {
        let device = Device::flex().autodiff();
        let (model, config, scene) = setup(&device, Objective::Ddpm);
        let den = SceneDenoiser::new(&model, &config, &scene, &[true, true, false]).unwrap();
        let x = noise(4, 3, &device).require_grad();
        let level = Tensor::<1>::from_floats([10.0, 20.0, 50.0, 90.0], &device);
        let out = den.predict(x.clone(), level);
        assert_eq!(out.dims(), [4, 3, 9]);
        let grads = out.sum().backward();
        let g: Vec<f32> = x.grad(&grads).expect("x_t has a gradient").into_data().iter::<f32>().collect();
        // moved objects: gradient through the network; fixed object: the oracle's 1/sqrt(1-ab)
        let moved_norm: f32 = (0..4).flat_map(|b| (0..18).map(move |i| b * 27 + i)).map(|i| g[i].abs()).sum();
        assert!(moved_norm > 1e-4, "no gradient reached moved objects");
        assert!(g.iter().all(|v| v.is_finite()));
    }

    #[test]
    fn one_encoding_broadcasts_over_candidates() {
        let device = Device::flex();
        let (model, config, scene) = setup(&device, Objective::Flow);
        let den = SceneDenoiser::new(&model, &config, &scene, &[true, false, true]).unwrap();
        let x = noise(3, 3, &device);
        let level = Tensor::<1>::from_floats([0.2, 0.5, 0.9], &device);
        let all: Vec<f32> = den.predict(x.clone(), level).into_data().iter::<f32>().collect();
        for b in 0..3 {
            let xb = x.clone().slice([b..b + 1, 0..3, 0..9]);
            let lb = Tensor::<1>::from_floats([[0.2, 0.5, 0.9][b]], &device);
            let one: Vec<f32> = den.predict(xb, lb).into_data().iter::<f32>().collect();
            for (i, v) in one.iter().enumerate() {
                assert!((v - all[b * 27 + i]).abs() < 1e-4);
            }
        }
    }

    #[test]
    fn fixed_objects_get_the_exact_prediction_for_their_pose() {
        let device = Device::flex();
        for objective in [Objective::Ddpm, Objective::Flow] {
            let (model, config, scene) = setup(&device, objective);
            let den = SceneDenoiser::new(&model, &config, &scene, &[true, false, true]).unwrap();
            let x = noise(2, 3, &device);
            let levels = match objective {
                Objective::Ddpm => [30.0f32, 70.0],
                Objective::Flow => [0.3f32, 0.7],
            };
            let out: Vec<f32> = den.predict(x.clone(), Tensor::<1>::from_floats(levels, &device)).into_data().iter::<f32>().collect();
            let xs: Vec<f32> = x.into_data().iter::<f32>().collect();
            let sched = CosineSchedule::new(config.train_steps);
            for (b, &l) in levels.iter().enumerate() {
                for c in 0..9 {
                    let i = b * 27 + 9 + c;
                    let f = scene.observed_poses[1][c];
                    // x0 recovered from the prediction must equal the fixed pose
                    let x0 = match objective {
                        Objective::Ddpm => {
                            let (a, bb) = sched.x0_coefficients(l as usize);
                            a as f32 * xs[i] - bb as f32 * out[i]
                        }
                        Objective::Flow => xs[i] - l * out[i],
                    };
                    assert!((x0 - f).abs() < 1e-3, "{objective:?} x0 {x0} vs {f}");
                }
            }
        }
    }

    #[test]
    fn wrong_moved_mask_is_an_error() {
        let device = Device::flex();
        let (model, config, scene) = setup(&device, Objective::Ddpm);
        assert!(SceneDenoiser::new(&model, &config, &scene, &[true]).is_err());
    }
}
