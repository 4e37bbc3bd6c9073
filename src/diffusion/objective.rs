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

use super::{CosineSchedule, Objective};
use crate::geometry::{Pose9, Point};
use crate::model::{ModelConfig, ModelError, PoseModel, PreparedScene, SceneBatch};
use crate::sim::dataset::Example;
use burn::prelude::*;
use rand::Rng;
use rand_distr::StandardNormal;
use rayon::prelude::*;

/// Smallest flow time drawn in training (keeps `t` away from exactly 0).
pub const MIN_TRAIN_FLOW_T: f64 = 1e-4;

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

/// Prepares one example: clouds -> fixed-size inputs, targets -> normalised 9-D poses.
pub fn prepare_example(example: &Example, config: &ModelConfig) -> Result<TrainingScene, ModelError> {
    let clouds: Vec<&[Point]> = example.objects.iter().map(|o| o.points.as_slice()).collect();
    let completed: Vec<&[Point]> = example.objects.iter().map(|o| o.completed.as_slice()).collect();
    let scene = PreparedScene::with_perception(&example.env_points, &clouds, config, example.seed, &example.board_tops, &completed)?;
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
            for n in 0..n_max {
                let real_moved = n < scene.target.len() && scene.moved[n];
                for c in 0..9 {
                    let eps: f32 = rng.sample(StandardNormal);
                    if n >= scene.target.len() {
                        x_t.push(0.0);
                        target.push(0.0);
                        weight.push(0.0);
                        continue;
                    }
                    let x0 = scene.target[n][c];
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
    }
}

/// Batches the scenes' inputs (moved masks included) on `device`.
pub fn scene_batch(scenes: &[&TrainingScene], config: &ModelConfig, device: &Device) -> Result<SceneBatch, ModelError> {
    let prepared: Vec<&PreparedScene> = scenes.iter().map(|s| &s.scene).collect();
    let moved: Vec<&[bool]> = scenes.iter().map(|s| s.moved.as_slice()).collect();
    SceneBatch::new(&prepared, &moved, config, device)
}

/// Masked MSE of the network on a noisy batch: encode the `S` scenes once, predict all `S·K`
/// copies. Returns a one-element tensor (differentiable on an autodiff device).
pub fn batch_loss(model: &PoseModel, batch: &SceneBatch, noisy: &NoisyBatch) -> Tensor<1> {
    let encoding = model.encode(batch);
    let pred = model.denoise(&encoding, noisy.x_t.clone(), noisy.tau.clone());
    let err = (pred - noisy.target.clone()).square() * noisy.weight.clone();
    err.sum().div_scalar((noisy.weight_sum.max(1.0) * 9.0) as f64)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::sim::dataset::ExampleObject;
    use nalgebra::Rotation3;
    use rand::SeedableRng;

    /// A synthetic example: two boards, `n` objects, the first `n-1` moved to fixed targets.
    pub(crate) fn synthetic_example(n: usize, seed: u64) -> Example {
        let (env, clouds) = crate::model::scene::tests::synthetic_clouds(n, seed);
        let objects = clouds
            .into_iter()
            .enumerate()
            .map(|(k, points)| {
                let moved = k + 1 < n || n == 1;
                let centroid = Point::from(points.iter().fold(nalgebra::Vector3::zeros(), |a, p| a + p.coords) / points.len() as f32);
                ExampleObject {
                    label: format!("obj{k}"),
                    points,
                    target_rotation: if moved { Rotation3::from_euler_angles(0.0, 0.0, 0.5 * k as f32) } else { Rotation3::identity() },
                    target_center: if moved { Point::new(0.1 + 0.05 * k as f32, 0.3 - 0.1 * k as f32, 0.45) } else { centroid },
                    moved,
                    completed: Vec::new(),
                }
            })
            .collect();
        Example { seed, env_points: env, board_tops: Vec::new(), objects }
    }

    #[test]
    fn noisy_batch_follows_the_forward_processes() {
        let cfg = ModelConfig::tiny();
        let ex = prepare_example(&synthetic_example(3, 2), &cfg).unwrap();
        let device = Device::flex();
        let sched = CosineSchedule::new(cfg.train_steps);
        for objective in [Objective::Ddpm, Objective::Flow] {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
            let nb = noisy_batch(&[&ex, &ex], objective, &sched, 3, &mut rng, &device);
            assert_eq!(nb.x_t.dims(), [6, 3, 9]);
            assert_eq!(nb.weight_sum, 12.0); // 2 moved objects x 6 copies
            let x: Vec<f32> = nb.x_t.into_data().iter::<f32>().collect();
            let y: Vec<f32> = nb.target.into_data().iter::<f32>().collect();
            let tau: Vec<f32> = nb.tau.into_data().iter::<f32>().collect();
            for row in 0..6 {
                // fixed object (index 2) keeps its clean pose
                for c in 0..9 {
                    assert_eq!(x[(row * 3 + 2) * 9 + c], ex.target[2][c]);
                }
                // moved object: x_t = a x0 + b eps reconstructs from the target
                let (a, b) = match objective {
                    Objective::Ddpm => {
                        let t = (tau[row] as f64 * cfg.train_steps as f64).round() as usize;
                        let ab = sched.alpha_bar(t);
                        (ab.sqrt() as f32, (1.0 - ab).sqrt() as f32)
                    }
                    Objective::Flow => (1.0 - tau[row], tau[row]),
                };
                for c in 0..9 {
                    let i = row * 27 + c;
                    let x0 = ex.target[0][c];
                    let eps = match objective {
                        Objective::Ddpm => y[i],
                        Objective::Flow => y[i] + x0,
                    };
                    assert!((x[i] - (a * x0 + b * eps)).abs() < 1e-4);
                }
            }
        }
    }

    #[test]
    fn targets_are_normalised_and_fixed_objects_keep_observed_pose() {
        let cfg = ModelConfig::tiny();
        let ex = synthetic_example(2, 4);
        let ts = prepare_example(&ex, &cfg).unwrap();
        assert_eq!(ts.moved, vec![true, false]);
        assert_eq!(ts.target[1], ts.scene.observed_poses[1]);
        let world = ts.scene.normalizer.to_world(&ts.target[0]);
        assert!((world.translation() - ex.objects[0].target_center.coords).norm() < 1e-5);
    }
}
