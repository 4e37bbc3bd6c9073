//! [`PlannerConfig`]: everything that decides a plan besides the scene and the goal, with the
//! shipped defaults.

use crate::sampler::{SamplerConfig, SamplerKind, Spacing};
use crate::diffusion::{Objective, PosePart};
use crate::guidance::GuidanceConfig;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Further rounds of `samples` candidates drawn when no candidate of the earlier rounds is
/// feasible (passes the checks, meets the goal and settles): two deliver 2-4 points more
/// plans than one at the same precision (docs/results.md).
pub const DEFAULT_RETRY_ROUNDS: usize = 2;

/// Default sampler steps of a plan: DDIM-16, the fewest steps at which guided plans keep the
/// joint success of longer schedules (docs/results.md, sampler comparison).
pub const DEFAULT_PLAN_STEPS: usize = 16;
/// Step spacing of guided plans: uniform. Guidance shapes the layout at high noise, and
/// quadratic spacing, which takes fewer steps there, lowers joint success (docs/results.md).
pub const PLAN_SPACING: Spacing = Spacing::Uniform;
/// Default number of candidates sampled per plan.
pub const DEFAULT_SAMPLES: usize = 32;
/// Most candidates the settle search simulates per round before giving up.
pub const SETTLE_TRIES: usize = 8;
/// Default weights of planning: the DDPM pose model that reads completed shapes and pair
/// gaps, trained with the overlap and support losses (models/README.md, `pose-ddpm-prior`).
pub const DEFAULT_MODEL: &str = "models/pose-ddpm-prior/model.bpk";

/// Sampler seed of round `round` of a plan with seed `seed`: the plan's own seed first, then
/// seeds a golden-ratio stride apart (so rounds of nearby plan seeds do not coincide).
pub fn round_seed(seed: u64, round: usize) -> u64 {
    seed.wrapping_add((round as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15))
}

/// Default sampler for a model objective: DDIM for DDPM models, Euler for flow models.
pub fn default_sampler_for(objective: Objective) -> SamplerKind {
    match objective {
        Objective::Ddpm => SamplerKind::Ddim,
        Objective::Flow => SamplerKind::FlowEuler,
    }
}

/// Which loss steers sampling.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GuidanceMode {
    /// Hard-coded relational losses (default).
    Relational,
    /// Unguided sampling; the goal only ranks candidates.
    None,
    /// `1 - cos(ψ(poses), SBERT(goal))` with the learned map ψ ([`crate::textmap`]); candidates
    /// are ranked by that loss and physics, not by the relational predicates. `feasible`
    /// keeps its meaning (checks passed *and* the rule-parsed relations met on the proxies), so
    /// an sbert plan whose chosen candidate misses a relation is reported infeasible.
    Sbert,
}

/// Everything that decides a plan besides the scene and the goal.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PlannerConfig {
    /// Model weights (`.bpk`, with its `.json` config beside it).
    pub model: PathBuf,
    /// Candidates sampled.
    pub samples: usize,
    /// Sampler kind, steps, eta, seed.
    pub sampler: SamplerConfig,
    /// Which loss guides.
    pub guidance: GuidanceMode,
    /// Universal Guidance settings.
    pub guidance_config: GuidanceConfig,
    /// Labels to move; `None` = the objects the goal names.
    pub move_labels: Option<Vec<String>>,
    /// How many ranked plans to return (the best plus `top_k - 1` alternatives).
    pub top_k: usize,
    /// Confirm the chosen plan with a rapier3d settle (default on: it raises the share of
    /// feasible claims that are truly valid for a few per cent of latency, docs/results.md).
    pub settle: bool,
    /// Seed of every random choice.
    pub seed: u64,
    /// Further rounds of `samples` candidates drawn while none is feasible.
    #[serde(default = "default_retry_rounds")]
    pub retry_rounds: usize,
    /// Keep the sampler's per-step trace (for visualisation).
    pub trace: bool,
    /// Folder of the learned map ψ for [`GuidanceMode::Sbert`].
    #[serde(default = "default_textmap_dir")]
    pub textmap: PathBuf,
    /// Folder of the sentence encoder for [`GuidanceMode::Sbert`] and for grounding phrases
    /// the rule parser does not know.
    #[serde(default = "default_sentence_encoder_dir")]
    pub sentence_encoder: PathBuf,
    /// A second model that predicts part of the pose on some noise levels
    /// ([`crate::diffusion::ExpertMix`]); `None` samples `model` alone.
    #[serde(default)]
    pub expert: Option<PoseExpert>,
    /// What is known of the input's frame (gravity, camera pose); the shelf frame is estimated
    /// from the points where it is silent ([`crate::perception::frame`]).
    #[serde(default)]
    pub frame: crate::perception::FrameHint,
}

/// A second model that predicts `part` of the pose at the unit levels `t / T` up to `below`
/// ([`crate::diffusion::ExpertMix`]); the main model predicts the rest.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct PoseExpert {
    /// Weights (`.bpk`, with its `.json` beside it); same objective and T as the main model.
    pub model: PathBuf,
    /// Highest unit level the expert predicts at.
    pub below: f64,
    /// Which part of the pose it predicts there (the main model predicts the rest).
    #[serde(default)]
    pub part: PosePart,
}

fn default_retry_rounds() -> usize {
    DEFAULT_RETRY_ROUNDS
}

fn default_textmap_dir() -> PathBuf {
    PathBuf::from(crate::textmap::DEFAULT_TEXTMAP_DIR)
}

fn default_sentence_encoder_dir() -> PathBuf {
    PathBuf::from(crate::model::sentence::DEFAULT_MINILM_DIR)
}

impl Default for PlannerConfig {
    fn default() -> Self {
        PlannerConfig {
            model: PathBuf::from(DEFAULT_MODEL),
            samples: DEFAULT_SAMPLES,
            sampler: SamplerConfig { steps: DEFAULT_PLAN_STEPS, spacing: PLAN_SPACING, ..SamplerConfig::default() },
            guidance: GuidanceMode::Relational,
            guidance_config: GuidanceConfig::default(),
            move_labels: None,
            top_k: 1,
            settle: true,
            seed: 0,
            retry_rounds: DEFAULT_RETRY_ROUNDS,
            trace: false,
            textmap: default_textmap_dir(),
            sentence_encoder: default_sentence_encoder_dir(),
            expert: None,
            frame: crate::perception::FrameHint::default(),
        }
    }
}

impl PlannerConfig {
    /// Whether sampling is steered at all (a goal without relations is sampled unguided).
    pub fn guides(&self) -> bool {
        self.guidance != GuidanceMode::None
    }
}

/// Per-plan settings that leave the loaded weights as they are: what a server's request may
/// change ([`super::Planner::plan_with`]). Absent fields keep the planner's configuration.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanOptions {
    /// [`PlannerConfig::seed`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// [`PlannerConfig::samples`] (at least 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub samples: Option<usize>,
    /// [`PlannerConfig::top_k`] (at least 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub top: Option<usize>,
    /// [`PlannerConfig::retry_rounds`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub retries: Option<usize>,
    /// [`PlannerConfig::settle`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub settle: Option<bool>,
    /// [`PlannerConfig::move_labels`].
    #[serde(default, rename = "move", skip_serializing_if = "Option::is_none")]
    pub move_labels: Option<Vec<String>>,
    /// [`crate::perception::FrameHint::up`]: the up direction in the scene's frame.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub up: Option<[f32; 3]>,
    /// [`crate::perception::FrameHint::camera_to_world`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera_to_world: Option<[[f32; 4]; 4]>,
}

impl PlanOptions {
    /// `config` with these options applied; zero samples or plans are refused.
    pub fn apply(&self, config: &PlannerConfig) -> Result<PlannerConfig, String> {
        let mut c = config.clone();
        if let Some(seed) = self.seed {
            c.seed = seed;
        }
        if let Some(samples) = self.samples {
            if samples == 0 {
                return Err("the number of samples must be at least 1".into());
            }
            c.samples = samples;
        }
        if let Some(top) = self.top {
            if top == 0 {
                return Err("the number of plans to report must be at least 1".into());
            }
            c.top_k = top;
        }
        if let Some(retries) = self.retries {
            c.retry_rounds = retries;
        }
        if let Some(settle) = self.settle {
            c.settle = settle;
        }
        if let Some(labels) = &self.move_labels {
            c.move_labels = Some(labels.clone());
        }
        if let Some(up) = self.up {
            c.frame.up = Some(up);
        }
        if let Some(m) = self.camera_to_world {
            c.frame.camera_to_world = Some(m);
        }
        Ok(c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_seeds_start_at_the_plan_seed_and_differ_between_rounds() {
        assert_eq!(round_seed(7, 0), 7);
        let seeds: Vec<u64> = (0..4).map(|r| round_seed(7, r)).collect();
        for (i, a) in seeds.iter().enumerate() {
            assert!(seeds[i + 1..].iter().all(|b| b != a), "{seeds:?}");
        }
        assert_ne!(round_seed(7, 1), round_seed(8, 1));
    }
}
