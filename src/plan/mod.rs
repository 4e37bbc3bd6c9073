//! The planning pipeline: scene + goal → ranked, physically checked transforms.
//!
//! `plan` composes the other modules and owns no math of its own: parse the goal
//! (`language`), build collision proxies and the shelf model (`physics`), encode the scene
//! once and sample guided candidates (`model`, `diffusion`, `guidance` with the
//! `relations` loss), check every candidate (`physics`), judge the goal on the checked
//! geometry (`relations`), rank, and describe the result (`output`).

pub mod output;

pub use output::{CandidateCounts, ChecksOutcome, ObjectOutcome, PlanOutput, RelationOutcome, PLAN_VERSION};

use crate::diffusion::{Denoiser, ExpertMix, PosePart};
use crate::diffusion::sampler::{sample, Hold, SampleOptions, SamplerConfig, SamplerKind, Spacing, Trace};
use crate::geometry::pose::observed_to_target;
use crate::geometry::Point;
use crate::guidance::{Guidance, GuidanceConfig, GuidanceLoss};
use crate::language::{self, Goal, LanguageError};
use crate::language::grounding::GroundedGoal;
use crate::model::sentence::{SentenceEncoder, SentenceError};
use crate::model::{load_model_on, ModelConfig, ModelError, PreparedScene, SceneDenoiser};
use crate::textmap::{load_text_map, TextGoalLoss};
use crate::physics::{check_candidates, rest_on_support, settle, CheckReport, PhysicsError, Projection, SceneModel};
use crate::relations::{self, ObjectGeometry, RelationError, RelationalLoss};
use crate::scene::{Scene, SceneError};
use burn::tensor::{Device, Tensor};
use nalgebra::Matrix4;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;
use thiserror::Error;

/// Further rounds of `samples` candidates drawn when no candidate of the earlier rounds is
/// feasible (passes the checks, meets the goal and settles). Two deliver 2-4 points more
/// plans than one at the same precision (docs/results.md, sessions 13 and 14).
pub const DEFAULT_RETRY_ROUNDS: usize = 2;

/// Sampler seed of round `round` of a plan with seed `seed`: the plan's own seed first, then
/// seeds a golden-ratio stride apart (so rounds of nearby plan seeds do not coincide).
pub fn round_seed(seed: u64, round: usize) -> u64 {
    seed.wrapping_add((round as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15))
}

/// Adds `ms` to the timing entry `key` (stages run once per round).
fn add_ms(timing: &mut BTreeMap<String, f64>, key: &str, ms: f64) {
    *timing.entry(key.to_string()).or_insert(0.0) += ms;
}

/// Default sampler steps of a plan: DDIM-16 on the shipped DDPM model planned 70% of 20
/// held-out goals jointly right at p50 0.6 s, against 80% at 3.6 s for full-T DDPM
/// (`rearrange eval --suite samplers --scenes 20`, docs/results.md).
pub const DEFAULT_PLAN_STEPS: usize = 16;
/// Step spacing of guided plans: uniform. Quadratic spacing, with its fewer steps at high
/// noise where guidance shapes the layout, lowered joint success on 200 held-out scenes from
/// 82.0% to 76.0% (`models/pose-ddpm`, planner seed 0, docs/results.md, session 7).
pub const PLAN_SPACING: Spacing = Spacing::Uniform;
/// Step spacing of unguided samples (`rearrange sample`): quadratic. A raw sample is the
/// network's clean estimate at the last level, and that level is t = 1 instead of T/S: the
/// median support gap of DDIM-16 samples fell from 31.3 to 14.5 mm (`models/pose-ddpm`,
/// 60 held-out scenes, docs/results.md, session 7).
pub const PRIOR_SPACING: Spacing = Spacing::Quadratic;
/// Self-recurrence `k` of unguided samples (`rearrange sample`, the prior suite's `-kK` rows;
/// `diffusion::sampler` module docs): 12. Every step is re-noised and repeated `k` times, a
/// corrector at each level. On 40 held-out scenes (`examples/prior_failures.rs`,
/// `models/pose-ddpm-prior`, DDIM-16, quadratic spacing) raw samples were valid 1.3% / 7.5% /
/// 10.2% / 10.2% of the time at k = 1 / 8 / 12 / 16, and support gaps shrank from p10 −60 /
/// p90 +66 mm at k = 1 to −8 / +9 mm at k = 12 (docs/results.md, session 9). It costs `k` network calls per step, so
/// it is for sampling the prior, not for plans: guided planning with k = 4 lowered goal
/// success from 98.5% to 95.5% and precision from 96.1% to 92.4% (200 scenes, seed 0).
/// Session 16 raised it from 12 to 24, with [`PRIOR_ETA`]: on 100 held-out scenes
/// (session 15's prior) k = 12 / 24 / 48 gave 22.2% / 26.8% / 27.2% valid at η = 0, and
/// k = 12 / 24 gave 24.3% / 29.8% at η = 1 (docs/results.md, session 16). Session 17 raised
/// it to 48 on the steps at or below [`PRIOR_RECURRENCE_MAX_LEVEL`] only, at about the
/// network calls of k = 24 everywhere.
pub const PRIOR_RECURRENCE: usize = 48;
/// Highest unit noise level (t / T) whose steps unguided prior samples repeat
/// (`diffusion::sampler::SamplerConfig::recurrence_max_level`): 0.25. With [`PRIOR_RECURRENCE`]
/// = 48 the 16 quadratic steps make 392 network calls (k = 24 everywhere: 384), and valid raw
/// samples rose from 36.6% to 40.0% on the 200 held-out scenes (k = 48 everywhere, 768 calls:
/// 40.8%; docs/results.md, session 17).
pub const PRIOR_RECURRENCE_MAX_LEVEL: f64 = 0.25;
/// DDIM η of unguided prior samples (`rearrange sample`, the prior suite's `-kK` rows): 1,
/// fresh noise at every step (`diffusion::sampler` module docs), which with self-recurrence
/// lifted valid raw samples from 26.8% to 29.8% at k = 24 (100 held-out scenes, session 16).
/// Flow samplers have no η and ignore it.
pub const PRIOR_ETA: f64 = 1.0;
/// Whether an unguided prior sample is the mean of the last step's `k` clean estimates
/// (`diffusion::sampler::SamplerConfig::last_step_mean`) rather than the last one: yes. At the
/// last level the repeats wander about the network's estimate, and their mean lifted valid raw
/// samples from 31.7% to 39.8% on 50 held-out scenes (session 15's prior, DDIM-16, quadratic,
/// k = 24, η = 1; board sinking > 5 mm from 331 to 141 objects; docs/results.md, session 17).
pub const PRIOR_LAST_STEP_MEAN: bool = true;
/// Default number of candidates sampled per plan.
pub const DEFAULT_SAMPLES: usize = 32;
/// Most candidates `--settle` simulates before giving up.
pub const SETTLE_TRIES: usize = 8;
/// Default weights of planning: the DDPM model trained on the simulator's board tops that
/// reads completed shapes and pair gaps, trained with the overlap and support losses
/// (models/README.md, session 15). As the planner's network it delivers truly valid plans for
/// 86% of held-out goals against 77% for session 3's `models/pose-ddpm` (removed in session
/// 20), at the same precision (docs/results.md, session 15).
pub const DEFAULT_MODEL: &str = "models/pose-ddpm-prior/model.bpk";
/// Default weights of unguided sampling (`rearrange sample`, the prior suite): since session
/// 22 a model that also reads each object's gaps to the shelf's walls
/// (`ModelConfig::wall_features`), fine-tuned from session 20's `pose-ddpm-prior-long` (the
/// planner's network trained on to 140 minutes). It is the translation half of the mix with
/// [`DEFAULT_PRIOR_EXPERT`]; the valid fractions of each default are in models/README.md
/// (sessions 20, 22 and 24; session 24 fine-tuned it with the segment labels,
/// `ModelConfig::labels`). From session 15 to 19 it was the planner's network itself; a separate
/// name because the two roles are measured apart.
pub const DEFAULT_PRIOR_MODEL: &str = "models/pose-ddpm-walls/model.bpk";
/// Expert of unguided sampling (`rearrange sample`, [`PoseExpert`]): the footprint-frame model
/// (`ModelConfig::footprint_frames`, models/README.md, session 19) predicts the rotation
/// ([`PRIOR_EXPERT_PART`]) at every level ([`PRIOR_EXPERT_BELOW`]), and
/// [`DEFAULT_PRIOR_MODEL`] the translation. Alone, a footprint model leaves 2.1% of the objects
/// tilted more than 5° against 8.7% but sinks more of them; the mix takes each network's
/// better half: 52.9% of raw samples valid on 200 held-out scenes against 40.0%
/// (docs/results.md, session 19). Session 22 trained those weights on for 75 minutes, and
/// session 23 for 55 more with the segment labels (`ModelConfig::labels`), session 24 for 55
/// more with the tilt loss too (models/README.md).
pub const DEFAULT_PRIOR_EXPERT: &str = "models/pose-ddpm-footprint/model.bpk";
/// Part of the pose [`DEFAULT_PRIOR_EXPERT`] predicts: the rotation.
pub const PRIOR_EXPERT_PART: PosePart = PosePart::Rotation;
/// Highest unit level at which [`DEFAULT_PRIOR_EXPERT`] predicts: 1, every level. On 50
/// held-out scenes the translation from [`DEFAULT_PRIOR_MODEL`] below t / T = 0.15 only
/// gave the same valid fraction as at every level (51.7% against 51.6%), and the whole pose
/// from it below 0.15 gave 42.9% (docs/results.md, session 19).
pub const PRIOR_EXPERT_BELOW: f64 = 1.0;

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
pub struct PlanConfig {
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
    /// Confirm the chosen plan with a rapier3d settle (default on: on 100 held-out scenes it
    /// raised the share of emitted-feasible plans that are truly valid from 71% to 82% for
    /// +4% latency, docs/results.md).
    pub settle: bool,
    /// Seed of every random choice.
    pub seed: u64,
    /// Further rounds of `samples` candidates drawn while none is feasible.
    #[serde(default = "default_retry_rounds")]
    pub retry_rounds: usize,
    /// Keep the sampler's per-step trace (for visualisation).
    pub trace: bool,
    /// Folder of the learned map ψ for `--guidance sbert`.
    #[serde(default = "default_textmap_dir")]
    pub textmap: PathBuf,
    /// Folder of the sentence encoder for `--guidance sbert`.
    #[serde(default = "default_sentence_encoder_dir")]
    pub sentence_encoder: PathBuf,
    /// A second model that predicts part of the pose on some noise levels ([`ExpertMix`]);
    /// `None` samples `model` alone.
    #[serde(default)]
    pub expert: Option<PoseExpert>,
}

/// A second model that predicts `part` of the pose at the unit levels `t / T` up to `below`
/// ([`ExpertMix`]); the main model predicts the rest.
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

impl Default for PlanConfig {
    fn default() -> Self {
        PlanConfig {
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
        }
    }
}

/// Why a plan could not be made (as opposed to a plan that is infeasible).
#[derive(Debug, Error)]
pub enum PlanError {
    #[error(transparent)]
    Scene(#[from] SceneError),
    #[error("goal: {0}")]
    Goal(#[from] LanguageError),
    #[error("goal: {0}")]
    Relation(#[from] RelationError),
    #[error("model: {0}")]
    Model(#[from] ModelError),
    #[error("physics: {0}")]
    Physics(#[from] PhysicsError),
    #[error("sampler: {0}")]
    Sampler(String),
    #[error("{0}")]
    Config(String),
    /// The sentence encoder or ψ could not be loaded or used.
    #[error("sbert guidance: {0}")]
    TextGuidance(String),
}

/// A finished plan: the JSON document plus what visualisation needs.
pub struct Plan {
    /// The plan document (also written as JSON).
    pub output: PlanOutput,
    /// The parsed goal.
    pub goal: Goal,
    /// Per-step sampler record of the first round's candidates, when `PlanConfig::trace`.
    pub trace: Option<Trace>,
    /// Every candidate's transforms (after the snap), scene object order, all rounds (the
    /// first round's candidates first); for visualisation.
    pub candidates: Vec<Vec<Matrix4<f32>>>,
    /// Every candidate's check report.
    pub reports: Vec<CheckReport>,
    /// Whether each candidate satisfied every relation.
    pub goal_met: Vec<bool>,
    /// Index of the chosen candidate.
    pub chosen: usize,
    /// Pose normaliser of the scene (maps the trace's normalised poses to the world).
    pub normalizer: crate::model::PoseNormalizer,
    /// Observed centroid of each object, scene object order.
    pub centroids: Vec<Point>,
    /// Whether the sampler moved each object, scene object order.
    pub moved: Vec<bool>,
    /// Labels of the moved objects that the chosen candidate rests on a side the camera did not
    /// see ([`crate::physics::ObjectProxy::rests_on_seen_side`]); for diagnosing claims.
    pub unseen_rests: Vec<String>,
}

impl Plan {
    /// Transform (DESIGN.md contract) of object `i` at normalised 9-D pose `v` (e.g. a trace
    /// entry); the identity for a fixed object or an out-of-range index.
    pub fn pose_transform(&self, v: &[f32], i: usize) -> Matrix4<f32> {
        let (Some(true), Some(c), Ok(v)) = (self.moved.get(i).copied(), self.centroids.get(i), <[f32; 9]>::try_from(v)) else {
            return Matrix4::identity();
        };
        let pose = self.normalizer.to_world(&v);
        observed_to_target(c, &pose.rotation(), &Point::from(pose.translation()))
    }
}

/// Longest goal sentence accepted (bytes): goals are a few relations, not documents.
pub const MAX_GOAL_BYTES: usize = 4096;

/// Parses `goal` against the scene's objects.
pub fn parse_goal(scene: &Scene, goal: &str) -> Result<Goal, PlanError> {
    check_goal_length(goal)?;
    let objects = language::objects_from_scene(scene);
    Ok(language::parse(goal, &objects)?)
}

fn check_goal_length(goal: &str) -> Result<(), PlanError> {
    if goal.len() > MAX_GOAL_BYTES {
        return Err(PlanError::Config(format!("goal is {} bytes long; at most {MAX_GOAL_BYTES} are accepted", goal.len())));
    }
    Ok(())
}

/// Parses `goal` with the rules first; when they fail and the sentence encoder is in
/// `encoder_dir`, phrases they do not know are grounded by similarity
/// ([`language::grounding`]). Returns the goal and what was grounded.
pub fn parse_goal_grounded(scene: &Scene, goal: &str, encoder_dir: &std::path::Path) -> Result<GroundedGoal, PlanError> {
    match parse_goal(scene, goal) {
        Ok(g) => Ok(GroundedGoal { goal: g, resolutions: Vec::new() }),
        Err(PlanError::Goal(e)) => {
            // No encoder fetched: grounding is off and the rule parser's error stands.
            let encoder = match SentenceEncoder::load_shared(encoder_dir) {
                Ok(enc) => enc,
                Err(SentenceError::Missing(_)) => return Err(PlanError::Goal(e)),
                Err(other) => return Err(PlanError::TextGuidance(other.to_string())),
            };
            let objects = language::objects_from_scene(scene);
            // If grounding cannot help either, the rule parser's error is the clearer one
            // unless grounding found nearest candidates to show.
            match language::grounding::parse_grounded(goal, &objects, Some(encoder.as_ref())) {
                Ok(g) => Ok(g),
                Err(ge @ (LanguageError::UnresolvedObject { .. } | LanguageError::UnresolvedRelation { .. })) => Err(PlanError::Goal(ge)),
                Err(_) => Err(PlanError::Goal(e)),
            }
        }
        Err(e) => Err(e),
    }
}

/// Labels the plan moves: `--move` labels (checked against the scene) or the goal's objects.
pub fn moved_labels(scene: &Scene, goal: &Goal, requested: Option<&[String]>) -> Result<Vec<String>, PlanError> {
    let labels = scene.object_labels();
    match requested {
        Some(req) if !req.is_empty() => {
            for r in req {
                if !labels.contains(r) {
                    return Err(PlanError::Config(format!("--move {r}: no such object (scene objects: {})", labels.join(", "))));
                }
            }
            Ok(req.to_vec())
        }
        _ => {
            let mut out: Vec<String> = Vec::new();
            for rel in &goal.relations {
                for a in &rel.args {
                    if !out.contains(a) {
                        out.push(a.clone());
                    }
                }
            }
            Ok(out)
        }
    }
}

/// A scene made ready for sampling: proxies, shelf model, the model bound to the scene.
pub struct PreparedPlan {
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
    /// [`PlanConfig::expert`] bound to the scene, with its settings.
    pub expert: Option<(SceneDenoiser, PoseExpert)>,
    /// Device the model runs on (autodiff when guided).
    pub device: Device,
}

impl PreparedPlan {
    /// Loads the model and builds everything sampling needs for `scene`, moving `moved_labels`.
    pub fn new(scene: &Scene, moved_labels: &[String], config: &PlanConfig, guided: bool) -> Result<PreparedPlan, PlanError> {
        scene.validate()?;
        let objects: Vec<&crate::scene::Segment> = scene.objects().collect();
        let labels: Vec<String> = objects.iter().map(|s| s.label.clone()).collect();
        let moved: Vec<bool> = labels.iter().map(|l| moved_labels.contains(l)).collect();
        let segment_ids: Vec<u32> = objects.iter().map(|s| s.id).collect();
        let moved_ids: Vec<u32> = segment_ids.iter().zip(&moved).filter(|(_, m)| **m).map(|(id, _)| *id).collect();
        let scene_model = SceneModel::build(scene, &moved_ids)?;
        let local_points: Vec<Vec<Point>> = scene_model.objects.iter().map(|p| p.proxy_points()).collect();
        let device = if guided { Device::flex().autodiff() } else { Device::flex() };
        let (model, model_config) = load_model_on(&config.model, &device)?;
        if model_config.objective != config.sampler.kind.objective() {
            return Err(PlanError::Config(format!(
                "sampler {:?} needs a {:?} model but {} was trained with {:?}",
                config.sampler.kind,
                config.sampler.kind.objective(),
                config.model.display(),
                model_config.objective
            )));
        }
        let prepared = network_scene(scene, &scene_model, &model_config, config.seed)?;
        let denoiser = SceneDenoiser::new(&model, &model_config, &prepared, &moved)?;
        let expert = match &config.expert {
            Some(expert) => {
                let (expert_model, expert_config) = load_model_on(&expert.model, &device)?;
                let expert_scene = network_scene(scene, &scene_model, &expert_config, config.seed)?;
                Some((SceneDenoiser::new(&expert_model, &expert_config, &expert_scene, &moved)?, expert.clone()))
            }
            None => None,
        };
        let plan = PreparedPlan { labels, segment_ids, moved, scene_model, local_points, prepared, denoiser, expert, device };
        plan.sampling_denoiser()?;
        Ok(plan)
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
    /// seeded by `seed` (a retry round's [`round_seed`]), guided by `loss` when given.
    pub fn draw(&self, config: &PlanConfig, seed: u64, loss: Option<&dyn GuidanceLoss>) -> Result<(Vec<f32>, Option<Trace>), PlanError> {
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

    /// Transforms (DESIGN.md contract) of candidate `c` of `x0`, one per object in scene
    /// order; fixed objects get the identity.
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
}

/// The pose network's inputs for `scene`, given what the checks will judge by: the perceived
/// shelf's boards and, for a model that reads them ([`ModelConfig::completed_extents`]), the
/// proxies' completed shapes, relative to each cloud's centroid, and the segments' labels.
pub fn network_scene(scene: &Scene, scene_model: &SceneModel, config: &ModelConfig, seed: u64) -> Result<PreparedScene, ModelError> {
    let objects: Vec<&crate::scene::Segment> = scene.objects().collect();
    let clouds: Vec<&[Point]> = objects.iter().map(|s| s.points.as_slice()).collect();
    let completed: Vec<Vec<Point>> = if config.completed_extents {
        scene_model.objects.iter().zip(&objects).map(|(proxy, seg)| proxy.proxy_points_relative_to(&seg.centroid())).collect()
    } else {
        Vec::new()
    };
    let completed: Vec<&[Point]> = completed.iter().map(|c| c.as_slice()).collect();
    let labels: Vec<&str> = objects.iter().map(|s| s.label.as_str()).collect();
    PreparedScene::with_perception(&scene.env_points(), &clouds, config, seed, &scene_model.env.board_tops(), &completed)?.with_labels(&labels, config)
}

/// Draws unguided samples of the prior with every object moved and no checks
/// (`rearrange sample`): per sample, one transform per object in scene order.
pub fn sample_prior(scene: &Scene, config: &PlanConfig) -> Result<Vec<Vec<ObjectOutcome>>, PlanError> {
    let labels = scene.object_labels();
    let p = PreparedPlan::new(scene, &labels, config, false)?;
    let (x0, _) = p.draw(config, config.seed, None)?;
    Ok((0..config.samples)
        .map(|c| {
            p.transforms(&x0, c)
                .iter()
                .enumerate()
                .map(|(i, t)| ObjectOutcome::new(p.segment_ids[i], &p.labels[i], true, t))
                .collect()
        })
        .collect())
}

/// Plans `goal` on `scene` (see the module docs for the steps).
pub fn plan(scene: &Scene, scene_name: &str, goal_text: &str, config: &PlanConfig) -> Result<Plan, PlanError> {
    let mut timing = BTreeMap::new();
    let t_all = Instant::now();
    let lap = |t: &mut Instant| {
        let ms = t.elapsed().as_secs_f64() * 1e3;
        *t = Instant::now();
        ms
    };
    let mut t = Instant::now();
    if config.samples == 0 {
        return Err(PlanError::Config("--samples must be at least 1".into()));
    }
    scene.validate()?;
    let GroundedGoal { goal, resolutions: grounded } = parse_goal_grounded(scene, goal_text, &config.sentence_encoder)?;
    let move_labels = moved_labels(scene, &goal, config.move_labels.as_deref())?;
    let objects: Vec<&crate::scene::Segment> = scene.objects().collect();
    timing.insert("parse".to_string(), lap(&mut t));

    let guided = config.guidance != GuidanceMode::None && !goal.relations.is_empty();
    let p = PreparedPlan::new(scene, &move_labels, config, guided)?;
    let (scene_model, local_points, prepared, device, moved) = (&p.scene_model, &p.local_points, &p.prepared, &p.device, &p.moved);
    let boards = scene_model.env.boards.clone();
    timing.insert("prepare".to_string(), lap(&mut t));

    let norm = &prepared.normalizer;
    let loss = RelationalLoss::new(&goal, &p.labels, local_points, &boards, norm.center, norm.half_extent)?;
    let sbert = config.guidance == GuidanceMode::Sbert;
    let text_loss = if sbert && guided { Some(text_goal_loss(config, goal_text, prepared, device)?) } else { None };
    timing.insert("goal_embedding".to_string(), lap(&mut t));
    let guide: Option<&dyn GuidanceLoss> = match &text_loss {
        Some(l) => Some(l),
        None => guided.then_some(&loss as &dyn GuidanceLoss),
    };
    let b = config.samples;
    let rank_met_of = |goal_met: &[bool], i: usize| sbert || goal_met[i];
    let mut trace = None;
    let (mut projections, mut reports, mut full, mut relation_flags, mut goal_met, mut goal_loss) = (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut order, mut feasible): (Vec<usize>, bool);
    let mut settled: Vec<usize> = Vec::new();
    let (mut chosen, mut settle_report, mut settle_failures, mut rounds) = (0, None, 0, 0);
    let bound = loss.relations();
    let sorted_boards = loss.boards();
    // Round r draws `b` more candidates with its own seed ([`round_seed`]); a further round
    // is drawn only while no candidate is feasible, up to `config.retry_rounds` of them.
    loop {
        let (x0, round_trace) = p.draw(config, round_seed(config.seed, rounds), guide)?;
        if rounds == 0 {
            trace = round_trace;
        }
        add_ms(&mut timing, "sample", lap(&mut t));

        // Normalised poses → the transform contract, moved objects only (candidate order).
        let candidates_moved: Vec<Vec<Matrix4<f32>>> = (0..b)
            .map(|c| {
                let all = p.transforms(&x0, c);
                scene_model.moved.iter().map(|&i| all[i]).collect()
            })
            .collect();
        // Physics decides the exact contact: resting face down, dropped onto its support.
        let round_projections: Vec<Projection> = candidates_moved.iter().map(|c| rest_on_support(scene_model, c)).collect();
        let projected: Vec<Vec<Matrix4<f32>>> = round_projections.iter().map(|p| p.transforms.clone()).collect();
        let round_reports = check_candidates(scene_model, &projected);
        add_ms(&mut timing, "checks", lap(&mut t));

        // Full per-object transforms after the snap (identity for fixed objects).
        let round_full: Vec<Vec<Matrix4<f32>>> = round_reports.iter().map(|r| scene_model.full_transforms(&r.transforms)).collect();
        let round_flags: Vec<Vec<bool>> = round_full
            .iter()
            .map(|ts| {
                let geom = geometries(scene_model, local_points, ts);
                bound.iter().map(|r| geom.as_ref().is_some_and(|g| relations::holds(r, g, sorted_boards))).collect()
            })
            .collect();
        goal_met.extend(round_flags.iter().map(|f| f.iter().all(|&x| x)));
        // Goal loss of the snapped candidates, for ranking (sbert: its own loss, and the
        // relational predicates play no part in the choice).
        goal_loss.extend(match &text_loss {
            Some(l) => snapped_goal_loss(l, &round_full, prepared, device)?,
            None => snapped_goal_loss(&loss, &round_full, prepared, &device.clone().inner())?,
        });
        projections.extend(round_projections);
        reports.extend(round_reports);
        full.extend(round_full);
        relation_flags.extend(round_flags);
        rounds += 1;

        order = (0..reports.len()).collect();
        let key = |i: usize| {
            let r: &CheckReport = &reports[i];
            (!(r.passed && rank_met_of(&goal_met, i)), !r.passed, !rank_met_of(&goal_met, i))
        };
        // Among candidates that pass and meet every relation, the one with the widest physics
        // margin (stability margin and clearance to non-supporting neighbours) goes first: on 200
        // held-out scenes this raised the truly-valid share of feasible claims from 85.6% to 87.5%
        // and joint success from 74.5% to 76.5% against ranking by goal loss first. With sbert
        // guidance the goal is only known through its loss, so the loss goes first there.
        let by_margin = |i: usize, j: usize| reports[j].margin_m.total_cmp(&reports[i].margin_m);
        let by_loss = |i: usize, j: usize| goal_loss[i].total_cmp(&goal_loss[j]);
        order.sort_by(|&i, &j| {
            let (first, second) = if sbert { (by_loss(i, j), by_margin(i, j)) } else { (by_margin(i, j), by_loss(i, j)) };
            key(i).cmp(&key(j)).then(first).then(second).then(i.cmp(&j))
        });
        add_ms(&mut timing, "rank", lap(&mut t));

        // With --settle, simulate the best passing candidates not yet simulated, in rank
        // order, until one stays put (at most SETTLE_TRIES per round).
        let last_round = rounds > config.retry_rounds;
        if config.settle {
            let tries: Vec<usize> = order.iter().copied().filter(|&i| reports[i].passed && rank_met_of(&goal_met, i) && !settled.contains(&i)).take(SETTLE_TRIES).collect();
            for i in tries {
                let report = settle(scene_model, &reports[i].transforms)?;
                settled.push(i);
                let ok = report.passed;
                chosen = i;
                settle_report = Some(report);
                if ok {
                    break;
                }
                settle_failures += 1;
            }
            if last_round && settle_report.is_none() {
                // Nothing passed: settle the best candidate to report on it.
                chosen = order[0];
                settle_report = Some(settle(scene_model, &reports[chosen].transforms)?);
            }
        } else {
            chosen = order[0];
        }
        add_ms(&mut timing, "settle", lap(&mut t));
        // With --settle, the chosen candidate must also have stayed put in its settle.
        let settled_ok = !config.settle || settle_report.as_ref().is_some_and(|s| s.passed);
        feasible = reports[chosen].passed && goal_met[chosen] && settled_ok;
        if feasible || last_round {
            break;
        }
    }
    let mut counts = CandidateCounts { sampled: reports.len(), rounds, ..CandidateCounts::default() };
    for (r, g) in reports.iter().zip(&goal_met) {
        counts.passed_checks += (r.passed && *g) as usize;
        counts.failed_penetration += (!r.collision_free) as usize;
        counts.failed_support += (!r.supported) as usize;
        counts.failed_stability += (!r.stable) as usize;
        counts.failed_bounds += (!r.in_bounds) as usize;
        counts.failed_goal += (!g) as usize;
        counts.snapped += r.snapped as usize;
    }
    counts.failed_settle = settle_failures;
    counts.projected_rotated = projections.iter().map(|p| p.rotated).sum();
    counts.projected_dropped = projections.iter().map(|p| p.dropped).sum();
    let describe = |ts: &[Matrix4<f32>]| -> Vec<ObjectOutcome> {
        objects.iter().zip(moved).zip(ts).map(|((s, m), t)| ObjectOutcome::new(s.id, &s.label, *m, t)).collect()
    };
    let relations_out = goal
        .relations
        .iter()
        .zip(&relation_flags[chosen])
        .map(|(r, ok)| RelationOutcome { relation: r.relation.name().to_string(), args: relation_args(r), satisfied: *ok })
        .collect();
    let rc = &reports[chosen];
    let checks = ChecksOutcome {
        max_penetration_m: rc.max_penetration_m,
        supported: rc.supported,
        stable: rc.stable,
        in_bounds: rc.in_bounds,
        snapped: rc.snapped,
        settle_displacement_m: settle_report.as_ref().map(|s| s.max_displacement_m),
    };
    let alternatives = order.iter().skip(1).take(config.top_k.saturating_sub(1)).map(|&i| describe(&full[i])).collect();
    timing.insert("total".to_string(), t_all.elapsed().as_secs_f64() * 1e3);
    let output = PlanOutput {
        version: PLAN_VERSION,
        scene: scene_name.to_string(),
        goal: goal_text.to_string(),
        feasible,
        relations: relations_out,
        objects: describe(&full[chosen]),
        checks,
        candidates: counts,
        alternatives,
        grounded,
        config: serde_json::to_value(config).unwrap_or(serde_json::Value::Null),
        timing_ms: timing,
    };
    let unseen_rests = scene_model
        .moved
        .iter()
        .filter_map(|&i| {
            let rot = crate::geometry::pose::iso_from_matrix(full[chosen].get(i)?).rotation.to_rotation_matrix();
            let proxy = &scene_model.objects[i];
            (!proxy.rests_on_seen_side(&rot)).then(|| proxy.label.clone())
        })
        .collect();
    Ok(Plan { output, goal, trace, candidates: full, reports, goal_met, chosen, normalizer: prepared.normalizer, centroids: prepared.centroids.clone(), moved: moved.clone(), unseen_rests })
}

/// The relation's arguments as printed: object labels, plus the level for `on_shelf`.
fn relation_args(r: &language::Relation) -> Vec<String> {
    let mut args = r.args.clone();
    if let Some(level) = &r.level {
        args.push(serde_json::to_value(level).ok().and_then(|v| match v {
            serde_json::Value::String(s) => Some(s),
            other => Some(other.to_string()),
        }).unwrap_or_default());
    }
    args
}

/// World geometry of every object's proxy points under per-object transforms `ts`
/// (contract: observed point `p` ↦ `T p`; proxy points are centred on the observed centroid).
fn geometries(model: &SceneModel, local: &[Vec<Point>], ts: &[Matrix4<f32>]) -> Option<Vec<ObjectGeometry>> {
    local.iter().zip(ts).enumerate().map(|(i, (pts, t))| ObjectGeometry::of_points(pts, &model.proxy_pose(i, t)?)).collect()
}

/// The sbert guidance loss of `goal_text` for the prepared scene: ψ and the sentence encoder
/// from `config`, ψ on `device`.
fn text_goal_loss(config: &PlanConfig, goal_text: &str, prepared: &PreparedScene, device: &Device) -> Result<TextGoalLoss, PlanError> {
    let encoder = SentenceEncoder::load_shared(&config.sentence_encoder).map_err(|e| PlanError::TextGuidance(e.to_string()))?;
    let embedding = encoder.encode_one(goal_text).map_err(|e| PlanError::TextGuidance(e.to_string()))?;
    let (mapper, map_config) = load_text_map(&config.textmap, device).map_err(|e| PlanError::TextGuidance(format!("{e} (train one with `rearrange train-textmap`)")))?;
    TextGoalLoss::new(mapper, &map_config, &prepared.object_points, prepared.num_objects(), &embedding).map_err(|e| PlanError::TextGuidance(e.to_string()))
}

/// Goal loss of the final (snapped) transforms, converted back to normalised poses.
fn snapped_goal_loss(loss: &dyn GuidanceLoss, full: &[Vec<Matrix4<f32>>], prepared: &PreparedScene, device: &Device) -> Result<Vec<f32>, PlanError> {
    let b = full.len();
    let n = prepared.num_objects();
    let mut v = Vec::with_capacity(b * n * 9);
    for ts in full {
        for (i, t) in ts.iter().enumerate() {
            let iso = crate::geometry::pose::iso_from_matrix(t);
            let centre = iso * prepared.centroids[i];
            let rot = iso.rotation.to_rotation_matrix();
            let pose = crate::geometry::Pose9::from_rt(&rot, &centre.coords);
            v.extend_from_slice(&prepared.normalizer.to_normalized(&pose));
        }
    }
    let x = Tensor::<3>::from_data(burn::tensor::TensorData::new(v, [b, n, 9]), device);
    let l = loss.loss(x).detach();
    l.try_into_vec_as::<f32>().map_err(|e| PlanError::Sampler(format!("{e:?}")))
}

/// Default sampler for a model objective.
pub fn default_sampler_for(objective: crate::diffusion::Objective) -> SamplerKind {
    match objective {
        crate::diffusion::Objective::Ddpm => SamplerKind::Ddim,
        crate::diffusion::Objective::Flow => SamplerKind::FlowEuler,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_model_reading_completed_extents_is_given_the_plans_own_proxies() {
        let cfg = ModelConfig { train_steps: 6, completed_extents: true, ..ModelConfig::tiny() };
        let (_dir, path) = crate::model::io::tiny_model_file(&cfg, 3);
        let (scene, _) = crate::sim::generate_scene(11, 3).unwrap();
        let labels = scene.object_labels();
        let config = PlanConfig { model: path, samples: 4, sampler: SamplerConfig { steps: 3, ..PlanConfig::default().sampler }, ..PlanConfig::default() };
        let p = PreparedPlan::new(&scene, &labels[..1], &config, false).unwrap();
        let per = crate::model::scene::COMPLETED_POINTS * 3;
        assert_eq!(p.prepared.completed_points.len(), labels.len() * per);
        for k in 0..labels.len() {
            // Every point the network reads, put back at the object's observed centroid, is a
            // proxy vertex in the world.
            let proxy = &p.scene_model.objects[k];
            let vertices: Vec<Point> = proxy.proxy_points().iter().map(|q| proxy.centroid + q.coords).collect();
            for q in p.prepared.completed_points[k * per..(k + 1) * per].chunks(3) {
                let world = p.prepared.centroids[k] + nalgebra::Vector3::new(q[0], q[1], q[2]) / crate::model::scene::LOCAL_SCALE;
                assert!(vertices.iter().any(|v| (v - world).norm() < 1e-5), "object {k}: {world:?} is not a proxy vertex");
            }
        }
        // And the whole plan runs through it.
        let out = plan(&scene, "test", &format!("put the {} on the top shelf", labels[0].replace('_', " ")), &config).unwrap();
        let c = &out.output.candidates;
        assert!((1..=1 + config.retry_rounds).contains(&c.rounds), "{c:?}");
        assert!(out.output.feasible || c.rounds == 1 + config.retry_rounds, "an infeasible plan draws every retry round: {c:?}");
        assert_eq!(c.sampled, 4 * c.rounds);
    }
}
