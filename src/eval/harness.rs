//! Runs planners in named configurations on held-out scenes with generated goals and
//! aggregates the truth verdicts.
//!
//! Metrics per configuration (each over the scenes where a goal could be generated):
//! - goal success: every goal relation holds on the true meshes of the emitted plan;
//! - physical validity: the emitted plan is physically valid on the truth ([`super::judge`](mod@super::judge));
//! - joint success: both;
//! - feasible-claimed precision: of the plans the planner emitted as feasible, the share
//!   that is truly physically valid (and, separately, truly jointly successful);
//! - network evaluations: *estimated* from the settings (no counter is exposed by the
//!   sampler): per candidate batch, DDPM `T`, DDIM `min(steps, T)`, flow Euler `steps`, Heun
//!   `2 steps - 1`, times the self-recurrence `k` (`sampler::recurrence_of`: the
//!   guidance's when guided, the sampler's otherwise); per candidate, times the
//!   number of samples. Guided forward evaluations also back-propagate through the network;
//! - diversity: mean pairwise distance (m) between the moved objects' centres over the
//!   candidates that passed the proxy checks (scenes with at least two such candidates);
//! - latency p50 / p95 of one planning call (wall clock, including model loading and scene
//!   preparation), and the process's peak RSS after the configuration ran (cumulative).

use super::baseline::{optimise_plan, OptimConfig};
use super::goals::{generate_goal, GeneratedGoal};
use super::judge::{GeneratedScene, Verdict};
use super::{peak_rss_mib, quantile, scene_objects, EvalError, GOAL_SEED_SALT, HELD_OUT_SEED_BASE};
use crate::sampler::{SamplerConfig, SamplerKind};
use crate::guidance::GuidanceConfig;
use crate::plan::{GuidanceMode, Planner, PlannerConfig};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::time::Instant;

/// Sampler step counts of the few-step comparison.
pub const STEP_COUNTS: [usize; 6] = [1, 2, 4, 8, 16, 32];
/// Default DDPM model weights: the planner's ([`crate::plan::DEFAULT_MODEL`]).
pub const DEFAULT_DDPM_MODEL: &str = crate::plan::DEFAULT_MODEL;
/// Default flow-matching model weights.
pub const DEFAULT_FLOW_MODEL: &str = "models/pose-flow/model.bpk";

/// Built-in comparisons.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Suite {
    /// The default planner configuration only.
    Default,
    /// DDIM (DDPM model) and flow Euler (flow model) at 1..32 steps, plus DDPM full T.
    Samplers,
    /// Forward-only, +backward, +recurrence and unguided-with-rejection at equal evaluations.
    Guidance,
    /// Default planner vs the optimisation-only baseline vs unguided rejection.
    Baseline,
    /// Relational vs sbert (learned ψ) guidance on the same scenes and goals.
    Language,
    /// Everything above.
    All,
}

/// How a configuration plans.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// The real planner ([`Planner`]).
    Planner(PlannerConfig),
    /// The optimisation-only baseline (no learned prior).
    Optimisation(OptimConfig),
}

/// A named configuration.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct NamedConfig {
    /// Name shown in tables.
    pub name: String,
    /// What plans.
    pub method: Method,
    /// Group for plots (e.g. `ddim`, `flow`), with `steps` as the x value.
    pub group: String,
    /// Sampler steps (x axis of the step plots), 0 when not applicable.
    pub steps: usize,
    /// Estimated network evaluations per candidate batch (`None` for the baseline).
    pub nfe_per_batch: Option<usize>,
    /// Estimated network evaluations per plan (batch × samples).
    pub nfe_per_plan: Option<usize>,
}

/// Settings of an evaluation run.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct EvalSettings {
    /// Held-out scenes.
    pub scenes: usize,
    /// First scene seed ([`HELD_OUT_SEED_BASE`]).
    pub seed_base: u64,
    /// DDPM model weights.
    pub ddpm_model: PathBuf,
    /// Flow model weights.
    pub flow_model: PathBuf,
    /// Candidates per plan.
    pub samples: usize,
    /// Sampler steps of the default configuration.
    pub default_steps: usize,
    /// Universal Guidance self-recurrence `k` of every guided configuration.
    pub recurrence: usize,
    /// Planner seed.
    pub seed: u64,
    /// Retry rounds of every planner configuration ([`PlannerConfig::retry_rounds`]).
    pub retries: usize,
    /// Spacing of the DDIM / flow steps of every configuration; `None`: the planner's
    /// ([`crate::plan::PLAN_SPACING`]) in planning suites, `rearrange sample`'s
    /// ([`crate::prior::PRIOR_SPACING`]) in the prior suite.
    pub spacing: Option<crate::sampler::Spacing>,
    /// The prior suite's expert ([`crate::plan::PoseExpert`] weights): its `-expert` rows
    /// sample like `rearrange sample`, the DDPM model mixed with this one
    /// ([`crate::prior::PRIOR_EXPERT_PART`] at levels up to [`crate::prior::PRIOR_EXPERT_BELOW`]);
    /// `None` leaves them out.
    pub prior_expert: Option<PathBuf>,
    /// The prior suite's rows to run, each a setting name (`flow-4`) or group (`ddpm`,
    /// `flow-recurrence`); empty runs them all. The random-placement baseline always runs.
    pub prior_rows: Vec<String>,
    /// Show a progress bar.
    pub progress: bool,
}

impl Default for EvalSettings {
    fn default() -> Self {
        EvalSettings {
            scenes: 50,
            seed_base: HELD_OUT_SEED_BASE,
            ddpm_model: PathBuf::from(DEFAULT_DDPM_MODEL),
            flow_model: PathBuf::from(DEFAULT_FLOW_MODEL),
            samples: crate::plan::DEFAULT_SAMPLES,
            default_steps: crate::plan::DEFAULT_PLAN_STEPS,
            recurrence: crate::guidance::DEFAULT_RECURRENCE,
            seed: 0,
            retries: crate::plan::DEFAULT_RETRY_ROUNDS,
            spacing: None,
            prior_expert: Some(PathBuf::from(crate::prior::DEFAULT_PRIOR_EXPERT)),
            prior_rows: Vec::new(),
            progress: true,
        }
    }
}

/// One held-out scene with its goal.
pub struct Episode {
    /// The scene and its truth.
    pub scene: GeneratedScene,
    /// The goal.
    pub goal: GeneratedGoal,
}

/// Generates the held-out episodes `seed_base .. seed_base + n` (scenes whose generation or
/// goal fails are skipped and counted).
pub fn episodes(seed_base: u64, n: usize, progress: bool) -> (Vec<Episode>, Vec<(u64, String)>) {
    let bar = bar(n as u64, "scenes", progress);
    let mut out = Vec::new();
    let mut skipped = Vec::new();
    for i in 0..n as u64 {
        let seed = seed_base + i;
        let made = GeneratedScene::generate(seed, scene_objects(seed)).and_then(|scene| {
            let mut rng = crate::sim::rng_for(seed ^ GOAL_SEED_SALT);
            let goal = generate_goal(&mut rng, &scene.judge, seed)?;
            Ok(Episode { scene, goal })
        });
        match made {
            Ok(e) => out.push(e),
            Err(e) => skipped.push((seed, e.to_string())),
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    (out, skipped)
}

pub use crate::progress::bar;

/// DDPM training steps T of a model (from its config file), when readable.
fn train_steps(model: &std::path::Path) -> Option<usize> {
    crate::model::io::load_config(model).ok().map(|c| c.train_steps)
}

/// Network evaluations per candidate batch (see the module docs):
/// `sampler::network_calls` at the recurrence the run applies.
pub fn nfe_estimate(config: &PlannerConfig, t_max: Option<usize>) -> Option<usize> {
    let guidance = (config.guidance != GuidanceMode::None).then_some(&config.guidance_config);
    let k = crate::sampler::recurrence_of(&config.sampler, guidance);
    crate::sampler::network_calls(&config.sampler, t_max, k)
}

/// A planner configuration as a named entry.
pub fn planner_config(name: &str, group: &str, config: PlannerConfig) -> NamedConfig {
    let t = train_steps(&config.model);
    let nfe = nfe_estimate(&config, t);
    NamedConfig {
        name: name.to_string(),
        group: group.to_string(),
        steps: if config.sampler.kind == SamplerKind::Ddpm { t.unwrap_or(0) } else { config.sampler.steps },
        nfe_per_batch: nfe,
        nfe_per_plan: nfe.map(|n| n * config.samples),
        method: Method::Planner(config),
    }
}

fn base_config(settings: &EvalSettings, model: &std::path::Path, kind: SamplerKind, steps: usize) -> PlannerConfig {
    PlannerConfig {
        model: model.to_path_buf(),
        samples: settings.samples,
        sampler: SamplerConfig { kind, steps, spacing: settings.spacing.unwrap_or(crate::plan::PLAN_SPACING), ..SamplerConfig::default() },
        guidance_config: crate::guidance::GuidanceConfig { recurrence: settings.recurrence.max(1), ..crate::guidance::GuidanceConfig::default() },
        seed: settings.seed,
        retry_rounds: settings.retries,
        ..PlannerConfig::default()
    }
}

/// The default planner configuration: the DDPM model's default sampler (DDIM) when its
/// weights exist, else the flow model's.
pub fn default_config(settings: &EvalSettings) -> PlannerConfig {
    let (model, kind) = if settings.ddpm_model.exists() || !settings.flow_model.exists() {
        (&settings.ddpm_model, SamplerKind::Ddim)
    } else {
        (&settings.flow_model, SamplerKind::FlowEuler)
    };
    let kind = crate::model::io::load_config(model).map(|c| crate::plan::default_sampler_for(c.objective)).unwrap_or(kind);
    base_config(settings, model, kind, settings.default_steps)
}

/// The configurations of a suite.
pub fn suite_configs(suite: Suite, settings: &EvalSettings) -> Vec<NamedConfig> {
    let mut out = Vec::new();
    let def = default_config(settings);
    let default_entry = || planner_config("default", "default", def.clone());
    match suite {
        Suite::Default => out.push(default_entry()),
        Suite::Samplers => {
            for &s in &STEP_COUNTS {
                out.push(planner_config(&format!("ddim-{s}"), "ddim", base_config(settings, &settings.ddpm_model, SamplerKind::Ddim, s)));
            }
            out.push(planner_config(FULL_T_NAME, "ddpm", base_config(settings, &settings.ddpm_model, SamplerKind::Ddpm, 0)));
            for &s in &STEP_COUNTS {
                out.push(planner_config(&format!("flow-{s}"), "flow", base_config(settings, &settings.flow_model, SamplerKind::FlowEuler, s)));
            }
        }
        Suite::Guidance => {
            let g = GuidanceConfig::universal();
            let fwd = GuidanceConfig::forward(g.forward_scale);
            let back = GuidanceConfig { recurrence: 1, ..g.clone() };
            out.push(planner_config("forward", "guidance", PlannerConfig { guidance_config: fwd, ..def.clone() }));
            out.push(planner_config("forward+backward", "guidance", PlannerConfig { guidance_config: back, ..def.clone() }));
            out.push(planner_config("forward+backward+recurrence", "guidance", PlannerConfig { guidance_config: g, ..def.clone() }));
            out.push(unguided_equal_nfe(&def, &def.guidance_config));
        }
        Suite::Language => {
            out.push(planner_config("relational", "language", def.clone()));
            out.push(planner_config("sbert", "language", PlannerConfig { guidance: GuidanceMode::Sbert, ..def.clone() }));
        }
        Suite::Baseline => {
            out.push(default_entry());
            out.push(research_baseline(settings));
            out.push(unguided_equal_nfe(&def, &def.guidance_config));
            out.push(optimisation_entry(settings));
        }
        Suite::All => {
            for s in [Suite::Default, Suite::Samplers, Suite::Guidance] {
                out.extend(suite_configs(s, settings));
            }
            out.push(optimisation_entry(settings));
        }
    }
    out
}

/// Name of full-T DDPM under the default guidance in the samplers suite.
pub const FULL_T_NAME: &str = "ddpm-full";

/// Name of the research baseline configuration ([`research_baseline`]).
pub const RESEARCH_BASELINE_NAME: &str = "ddpm-full-ug";

/// The configuration the planner's default is measured against (issue 8's speed-up): the
/// DDPM model sampled with full-T ancestral DDPM and full Universal Guidance
/// ([`GuidanceConfig::universal`]: forward + backward + self-recurrence), as the research
/// code runs it; same candidates, checks and settle as the default.
pub fn research_baseline(settings: &EvalSettings) -> NamedConfig {
    let c = PlannerConfig { guidance_config: GuidanceConfig::universal(), ..base_config(settings, &settings.ddpm_model, SamplerKind::Ddpm, 0) };
    planner_config(RESEARCH_BASELINE_NAME, "baseline", c)
}

/// Unguided sampling with rejection by the checks and the goal, at the network evaluations
/// of the guided configuration `def` with `g` (samples × recurrence candidates, same steps).
fn unguided_equal_nfe(def: &PlannerConfig, g: &GuidanceConfig) -> NamedConfig {
    let k = g.recurrence.max(1);
    let c = PlannerConfig { guidance: GuidanceMode::None, samples: def.samples * k, ..def.clone() };
    planner_config(&format!("unguided-rejection-x{k}"), "guidance", c)
}

fn optimisation_entry(settings: &EvalSettings) -> NamedConfig {
    NamedConfig {
        name: "optimisation-only".into(),
        group: "baseline".into(),
        steps: 0,
        nfe_per_batch: None,
        nfe_per_plan: None,
        method: Method::Optimisation(OptimConfig { samples: settings.samples, seed: settings.seed, ..OptimConfig::default() }),
    }
}

/// The outcome of one planning call on one episode.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct EpisodeResult {
    /// Scene seed.
    pub seed: u64,
    /// Objects in the scene.
    pub objects: usize,
    /// The goal text.
    pub goal: String,
    /// Relations in the goal.
    pub relations: usize,
    /// Whether the goal parses as intended.
    pub parses_as_intended: bool,
    /// Planner error, when planning failed outright (counted as a failure on every metric).
    pub error: Option<String>,
    /// The planner emitted the plan as feasible.
    pub feasible: bool,
    /// Goal relations hold on the true meshes.
    pub goal_met: bool,
    /// Physically valid on the truth.
    pub physically_valid: bool,
    /// Collision-free on the truth.
    pub collision_free: bool,
    /// Every object supported on the truth.
    pub supported: bool,
    /// Truth settle stable.
    pub settle_stable: bool,
    /// Deepest true penetration (m).
    pub max_penetration_m: f32,
    /// Truth failures per object (`label: what`), for diagnosis.
    pub failures: Vec<String>,
    /// Labels resting on a shelf surface that is not a board (e.g. the top panel's roof).
    pub on_non_board: Vec<String>,
    /// Largest truth-settle translation (m).
    pub settle_shift_m: f32,
    /// Largest truth-settle rotation (degrees).
    pub settle_turn_deg: f32,
    /// Wall time of the planning call (ms).
    pub latency_ms: f64,
    /// Candidates that passed the proxy checks (and the goal on proxies).
    pub passed_candidates: usize,
    /// Mean pairwise distance (m) of moved objects over checked candidates, when ≥ 2.
    pub diversity_m: Option<f64>,
    /// Moved objects of the emitted plan that rest on a side the camera did not see
    /// ([`crate::plan::Plan::unseen_rests`]), for diagnosing false feasible claims.
    #[serde(default)]
    pub unseen_rests: Vec<String>,
    /// References of the goal the plan moved as well ([`crate::plan::PlanOutput::moved_references`]).
    #[serde(default)]
    pub moved_references: Vec<String>,
    /// Per object the plan moved: how far its centre moved (m) and its rotation angle
    /// (degrees), as the plan JSON gives them.
    #[serde(default)]
    pub motion: Vec<(f32, f32)>,
}

impl EpisodeResult {
    fn failed(ep: &Episode, error: String, latency_ms: f64) -> EpisodeResult {
        EpisodeResult {
            seed: ep.scene.seed,
            objects: ep.scene.judge.len(),
            goal: ep.goal.text.clone(),
            relations: ep.goal.relations.len(),
            parses_as_intended: ep.goal.parses_as_intended,
            error: Some(error),
            feasible: false,
            goal_met: false,
            physically_valid: false,
            collision_free: false,
            supported: false,
            settle_stable: false,
            max_penetration_m: 0.0,
            failures: Vec::new(),
            on_non_board: Vec::new(),
            settle_shift_m: 0.0,
            settle_turn_deg: 0.0,
            latency_ms,
            passed_candidates: 0,
            diversity_m: None,
            unseen_rests: Vec::new(),
            moved_references: Vec::new(),
            motion: Vec::new(),
        }
    }

    fn judged(ep: &Episode, v: &Verdict, feasible: bool, latency_ms: f64, passed: usize, diversity_m: Option<f64>) -> EpisodeResult {
        EpisodeResult {
            error: None,
            feasible,
            goal_met: v.goal_met,
            physically_valid: v.physically_valid,
            collision_free: v.collision_free,
            supported: v.supported,
            settle_stable: v.settle.stable,
            max_penetration_m: v.max_penetration_m,
            failures: failures(v),
            on_non_board: v.objects.iter().filter(|o| matches!(o.support, Some(super::judge::SupportKind::ShelfBox(_)))).map(|o| o.label.clone()).collect(),
            settle_shift_m: v.settle.max_shift_m,
            settle_turn_deg: v.settle.max_turn_deg,
            passed_candidates: passed,
            diversity_m,
            ..EpisodeResult::failed(ep, String::new(), latency_ms)
        }
    }
}

/// One line per object that fails a truth check (`label: unsupported (gap 13.2 mm)`).
pub fn failures(v: &Verdict) -> Vec<String> {
    let mut out = Vec::new();
    for o in &v.objects {
        let mut what = Vec::new();
        if !o.collision_free {
            what.push(format!("penetrates {} by {:.1} mm", o.deepest_partner.as_deref().unwrap_or("?"), 1e3 * o.object_penetration_m.max(o.shelf_penetration_m)));
        }
        if !o.supported {
            what.push(match o.support_gap_m {
                Some(g) => format!("unsupported (gap {:.1} mm)", g * 1e3),
                None => "unsupported (nothing below)".to_string(),
            });
        }
        if !what.is_empty() {
            out.push(format!("{}{}: {}", o.label, if o.moved { "" } else { " (fixed)" }, what.join(", ")));
        }
    }
    if !v.settle.stable {
        let who = v.settle_culprit().map(|o| format!(" ({}{} moved most)", o.label, if o.moved { "" } else { ", fixed" })).unwrap_or_default();
        out.push(format!("settle: moved {:.1} mm / {:.1} deg{who}", v.settle.max_shift_m * 1e3, v.settle.max_turn_deg));
    }
    out
}

/// Median and 95th percentile of the motion of moved objects.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
pub struct MotionQuantiles {
    /// Objects measured.
    pub objects: usize,
    /// Median distance the centre moved (m).
    pub distance_p50_m: f64,
    /// 95th-percentile distance (m).
    pub distance_p95_m: f64,
    /// Median rotation angle (degrees).
    pub rotation_p50_deg: f64,
    /// 95th-percentile rotation angle (degrees).
    pub rotation_p95_deg: f64,
}

impl MotionQuantiles {
    /// Quantiles of `(distance m, rotation deg)` pairs; `None` when there are none.
    pub fn of(motion: &[(f32, f32)]) -> Option<MotionQuantiles> {
        let d: Vec<f64> = motion.iter().map(|m| m.0 as f64).collect();
        let r: Vec<f64> = motion.iter().map(|m| m.1 as f64).collect();
        Some(MotionQuantiles { objects: motion.len(), distance_p50_m: quantile(&d, 0.5)?, distance_p95_m: quantile(&d, 0.95)?, rotation_p50_deg: quantile(&r, 0.5)?, rotation_p95_deg: quantile(&r, 0.95)? })
    }
}

/// Aggregates of one configuration.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ConfigSummary {
    /// Configuration name.
    pub name: String,
    /// Plot group.
    pub group: String,
    /// Sampler steps.
    pub steps: usize,
    /// Episodes run.
    pub episodes: usize,
    /// Planning calls that returned an error.
    pub errors: usize,
    /// Share with the goal met on the true meshes.
    pub goal_success: f64,
    /// Goal success by number of relations: `(relations, share, episodes)` for 1, 2, 3.
    pub goal_success_by_relations: Vec<(usize, f64, usize)>,
    /// Share physically valid.
    pub physical_validity: f64,
    /// Share goal met and physically valid.
    pub joint_success: f64,
    /// Plans emitted as feasible.
    pub feasible_claimed: usize,
    /// Of those, the share truly physically valid.
    pub feasible_precision_valid: Option<f64>,
    /// Of those, the share truly valid and goal met.
    pub feasible_precision_joint: Option<f64>,
    /// Share of scenes whose plan is claimed feasible, truly valid and meets the goal: the
    /// plans a robot would execute and that work (`joint_success` also counts plans the
    /// planner declined, exit status 3).
    /// `None` in reports written before it existed.
    #[serde(default)]
    pub delivered_success: Option<f64>,
    /// Estimated network evaluations per candidate batch.
    pub nfe_per_batch: Option<usize>,
    /// Estimated network evaluations per plan.
    pub nfe_per_plan: Option<usize>,
    /// Plans that rest an object on a shelf surface that is not a board (top panel roof).
    pub on_non_board: usize,
    /// Feasible plans that moved a reference of the goal too (no feasible plan left it).
    #[serde(default)]
    pub feasible_moving_references: usize,
    /// Over the objects moved by feasible plans: median and 95th percentile of how far
    /// their centre moved (m) and of their rotation angle (degrees).
    #[serde(default)]
    pub motion: Option<MotionQuantiles>,
    /// Mean diversity (m).
    pub diversity_m: Option<f64>,
    /// Latency p50 (ms).
    pub latency_p50_ms: Option<f64>,
    /// Latency p95 (ms).
    pub latency_p95_ms: Option<f64>,
    /// Peak RSS of the process after this configuration (MiB, cumulative over the run).
    pub peak_rss_mib: Option<f64>,
}

fn share(n: usize, d: usize) -> f64 {
    if d == 0 {
        0.0
    } else {
        n as f64 / d as f64
    }
}

/// Aggregates the episode results of one configuration.
pub fn summarise(cfg: &NamedConfig, results: &[EpisodeResult]) -> ConfigSummary {
    let n = results.len();
    let count = |f: &dyn Fn(&EpisodeResult) -> bool| results.iter().filter(|r| f(r)).count();
    let feasible = count(&|r| r.feasible);
    let delivered = count(&|r| r.feasible && r.physically_valid && r.goal_met);
    let by_rel = (1..=super::goals::MAX_GOAL_RELATIONS)
        .map(|k| {
            let sub: Vec<&EpisodeResult> = results.iter().filter(|r| r.relations == k).collect();
            (k, share(sub.iter().filter(|r| r.goal_met).count(), sub.len()), sub.len())
        })
        .collect();
    let lat: Vec<f64> = results.iter().map(|r| r.latency_ms).collect();
    let div: Vec<f64> = results.iter().filter_map(|r| r.diversity_m).collect();
    ConfigSummary {
        name: cfg.name.clone(),
        group: cfg.group.clone(),
        steps: cfg.steps,
        episodes: n,
        errors: count(&|r| r.error.is_some()),
        goal_success: share(count(&|r| r.goal_met), n),
        goal_success_by_relations: by_rel,
        physical_validity: share(count(&|r| r.physically_valid), n),
        joint_success: share(count(&|r| r.goal_met && r.physically_valid), n),
        feasible_claimed: feasible,
        feasible_precision_valid: (feasible > 0).then(|| share(count(&|r| r.feasible && r.physically_valid), feasible)),
        feasible_precision_joint: (feasible > 0).then(|| share(delivered, feasible)),
        delivered_success: Some(share(delivered, n)),
        nfe_per_batch: cfg.nfe_per_batch,
        nfe_per_plan: cfg.nfe_per_plan,
        on_non_board: count(&|r| !r.on_non_board.is_empty()),
        feasible_moving_references: count(&|r| r.feasible && !r.moved_references.is_empty()),
        motion: MotionQuantiles::of(&results.iter().filter(|r| r.feasible).flat_map(|r| r.motion.iter().copied()).collect::<Vec<_>>()),
        diversity_m: (!div.is_empty()).then(|| div.iter().sum::<f64>() / div.len() as f64),
        latency_p50_ms: quantile(&lat, 0.5),
        latency_p95_ms: quantile(&lat, 0.95),
        peak_rss_mib: peak_rss_mib(),
    }
}

/// Mean pairwise distance between candidates' moved-object centres (`centres[c][k]`).
pub fn diversity(centres: &[Vec<nalgebra::Point3<f32>>]) -> Option<f64> {
    let m = centres.len();
    if m < 2 {
        return None;
    }
    let (mut sum, mut pairs) = (0.0f64, 0usize);
    for a in 0..m {
        for b in a + 1..m {
            let k = centres[a].len().min(centres[b].len());
            if k == 0 {
                continue;
            }
            let d: f64 = (0..k).map(|i| (centres[a][i] - centres[b][i]).norm() as f64).sum::<f64>() / k as f64;
            sum += d;
            pairs += 1;
        }
    }
    (pairs > 0).then(|| sum / pairs as f64)
}

/// Runs one configuration on one episode and judges the emitted plan; the planner is loaded
/// for this episode, so the latency includes loading the weights.
pub fn run_episode(cfg: &NamedConfig, ep: &Episode) -> EpisodeResult {
    let t0 = Instant::now();
    match &cfg.method {
        Method::Planner(pc) => match Planner::load(pc) {
            Ok(planner) => plan_episode(&planner, ep, t0),
            Err(e) => EpisodeResult::failed(ep, e.to_string(), t0.elapsed().as_secs_f64() * 1e3),
        },
        Method::Optimisation(oc) => optimise_episode(oc, ep, t0),
    }
}

/// Plans one episode with a loaded planner and judges the plan on the truth; the latency
/// counts from `t0`.
pub fn plan_episode(planner: &Planner, ep: &Episode, t0: Instant) -> EpisodeResult {
    let scene = &ep.scene.scene;
    match planner.plan(scene, &ep.goal.text) {
        Ok(p) => {
            let latency = t0.elapsed().as_secs_f64() * 1e3;
            let ts = ep.scene.judge.transforms_from_outcomes(&p.output.objects);
            let v = super::judge::judge(&ep.scene.judge, &ts, &ep.goal.relations);
            // Diversity over candidates that passed the proxy checks (in the plan's shelf frame).
            let shelf_scene = p.frame.scene(scene);
            let objs: Vec<&crate::scene::Segment> = shelf_scene.objects().collect();
            let moved: Vec<usize> = p.output.objects.iter().enumerate().filter(|(_, o)| o.moved).map(|(i, _)| i).collect();
            let centres: Vec<Vec<nalgebra::Point3<f32>>> = p
                .candidates
                .iter()
                .zip(&p.reports)
                .filter(|(_, r)| r.passed)
                .map(|(ts, _)| moved.iter().filter_map(|&i| Some(ts.get(i)?.transform_point(&objs.get(i)?.centroid()))).collect())
                .collect();
            let motion = p.output.objects.iter().filter(|o| o.moved).map(|o| (o.distance_m, o.rotation_deg)).collect();
            EpisodeResult { unseen_rests: p.unseen_rests.clone(), moved_references: p.output.moved_references.clone(), motion, ..EpisodeResult::judged(ep, &v, p.output.feasible, latency, p.output.candidates.passed_checks, diversity(&centres)) }
        }
        Err(e) => EpisodeResult::failed(ep, e.to_string(), t0.elapsed().as_secs_f64() * 1e3),
    }
}

/// Runs the optimisation-only baseline on one episode and judges its plan.
fn optimise_episode(oc: &OptimConfig, ep: &Episode, t0: Instant) -> EpisodeResult {
    match optimise_plan(&ep.scene.scene, &ep.goal.text, oc) {
        Ok(p) => {
            let latency = t0.elapsed().as_secs_f64() * 1e3;
            let ts = ep.scene.judge.transforms_from_outcomes(&p.objects);
            let v = super::judge::judge(&ep.scene.judge, &ts, &ep.goal.relations);
            EpisodeResult::judged(ep, &v, p.feasible, latency, p.passed, p.diversity_m)
        }
        Err(e) => EpisodeResult::failed(ep, e.to_string(), t0.elapsed().as_secs_f64() * 1e3),
    }
}

/// What plans a configuration's episodes: its planner, loaded once, or the baseline.
enum Runner<'a> {
    Planner(Result<Planner, String>),
    Baseline(&'a OptimConfig),
}

/// Runs one configuration on every episode: a planner configuration loads its weights once,
/// so each episode's latency is planning alone.
fn run_config(cfg: &NamedConfig, eps: &[Episode], tick: &dyn Fn()) -> Vec<EpisodeResult> {
    let runner = match &cfg.method {
        Method::Planner(pc) => Runner::Planner(Planner::load(pc).map_err(|e| e.to_string())),
        Method::Optimisation(oc) => Runner::Baseline(oc),
    };
    eps.iter()
        .map(|ep| {
            let t0 = Instant::now();
            let r = match &runner {
                Runner::Planner(Ok(planner)) => plan_episode(planner, ep, t0),
                Runner::Planner(Err(e)) => EpisodeResult::failed(ep, e.clone(), 0.0),
                Runner::Baseline(oc) => optimise_episode(oc, ep, t0),
            };
            tick();
            r
        })
        .collect()
}

/// Everything one suite run produced.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SuiteReport {
    /// Which suite.
    pub suite: Suite,
    /// Settings.
    pub settings: EvalSettings,
    /// Scene seeds used.
    pub seeds: Vec<u64>,
    /// Scenes skipped (seed, why).
    pub skipped: Vec<(u64, String)>,
    /// Goals that parse exactly as intended.
    pub goals_parsed_as_intended: usize,
    /// Per configuration summaries.
    pub summaries: Vec<ConfigSummary>,
    /// The configurations (full settings).
    pub configs: Vec<NamedConfig>,
    /// Per configuration, per episode results.
    pub results: Vec<Vec<EpisodeResult>>,
    /// Wall time of the run (s).
    pub seconds: f64,
}

/// Runs a suite: generates the episodes once, then every configuration on every episode
/// (sequentially over scenes: the planner itself uses rayon).
pub fn run_suite(suite: Suite, settings: &EvalSettings) -> Result<SuiteReport, EvalError> {
    if settings.scenes == 0 {
        return Err(EvalError::Config("the number of scenes must be at least 1".into()));
    }
    let t0 = Instant::now();
    let configs = suite_configs(suite, settings);
    let (eps, skipped) = episodes(settings.seed_base, settings.scenes, settings.progress);
    if eps.is_empty() {
        return Err(EvalError::Config(format!("no usable scene among {} (first failure: {:?})", settings.scenes, skipped.first())));
    }
    let bar = bar((configs.len() * eps.len()) as u64, "plans", settings.progress);
    let mut results = Vec::new();
    let mut summaries = Vec::new();
    for cfg in &configs {
        bar.set_message(cfg.name.clone());
        let rs = run_config(cfg, &eps, &|| bar.inc(1));
        summaries.push(summarise(cfg, &rs));
        results.push(rs);
    }
    bar.finish_and_clear();
    Ok(SuiteReport {
        suite,
        settings: settings.clone(),
        seeds: eps.iter().map(|e| e.scene.seed).collect(),
        skipped,
        goals_parsed_as_intended: eps.iter().filter(|e| e.goal.parses_as_intended).count(),
        summaries,
        configs,
        results,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nfe_estimates_follow_the_sampler() {
        let mut c = PlannerConfig::default();
        c.sampler = SamplerConfig { kind: SamplerKind::Ddim, steps: 8, ..SamplerConfig::default() };
        c.guidance_config.recurrence = 2;
        assert_eq!(nfe_estimate(&c, Some(100)), Some(16));
        c.guidance = GuidanceMode::None;
        assert_eq!(nfe_estimate(&c, Some(100)), Some(8));
        // Unguided sampling repeats by the sampler's own recurrence, not the guidance's.
        c.sampler.recurrence = 3;
        assert_eq!(nfe_estimate(&c, Some(100)), Some(24));
        c.guidance = GuidanceMode::Relational;
        assert_eq!(nfe_estimate(&c, Some(100)), Some(16));
        c.guidance = GuidanceMode::None;
        c.sampler.recurrence = 1;
        c.sampler.kind = SamplerKind::Ddpm;
        assert_eq!(nfe_estimate(&c, Some(100)), Some(100));
        c.sampler.kind = SamplerKind::FlowHeun;
        assert_eq!(nfe_estimate(&c, None), Some(15));
        // Only the steps starting at or below the highest repeated level repeat: DDIM-8 at
        // T = 100 starts at t = 100, 88, 75, 63, 50, 38, 25, 13, four of them at or below 0.5.
        c.sampler = SamplerConfig { kind: SamplerKind::Ddim, steps: 8, recurrence: 3, recurrence_max_level: 0.5, ..SamplerConfig::default() };
        assert_eq!(nfe_estimate(&c, Some(100)), Some(4 * 3 + 4));
        let p = |v: [f32; 3]| nalgebra::Point3::new(v[0], v[1], v[2]);
        assert_eq!(diversity(&[vec![p([0.0; 3])]]), None);
        let d = diversity(&[vec![p([0.0; 3])], vec![p([0.3, 0.4, 0.0])]]).unwrap();
        assert!((d - 0.5).abs() < 1e-6);
    }

    #[test]
    fn delivered_success_counts_only_claimed_plans_that_work() {
        let result = |feasible: bool, valid: bool, goal: bool| EpisodeResult {
            seed: 0,
            objects: 3,
            goal: "g".into(),
            relations: 1,
            parses_as_intended: true,
            error: None,
            feasible,
            goal_met: goal,
            physically_valid: valid,
            collision_free: valid,
            supported: valid,
            settle_stable: valid,
            max_penetration_m: 0.0,
            failures: Vec::new(),
            on_non_board: Vec::new(),
            settle_shift_m: 0.0,
            settle_turn_deg: 0.0,
            latency_ms: 1.0,
            passed_candidates: 1,
            diversity_m: None,
            unseen_rests: Vec::new(),
            moved_references: Vec::new(),
            motion: if feasible { vec![(0.1, 10.0), (0.3, 90.0)] } else { vec![(5.0, 180.0)] },
        };
        // Claimed and working; claimed but invalid; declined although it would have worked; declined and invalid.
        let rs = [result(true, true, true), result(true, false, true), result(false, true, true), result(false, false, false)];
        let cfg = planner_config("c", "g", PlannerConfig::default());
        let s = summarise(&cfg, &rs);
        assert_eq!(s.feasible_claimed, 2);
        assert_eq!(s.feasible_precision_valid, Some(0.5));
        assert_eq!(s.joint_success, 0.5, "joint counts the declined plan that would have worked");
        let m = s.motion.expect("feasible plans moved objects");
        assert_eq!((m.objects, m.distance_p50_m, m.distance_p95_m, m.rotation_p50_deg), (4, 0.1f32 as f64, 0.3f32 as f64, 10.0), "motion counts only the feasible plans: {m:?}");
        assert_eq!(s.delivered_success, Some(0.25), "delivered does not");
    }
}
