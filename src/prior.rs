//! Unguided samples of the learned prior: every object moved, no goal, no checks
//! (`rearrange sample`, the prior evaluation suite).
//!
//! A sample is the network's clean estimate after the last step. [`PriorPreset::default`]
//! is `rearrange sample`'s setting: DDIM-16 at quadratic spacing (so the last level is
//! `t = 1`, not `T / 16`), self-recurrence `k = 48` on the steps at or below `t / T = 0.25`
//! (each step re-noised and repeated, a corrector at each level), fresh noise every step
//! (`η = 1`), and the sample taken as the mean of the last step's `k` clean estimates; the
//! rotation comes from the footprint-frame model and the translation from the wall-aware
//! model ([`crate::diffusion::ExpertMix`]). Its measured validity is in docs/results.md.

use crate::sampler::{SamplerConfig, SamplerKind, Spacing};
use crate::diffusion::PosePart;
use crate::plan::{BoundScene, LoadedModels, ObjectOutcome, PlanError, PlannerConfig, PoseExpert};
use crate::scene::Scene;
use std::path::PathBuf;

/// Default weights of unguided sampling: the wall-aware, label-reading DDPM model; the
/// translation half of the mix with [`DEFAULT_PRIOR_EXPERT`] (models/README.md,
/// `pose-ddpm-walls`).
pub const DEFAULT_PRIOR_MODEL: &str = "models/pose-ddpm-walls/model.bpk";
/// Expert of unguided sampling: the footprint-frame model (models/README.md,
/// `pose-ddpm-footprint`), which leaves far fewer objects tilted off their faces, predicts the
/// rotation ([`PRIOR_EXPERT_PART`]) at every level ([`PRIOR_EXPERT_BELOW`]).
pub const DEFAULT_PRIOR_EXPERT: &str = "models/pose-ddpm-footprint/model.bpk";
/// Part of the pose [`DEFAULT_PRIOR_EXPERT`] predicts: the rotation.
pub const PRIOR_EXPERT_PART: PosePart = PosePart::Rotation;
/// Highest unit level at which [`DEFAULT_PRIOR_EXPERT`] predicts: 1, every level.
pub const PRIOR_EXPERT_BELOW: f64 = 1.0;
/// Step spacing of unguided samples: quadratic, so the last level is `t = 1` and a raw
/// sample, the clean estimate there, is nearly noise-free.
pub const PRIOR_SPACING: Spacing = Spacing::Quadratic;
/// Self-recurrence `k` of unguided samples ([`crate::sampler`] module docs): 48
/// repeats of each step at or below [`PRIOR_RECURRENCE_MAX_LEVEL`]. It costs `k` network
/// calls per repeated step, so it is for sampling the prior, not for guided plans.
pub const PRIOR_RECURRENCE: usize = 48;
/// Highest unit noise level (t / T) whose steps unguided samples repeat: 0.25. With
/// [`PRIOR_RECURRENCE`] the 16 quadratic steps make 392 network calls.
pub const PRIOR_RECURRENCE_MAX_LEVEL: f64 = 0.25;
/// DDIM η of unguided samples: 1, fresh noise at every step. Flow samplers ignore it.
pub const PRIOR_ETA: f64 = 1.0;
/// Whether an unguided sample is the mean of the last step's `k` clean estimates rather
/// than the last one: yes, since at the last level the repeats wander about the estimate.
pub const PRIOR_LAST_STEP_MEAN: bool = true;

/// How unguided samples are drawn: spacing, self-recurrence and the models.
#[derive(Clone, Debug, PartialEq)]
pub struct PriorPreset {
    /// Spacing of the DDIM / flow steps.
    pub spacing: Spacing,
    /// Self-recurrence `k` per repeated step (1: none).
    pub recurrence: usize,
    /// Highest unit level whose steps are repeated.
    pub recurrence_max_level: f64,
    /// DDIM η in [0, 1].
    pub eta: f64,
    /// Whether the sample is the mean of the last step's clean estimates.
    pub last_step_mean: bool,
    /// Main model (with an expert, it predicts what the expert leaves).
    pub model: PathBuf,
    /// A second model predicting part of the pose.
    pub expert: Option<PoseExpert>,
}

impl Default for PriorPreset {
    /// `rearrange sample`'s setting (module docs).
    fn default() -> Self {
        PriorPreset {
            spacing: PRIOR_SPACING,
            recurrence: PRIOR_RECURRENCE,
            recurrence_max_level: PRIOR_RECURRENCE_MAX_LEVEL,
            eta: PRIOR_ETA,
            last_step_mean: PRIOR_LAST_STEP_MEAN,
            model: PathBuf::from(DEFAULT_PRIOR_MODEL),
            expert: Some(PoseExpert { model: PathBuf::from(DEFAULT_PRIOR_EXPERT), below: PRIOR_EXPERT_BELOW, part: PRIOR_EXPERT_PART }),
        }
    }
}

impl PriorPreset {
    /// One deterministic pass per step: no self-recurrence, η = 0, the last estimate, the
    /// default spacing and models.
    pub fn plain() -> PriorPreset {
        PriorPreset { recurrence: 1, recurrence_max_level: 1.0, eta: 0.0, last_step_mean: false, ..PriorPreset::default() }
    }

    /// Sets `sampler`'s spacing and self-recurrence to this preset's.
    pub fn apply_to(&self, sampler: &mut SamplerConfig) {
        sampler.spacing = self.spacing;
        sampler.recurrence = self.recurrence;
        sampler.recurrence_max_level = self.recurrence_max_level;
        sampler.eta = self.eta;
        sampler.last_step_mean = self.last_step_mean;
    }

    /// The sampling configuration of this preset: `samples` samples of sampler `kind` at
    /// `steps` steps, seeded by `seed`, unguided.
    pub fn config(&self, kind: SamplerKind, steps: usize, samples: usize, seed: u64) -> PlannerConfig {
        let mut sampler = SamplerConfig { kind, steps, ..SamplerConfig::default() };
        self.apply_to(&mut sampler);
        PlannerConfig { model: self.model.clone(), expert: self.expert.clone(), samples, seed, sampler, guidance: crate::plan::GuidanceMode::None, ..PlannerConfig::default() }
    }
}

/// The prior's network (and expert) loaded once, for unguided samples of any scene.
pub struct PriorSampler {
    config: PlannerConfig,
    models: LoadedModels,
}

impl PriorSampler {
    /// Loads the weights of `config` (its guidance settings play no part).
    pub fn load(config: &PlannerConfig) -> Result<PriorSampler, PlanError> {
        Ok(PriorSampler { config: config.clone(), models: LoadedModels::load(config, false)? })
    }

    /// The configuration the sampler was loaded with.
    pub fn config(&self) -> &PlannerConfig {
        &self.config
    }

    /// Draws `samples` unguided samples with every object of `scene` moved: per sample, one
    /// outcome per object in scene order.
    pub fn sample(&self, scene: &Scene) -> Result<Vec<Vec<ObjectOutcome>>, PlanError> {
        let labels = scene.object_labels();
        let bound = BoundScene::new(scene, &labels, &self.models, self.config.seed, false)?;
        let (x0, _) = bound.draw(&self.config, self.config.seed, None)?;
        Ok((0..self.config.samples)
            .map(|c| bound.transforms(&x0, c).iter().enumerate().map(|(i, t)| ObjectOutcome::new(bound.segment_ids[i], &bound.labels[i], true, t, &bound.prepared.centroids[i])).collect())
            .collect())
    }
}

/// Unguided samples of `scene` with a sampler loaded for this one call; to sample many
/// scenes, load a [`PriorSampler`] once.
pub fn sample_prior(scene: &Scene, config: &PlannerConfig) -> Result<Vec<Vec<ObjectOutcome>>, PlanError> {
    PriorSampler::load(config)?.sample(scene)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_preset_is_rearrange_samples_setting_and_plain_is_one_pass() {
        let p = PriorPreset::default();
        assert_eq!((p.recurrence, p.eta, p.last_step_mean, p.spacing), (PRIOR_RECURRENCE, PRIOR_ETA, true, Spacing::Quadratic));
        assert_eq!(p.expert.as_ref().map(|e| e.part), Some(PosePart::Rotation));
        let c = PriorPreset::plain().config(SamplerKind::Ddim, 8, 4, 3);
        assert_eq!((c.sampler.recurrence, c.sampler.eta, c.sampler.last_step_mean, c.sampler.steps, c.samples, c.seed), (1, 0.0, false, 8, 4, 3));
        assert_eq!(c.guidance, crate::plan::GuidanceMode::None);
    }

    #[test]
    fn samples_move_every_object_and_repeat_for_a_seed() {
        let cfg = crate::model::ModelConfig { train_steps: 6, ..crate::model::ModelConfig::tiny() };
        let (_dir, path) = crate::model::io::tiny_model_file(&cfg, 3);
        let (scene, _) = crate::sim::generate_scene(13, 3).unwrap();
        let config = PlannerConfig { model: path, expert: None, ..PriorPreset::plain().config(SamplerKind::Ddim, 3, 2, 5) };
        let sampler = PriorSampler::load(&config).unwrap();
        let a = sampler.sample(&scene).unwrap();
        assert_eq!(a.len(), 2);
        assert!(a.iter().all(|s| s.len() == scene.objects().count() && s.iter().all(|o| o.moved)));
        assert_eq!(a, sample_prior(&scene, &config).unwrap());
    }
}
