//! The pose network loaded once ([`LoadedModels`]) and bound to one perceived scene
//! ([`BoundScene`]): the collision proxies and shelf model the checks judge by, the network's
//! inputs, and a sampler entry that draws candidates.

use super::{PlanError, PlannerConfig, PoseExpert};
use crate::sampler::{sample, Hold, SampleOptions, Trace};
use crate::diffusion::{Denoiser, ExpertMix};
use crate::geometry::pose::observed_to_target;
use crate::geometry::Point;
use crate::guidance::{Guidance, GuidanceLoss};
use crate::model::{load_model_on, ModelConfig, ModelError, PoseModel, PreparedScene, SceneDenoiser};
use crate::physics::SceneModel;
use crate::scene::{Scene, Segment};
use burn::tensor::Device;
use nalgebra::Matrix4;
use std::path::Path;

/// One set of weights, loaded on the plain CPU device (unguided sampling) and, when guided
/// sampling may need it, on the autodiff device (guidance gradients flow through the network).
struct DeviceModels {
    config: ModelConfig,
    plain: PoseModel,
    autodiff: Option<PoseModel>,
}

impl DeviceModels {
    fn load(path: &Path, guided: bool) -> Result<DeviceModels, ModelError> {
        let (plain, config) = load_model_on(path, &Device::flex())?;
        let autodiff = if guided { Some(load_model_on(path, &Device::flex().autodiff())?.0) } else { None };
        Ok(DeviceModels { config, plain, autodiff })
    }

    /// The copy on the device guided (autodiff) or unguided sampling runs on.
    fn on(&self, guided: bool) -> Result<&PoseModel, PlanError> {
        match (guided, &self.autodiff) {
            (false, _) => Ok(&self.plain),
            (true, Some(m)) => Ok(m),
            (true, None) => Err(PlanError::Config("guided sampling needs a planner loaded with guidance".into())),
        }
    }
}

/// The planner's network and its optional expert, read from disk once.
pub struct LoadedModels {
    main: DeviceModels,
    expert: Option<(DeviceModels, PoseExpert)>,
}

impl LoadedModels {
    /// Loads `config.model` (and `config.expert`), on the autodiff device too when `guided`,
    /// and checks that the configuration draws samples and that the sampler fits the model's
    /// objective.
    pub fn load(config: &PlannerConfig, guided: bool) -> Result<LoadedModels, PlanError> {
        if config.samples == 0 {
            return Err(PlanError::Config("the number of samples must be at least 1".into()));
        }
        let main = DeviceModels::load(&config.model, guided)?;
        if main.config.objective != config.sampler.kind.objective() {
            return Err(PlanError::Config(format!(
                "sampler {:?} needs a {:?} model but {} was trained with {:?}",
                config.sampler.kind,
                config.sampler.kind.objective(),
                config.model.display(),
                main.config.objective
            )));
        }
        let expert = match &config.expert {
            Some(e) => Some((DeviceModels::load(&e.model, guided)?, e.clone())),
            None => None,
        };
        Ok(LoadedModels { main, expert })
    }

    /// The main model's configuration.
    pub fn config(&self) -> &ModelConfig {
        &self.main.config
    }
}

/// A scene made ready for sampling: proxies, shelf model, the network bound to the scene.
pub struct BoundScene {
    /// Object segments in scene order (the pose order of the sampler).
    pub labels: Vec<String>,
    /// Segment id per object.
    pub segment_ids: Vec<u32>,
    /// Which objects the sampler moves.
    pub moved: Vec<bool>,
    /// Proxies and shelf model for the checks.
    pub scene_model: SceneModel,
    /// Per object, the proxy points (centred on the observed centroid) the losses use.
    pub local_points: Vec<Vec<Point>>,
    /// Network inputs, normaliser and observed centroids.
    pub prepared: PreparedScene,
    /// The model bound to the scene.
    pub denoiser: SceneDenoiser,
    /// The expert bound to the scene, with its settings.
    pub expert: Option<(SceneDenoiser, PoseExpert)>,
    /// Device the model runs on (autodiff when guided).
    pub device: Device,
}

impl BoundScene {
    /// Perceives `scene` (proxies and shelf model, moving `moved_labels`) and binds the
    /// loaded network to it, on the autodiff device when `guided`.
    pub fn new(scene: &Scene, moved_labels: &[String], models: &LoadedModels, seed: u64, guided: bool) -> Result<BoundScene, PlanError> {
        scene.validate()?;
        let objects: Vec<&Segment> = scene.objects().collect();
        let labels: Vec<String> = objects.iter().map(|s| s.label.clone()).collect();
        let moved: Vec<bool> = labels.iter().map(|l| moved_labels.contains(l)).collect();
        let segment_ids: Vec<u32> = objects.iter().map(|s| s.id).collect();
        let moved_ids: Vec<u32> = segment_ids.iter().zip(&moved).filter(|(_, m)| **m).map(|(id, _)| *id).collect();
        let scene_model = SceneModel::build(scene, &moved_ids)?;
        let local_points: Vec<Vec<Point>> = scene_model.objects.iter().map(|p| p.proxy_points()).collect();
        let device = if guided { Device::flex().autodiff() } else { Device::flex() };
        let main = &models.main;
        let prepared = network_scene(scene, &scene_model, &main.config, seed)?;
        let denoiser = SceneDenoiser::new(main.on(guided)?, &main.config, &prepared, &moved)?;
        let expert = match &models.expert {
            Some((m, expert)) => {
                let expert_scene = network_scene(scene, &scene_model, &m.config, seed)?;
                Some((SceneDenoiser::new(m.on(guided)?, &m.config, &expert_scene, &moved)?, expert.clone()))
            }
            None => None,
        };
        let bound = BoundScene { labels, segment_ids, moved, scene_model, local_points, prepared, denoiser, expert, device };
        bound.sampling_denoiser()?;
        Ok(bound)
    }

    /// What the sampler calls: the model, or the model mixed with its expert.
    fn sampling_denoiser(&self) -> Result<Box<dyn Denoiser + '_>, PlanError> {
        Ok(match &self.expert {
            Some((bound, expert)) => Box::new(
                ExpertMix::new(&self.denoiser, bound, expert.below)
                    .map_err(|e| PlanError::Config(format!("expert model {}: {e}", expert.model.display())))?
                    .with_part(expert.part),
            ),
            None => Box::new(&self.denoiser),
        })
    }

    /// Draws `config.samples` candidates (clean normalised poses `[B·N·9]`) with the sampler
    /// seeded by `seed` (a retry round's [`super::round_seed`]), guided by `loss` when given.
    pub fn draw(&self, config: &PlannerConfig, seed: u64, loss: Option<&dyn GuidanceLoss>) -> Result<(Vec<f32>, Option<Trace>), PlanError> {
        let b = config.samples;
        let n = self.labels.len();
        let hold = Hold::new(&self.moved, &self.prepared.observed_poses, b, &self.device).map_err(|e| PlanError::Sampler(e.to_string()))?;
        let mut sampler = config.sampler.clone();
        sampler.seed = seed;
        let options = SampleOptions {
            hold: Some(&hold),
            guidance: loss.map(|loss| Guidance { config: &config.guidance_config, loss }),
            trace: config.trace,
        };
        let denoiser = self.sampling_denoiser()?;
        let out = sample(denoiser.as_ref(), &sampler, [b, n, 9], &self.device, options).map_err(|e| PlanError::Sampler(e.to_string()))?;
        let x0: Vec<f32> = out.x0.try_into_vec_as::<f32>().map_err(|e| PlanError::Sampler(format!("{e:?}")))?;
        Ok((x0, out.trace))
    }

    /// Transforms (docs/architecture.md contract) of candidate `c` of `x0`, one per object in
    /// scene order; fixed objects get the identity.
    pub fn transforms(&self, x0: &[f32], c: usize) -> Vec<Matrix4<f32>> {
        let n = self.labels.len();
        (0..n)
            .map(|i| {
                if !self.moved[i] {
                    return Matrix4::identity();
                }
                let mut v = [0f32; 9];
                v.copy_from_slice(&x0[(c * n + i) * 9..(c * n + i + 1) * 9]);
                let pose = self.prepared.normalizer.to_world(&v);
                observed_to_target(&self.prepared.centroids[i], &pose.rotation(), &Point::from(pose.translation()))
            })
            .collect()
    }

    /// The moved objects' transforms of every candidate of `x0` (`samples` of them), in
    /// [`SceneModel::moved`] order: what projection and the checks take.
    pub fn moved_transforms(&self, x0: &[f32], samples: usize) -> Vec<Vec<Matrix4<f32>>> {
        (0..samples)
            .map(|c| {
                let all = self.transforms(x0, c);
                self.scene_model.moved.iter().map(|&i| all[i]).collect()
            })
            .collect()
    }
}

/// The pose network's inputs for `scene`, given what the checks will judge by: the perceived
/// shelf's boards and, for a model that reads them ([`InputFeatures::completed_extents`](crate::model::InputFeatures::completed_extents)), the
/// proxies' completed shapes, relative to each cloud's centroid, and the segments' labels.
pub fn network_scene(scene: &Scene, scene_model: &SceneModel, config: &ModelConfig, seed: u64) -> Result<PreparedScene, ModelError> {
    let objects: Vec<&Segment> = scene.objects().collect();
    let clouds: Vec<&[Point]> = objects.iter().map(|s| s.points.as_slice()).collect();
    let completed: Vec<Vec<Point>> = if config.inputs.completed_extents {
        scene_model.objects.iter().zip(&objects).map(|(proxy, seg)| proxy.proxy_points_relative_to(&seg.centroid())).collect()
    } else {
        Vec::new()
    };
    let completed: Vec<&[Point]> = completed.iter().map(|c| c.as_slice()).collect();
    let labels: Vec<&str> = objects.iter().map(|s| s.label.as_str()).collect();
    PreparedScene::with_perception(&scene.env_points(), &clouds, config, seed, &scene_model.env.board_tops(), &completed)?.with_labels(&labels, config)
}
