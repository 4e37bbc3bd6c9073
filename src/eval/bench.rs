//! `rearrange bench`: timings of the planner's hot paths and of whole plans.
//!
//! Hot paths (each: `warmup` untimed calls, then `reps` timed ones; median and p95 by nearest
//! rank, in ms per call; throughput where natural), on one scene (a generated held-out scene
//! of [`MICRO_SCENE_OBJECTS`] objects with a 2-relation goal, or `--scene`):
//! - scene preparation (`plan::network_scene`: subsampling, environment patches; CPU);
//! - shape encoding (`PoseModel::encode` of one `SceneBatch`);
//! - one denoiser call for `samples` candidates (`SceneDenoiser::predict`, no autodiff);
//! - one guided prediction for `samples` candidates (`guidance::guided_prediction` with the
//!   goal's `RelationalLoss` on the autodiff device, default Universal Guidance settings: the
//!   forward term back-propagates through the network, then `m` backward loss steps). A
//!   sampler step with self-recurrence `k` costs `k` of these;
//! - all physics checks of `samples` candidates with *every* object moved
//!   (`physics::rest_on_support` then `physics::check_candidates`, what `plan` runs), on
//!   candidates drawn from the unguided prior;
//! - one rapier3d settle of one candidate (`physics::settle_candidate`);
//! - goal parsing (`plan::parse_goal`);
//! - MiniLM (`SentenceEncoder`): `sentences` goal sentences in one `encode` call, and one goal
//!   (`encode_one`); skipped with a note when the encoder's files are absent.
//!
//! End to end: the default planner configuration (`harness::default_config`) and full-T DDPM
//! with full Universal Guidance (`harness::research_baseline`), each planning `runs`
//! 5-object scenes with 2-relation goals (held-out generated scenes, or `--scene` repeated
//! with planner seeds `seed..seed+runs`), judged on the truth with `harness::run_episode`
//! when there is a truth (otherwise only the planner's own feasibility claim is reported).
//! Network evaluations are the harness's estimates (`harness::planner_config`). Peak RSS is
//! `VmHWM`, reset through `/proc/self/clear_refs` before each configuration where the
//! kernel allows it (otherwise cumulative); the end-to-end runs go first, before the hot
//! paths load anything else.

use super::goals::{generate_goal, phrase_goal, GeneratedGoal};
use super::harness::{bar, default_config, planner_config, research_baseline, run_episode, RESEARCH_BASELINE_NAME, summarise, EpisodeResult, EvalSettings, Episode, Method, NamedConfig};
use super::judge::{GeneratedScene, TruthScene};
use super::{peak_rss_mib, quantile, EvalError, GOAL_SEED_SALT, HELD_OUT_SEED_BASE};
use crate::sampler::{Hold, SamplerKind};
use crate::diffusion::{CosineSchedule, Denoiser, Objective};
use crate::guidance::{guided_prediction, Guidance, Param};
use crate::language::{Relation, RelationKind};
use crate::model::sentence::{SentenceEncoder, SentenceError, DEFAULT_MINILM_DIR};
use crate::model::{load_model_on, SceneBatch};
use crate::physics::{check_candidates, rest_on_support, settle_candidate};
use crate::plan::{moved_labels, network_scene, parse_goal, plan, BoundScene, PlanError, Planner, PlannerConfig, DEFAULT_MODEL, DEFAULT_SAMPLES};
use crate::relations::RelationalLoss;
use crate::scene::Scene;
use crate::sim::truth::Truth;
use burn::tensor::{Device, Tensor, TensorData};
use nalgebra::Matrix4;
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::time::Instant;

/// Objects in the generated end-to-end scenes.
pub const E2E_SCENE_OBJECTS: usize = 5;
/// Objects in the generated hot-path scene.
pub const MICRO_SCENE_OBJECTS: usize = 6;
/// Relations in the generated goals.
pub const BENCH_GOAL_RELATIONS: usize = 2;
/// Offset of the hot-path scene's seed from `seed_base` (apart from the end-to-end scenes).
pub const MICRO_SEED_OFFSET: u64 = 100_000;
/// Goal draws per scene when looking for a goal of exactly [`BENCH_GOAL_RELATIONS`] relations.
pub const GOAL_TRIES: u64 = 24;
/// Goal parses per timed repetition (one parse takes microseconds).
pub const PARSE_INNER: usize = 50;
/// Default timed repetitions per hot path.
pub const DEFAULT_REPS: usize = 20;
/// Default end-to-end plans per configuration.
pub const DEFAULT_RUNS: usize = 10;
/// Default sentences of the batched MiniLM benchmark.
pub const DEFAULT_SENTENCES: usize = 64;
/// Row names of the hot paths, in report order (the MiniLM rows only when the encoder exists).
pub const HOT_PATHS: [&str; 9] =
    ["scene_prep", "shape_encoding", "denoiser_call", "guided_step", "physics_checks", "settle", "goal_parse", "minilm_batch", "minilm_one"];

/// Targets (issues 7 and 8).
pub mod targets {
    /// End-to-end p50 of the default configuration (ms).
    pub const E2E_P50_MS: f64 = 1000.0;
    /// Peak RSS of the default configuration (MiB).
    pub const PEAK_RSS_MIB: f64 = 1024.0;
    /// Speed-up of the default configuration over full-T DDPM (p50 ratio).
    pub const SPEEDUP: f64 = 10.0;
    /// Batched MiniLM throughput (sentences/s).
    pub const MINILM_SENTENCES_PER_S: f64 = 100.0;
    /// One-goal MiniLM latency (ms, median).
    pub const MINILM_ONE_MS: f64 = 30.0;
}

/// Settings of a benchmark run.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct BenchSettings {
    /// Pose-model weights (`.bpk` with its `.json`).
    pub model: PathBuf,
    /// Sentence-encoder folder.
    pub minilm: PathBuf,
    /// Timed repetitions per hot path.
    pub reps: usize,
    /// Untimed warm-up calls per hot path.
    pub warmup: usize,
    /// End-to-end plans per configuration.
    pub runs: usize,
    /// Candidates per plan and per hot-path call.
    pub samples: usize,
    /// Sentences of the batched MiniLM benchmark.
    pub sentences: usize,
    /// Also plan with full-T DDPM (the speed-up baseline).
    pub full_ddpm: bool,
    /// Planner seed of the first run (run `i` uses `seed + i`).
    pub seed: u64,
    /// First generated scene seed.
    pub seed_base: u64,
    /// A scene PLY instead of generated scenes.
    pub scene: Option<PathBuf>,
    /// Its truth sidecar, when there is one.
    pub truth: Option<PathBuf>,
    /// Goal for `scene` (default: a generated 2-relation goal, which needs the truth).
    pub goal: Option<String>,
    /// Show a progress bar.
    pub progress: bool,
}

impl Default for BenchSettings {
    fn default() -> Self {
        BenchSettings {
            model: PathBuf::from(DEFAULT_MODEL),
            minilm: PathBuf::from(DEFAULT_MINILM_DIR),
            reps: DEFAULT_REPS,
            warmup: 2,
            runs: DEFAULT_RUNS,
            samples: DEFAULT_SAMPLES,
            sentences: DEFAULT_SENTENCES,
            full_ddpm: true,
            seed: 0,
            seed_base: HELD_OUT_SEED_BASE,
            scene: None,
            truth: None,
            goal: None,
            progress: true,
        }
    }
}

/// One timed hot path.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TimingRow {
    /// Short name (one of [`HOT_PATHS`]).
    pub name: String,
    /// What one call does.
    pub what: String,
    /// Timed repetitions.
    pub reps: usize,
    /// Median per call (ms).
    pub median_ms: f64,
    /// 95th percentile per call (ms).
    pub p95_ms: f64,
    /// Fastest call (ms).
    pub min_ms: f64,
    /// Items per second at the median, when natural.
    pub throughput: Option<f64>,
    /// Unit of `throughput` (e.g. `candidates/s`).
    pub unit: Option<String>,
}

/// One end-to-end configuration.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct EndToEndRow {
    /// Configuration name (`default`, `ddpm-full-ug`).
    pub name: String,
    /// Sampler and guidance in words.
    pub sampler: String,
    /// Plans run.
    pub runs: usize,
    /// Plans that returned an error.
    pub errors: usize,
    /// Estimated network evaluations per candidate batch (harness estimate).
    pub nfe_per_batch: Option<usize>,
    /// Estimated network evaluations per plan.
    pub nfe_per_plan: Option<usize>,
    /// Latency p50 (ms).
    pub p50_ms: Option<f64>,
    /// Latency p95 (ms).
    pub p95_ms: Option<f64>,
    /// Peak RSS over this configuration's plans (MiB).
    pub peak_rss_mib: Option<f64>,
    /// Share of plans the planner emitted as feasible (its proxies, goal and settle).
    pub feasible_claimed: f64,
    /// Share with the goal met on the true meshes (`None` without a truth).
    pub goal_success: Option<f64>,
    /// Share physically valid on the truth.
    pub physical_validity: Option<f64>,
    /// Share goal met and physically valid on the truth.
    pub joint_success: Option<f64>,
    /// Every plan's latency (ms), run order.
    pub latencies_ms: Vec<f64>,
}

/// One target and whether it was met.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TargetCheck {
    /// What is measured.
    pub what: String,
    /// The measured value, formatted.
    pub measured: String,
    /// The target, formatted.
    pub target: String,
    /// Met (`None` when not measured).
    pub met: Option<bool>,
}

/// Everything a benchmark run measured.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct BenchReport {
    /// Settings.
    pub settings: BenchSettings,
    /// The hot-path scene, in words.
    pub micro_scene: String,
    /// The end-to-end workload, in words.
    pub workload: String,
    /// End-to-end (scene seed or name, goal) pairs, run order.
    pub episodes: Vec<(String, String)>,
    /// Hot-path timings, [`HOT_PATHS`] order.
    pub timings: Vec<TimingRow>,
    /// End-to-end configurations.
    pub end_to_end: Vec<EndToEndRow>,
    /// p50 of full-T DDPM over p50 of the default configuration.
    pub speedup: Option<f64>,
    /// Targets.
    pub targets: Vec<TargetCheck>,
    /// Skipped parts and caveats.
    pub notes: Vec<String>,
    /// Logical CPUs seen by the process.
    pub cpus: usize,
    /// Wall time of the whole run (s).
    pub seconds: f64,
}

/// A planning problem of the end-to-end runs.
enum Problem {
    /// A scene with a truth and its name: planned and judged by `harness::run_episode`.
    Judged(Episode, String),
    /// A scene without a truth: planned only.
    Plain { scene: Scene, name: String, goal: String },
}

impl Problem {
    fn scene(&self) -> &Scene {
        match self {
            Problem::Judged(e, _) => &e.scene.scene,
            Problem::Plain { scene, .. } => scene,
        }
    }

    fn goal(&self) -> &str {
        match self {
            Problem::Judged(e, _) => &e.goal.text,
            Problem::Plain { goal, .. } => goal,
        }
    }

    fn name(&self) -> String {
        match self {
            Problem::Judged(_, name) | Problem::Plain { name, .. } => name.clone(),
        }
    }
}

/// A goal of exactly `relations` relations for `scene` that parses as intended, drawn from
/// goal seeds derived from `seed` (`harness::episodes` uses the first of them).
pub fn goal_with_relations(scene: &TruthScene, seed: u64, relations: usize) -> Option<GeneratedGoal> {
    (0..GOAL_TRIES).find_map(|k| {
        let mut rng = crate::sim::rng_for(seed ^ GOAL_SEED_SALT ^ k.wrapping_mul(0x9E37_79B9_7F4A_7C15));
        generate_goal(&mut rng, scene, seed).ok().filter(|g| g.relations.len() == relations && g.parses_as_intended)
    })
}

/// `count` generated episodes of `objects` objects with `relations`-relation goals, from
/// scene seed `seed_base` upwards (seeds without such a goal are passed over).
pub fn bench_episodes(seed_base: u64, count: usize, objects: usize, relations: usize) -> Result<Vec<Episode>, EvalError> {
    let mut out = Vec::with_capacity(count);
    let mut last_error = String::from("no goal of the wanted size");
    for seed in seed_base..seed_base + 8 * count as u64 + 8 {
        if out.len() == count {
            break;
        }
        match GeneratedScene::generate(seed, objects) {
            Ok(scene) => match goal_with_relations(&scene.judge, seed, relations) {
                Some(goal) => out.push(Episode { scene, goal }),
                None => last_error = format!("scene {seed}: no {relations}-relation goal in {GOAL_TRIES} draws"),
            },
            Err(e) => last_error = e.to_string(),
        }
    }
    if out.len() < count {
        return Err(EvalError::Config(format!("only {} of {count} benchmark scenes could be made ({last_error})", out.len())));
    }
    Ok(out)
}

/// The `--scene` problem: with a truth, judged (goal given or generated); without, planned only.
fn file_problem(settings: &BenchSettings, path: &std::path::Path) -> Result<Problem, EvalError> {
    let scene = crate::scene::read_ply(path).map_err(|e| EvalError::Plan(e.into()))?;
    let name = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "scene".into());
    let truth = match &settings.truth {
        Some(t) => Some(Truth::read_json(t)?),
        None => None,
    };
    match (truth, &settings.goal) {
        (Some(truth), goal) => {
            let judge = TruthScene::new(&truth)?;
            let goal = match goal {
                Some(text) => {
                    let relations = parse_goal(&scene, text)?.relations;
                    GeneratedGoal { text: text.clone(), relations, parses_as_intended: true, witness_moved: Vec::new() }
                }
                None => goal_with_relations(&judge, truth.seed, BENCH_GOAL_RELATIONS)
                    .ok_or_else(|| EvalError::Goal(format!("no {BENCH_GOAL_RELATIONS}-relation goal found for {}; give a goal", path.display())))?,
            };
            Ok(Problem::Judged(Episode { scene: GeneratedScene { seed: truth.seed, scene, truth, judge }, goal }, name))
        }
        (None, Some(goal)) => Ok(Problem::Plain { scene, name, goal: goal.clone() }),
        (None, None) => Err(EvalError::Config(format!("{} has no truth sidecar to draw a goal from: give a goal", path.display()))),
    }
}

/// Resets the process's peak RSS (`VmHWM`) to its current RSS; false where not allowed.
pub fn reset_peak_rss() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

/// Times `f`: `warmup` untimed calls, then `reps` timed repetitions of `inner` calls each.
/// `items` per call gives a throughput in `unit`.
fn measure<T>(
    name: &str,
    what: String,
    (warmup, reps, inner): (usize, usize, usize),
    items: Option<(f64, &str)>,
    mut f: impl FnMut() -> Result<T, EvalError>,
) -> Result<TimingRow, EvalError> {
    let inner = inner.max(1);
    for _ in 0..warmup {
        std::hint::black_box(f()?);
    }
    let mut ms = Vec::with_capacity(reps);
    for _ in 0..reps.max(1) {
        let t = Instant::now();
        for _ in 0..inner {
            std::hint::black_box(f()?);
        }
        ms.push(t.elapsed().as_secs_f64() * 1e3 / inner as f64);
    }
    let median_ms = quantile(&ms, 0.5).unwrap_or(f64::NAN);
    Ok(TimingRow {
        name: name.to_string(),
        what,
        reps: ms.len(),
        median_ms,
        p95_ms: quantile(&ms, 0.95).unwrap_or(f64::NAN),
        min_ms: ms.iter().copied().fold(f64::INFINITY, f64::min),
        throughput: items.map(|(n, _)| n / (median_ms.max(1e-9) / 1e3)),
        unit: items.map(|(_, u)| u.to_string()),
    })
}

fn sampler_error(e: impl std::fmt::Display) -> EvalError {
    EvalError::Plan(PlanError::Sampler(e.to_string()))
}

/// Seeded standard-normal `[b, n, 9]` on `device`.
fn normal(b: usize, n: usize, seed: u64, device: &Device) -> Tensor<3> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let v: Vec<f32> = (0..b * n * 9).map(|_| StandardNormal.sample(&mut rng)).collect();
    Tensor::from_data(TensorData::new(v, [b, n, 9]), device)
}

/// Denoiser level and x0 parameterisation at mid noise for `objective`.
fn mid_level(objective: Objective, train_steps: usize) -> (f64, Param) {
    match objective {
        Objective::Ddpm => {
            let t = (train_steps / 2).max(1);
            (t as f64, Param::Eps { alpha_bar: CosineSchedule::new(train_steps.max(1)).alpha_bar(t) })
        }
        Objective::Flow => (0.5, Param::Velocity { t: 0.5 }),
    }
}

/// Goal sentences over the scene's labels (every ordered pair, six relations), cycled to `count`.
fn sentences(labels: &[String], goal: &str, count: usize) -> Vec<String> {
    let kinds = [RelationKind::LeftOf, RelationKind::RightOf, RelationKind::InFrontOf, RelationKind::Behind, RelationKind::NextTo, RelationKind::FarFrom];
    let mut base = Vec::new();
    for (i, a) in labels.iter().enumerate() {
        for (j, b) in labels.iter().enumerate() {
            if i != j {
                for k in kinds {
                    base.push(phrase_goal(&[Relation::new(k, &[a.as_str(), b.as_str()])], base.len() % 2 == 0));
                }
            }
        }
    }
    if base.is_empty() {
        base.push(goal.to_string());
    }
    base.iter().cycle().take(count).cloned().collect()
}

/// Runs the hot paths on `scene` / `goal_text` with the default planner configuration `pc`.
fn hot_paths(settings: &BenchSettings, pc: &PlannerConfig, scene: &Scene, goal_text: &str, notes: &mut Vec<String>, tick: &dyn Fn(&str)) -> Result<Vec<TimingRow>, EvalError> {
    let b = settings.samples;
    let timing = (settings.warmup, settings.reps, 1);
    let mut rows = Vec::new();
    let goal = parse_goal(scene, goal_text)?;
    let moved = moved_labels(scene, &goal, None)?;

    // Shape encoding: the scene's network inputs, then one encode of them.
    tick("scene_prep");
    let planner = Planner::load(pc)?;
    let plain = BoundScene::new(scene, &moved, planner.models(), pc.seed, false)?;
    let cpu = Device::flex();
    let (model, mcfg) = load_model_on(&pc.model, &cpu)?;
    let n = plain.labels.len();
    rows.push(measure("scene_prep", format!("plan::network_scene: {n} objects to {} points, {} env patches (CPU)", mcfg.points_per_object, mcfg.env_patches), timing, None, || {
        Ok(network_scene(scene, &plain.scene_model, &mcfg, pc.seed)?)
    })?);
    tick("shape_encoding");
    let batch = SceneBatch::new(&[&plain.prepared], &[plain.moved.as_slice()], &mcfg, &cpu)?;
    rows.push(measure("shape_encoding", format!("PoseModel::encode of one scene ({n} object clouds + env patches)"), timing, Some((1.0, "scenes/s")), || {
        let enc = model.encode(&batch);
        Ok(enc.object_tokens.into_data())
    })?);

    // One denoiser call for b candidates (no autodiff).
    tick("denoiser_call");
    let (level, param) = mid_level(plain.denoiser.objective(), plain.denoiser.train_steps());
    let x = normal(b, n, pc.seed, &plain.device);
    let lv = Tensor::<1>::full([b], level as f32, &plain.device);
    rows.push(measure("denoiser_call", format!("SceneDenoiser::predict, {b} candidates x {n} objects"), timing, Some((b as f64, "candidates/s")), || {
        Ok(plain.denoiser.predict(x.clone(), lv.clone()).into_data())
    })?);

    // One guided prediction (Universal Guidance, relational loss) on the autodiff device.
    tick("guided_step");
    let guided = BoundScene::new(scene, &moved, planner.models(), pc.seed, true)?;
    let norm = &guided.prepared.normalizer;
    let loss = RelationalLoss::new(&goal, &guided.labels, &guided.local_points, &guided.scene_model.env.boards, norm.center, norm.half_extent).map_err(PlanError::from)?;
    let hold = Hold::new(&guided.moved, &guided.prepared.observed_poses, b, &guided.device).map_err(sampler_error)?;
    let z = hold.apply(normal(b, n, pc.seed, &guided.device));
    let glv = Tensor::<1>::full([b], level as f32, &guided.device);
    let gc = &pc.guidance_config;
    let what = format!(
        "guided_prediction, {b} candidates, {} relations: forward s0={} + {} backward steps",
        goal.relations.len(),
        gc.forward_scale,
        gc.backward_steps
    );
    rows.push(measure("guided_step", what, timing, Some((b as f64, "candidates/s")), || {
        let gp = guided_prediction(&guided.denoiser, z.clone(), glv.clone(), param, Some(Guidance { config: gc, loss: &loss }), Some(&hold));
        gp.x0.try_into_vec_as::<f32>().map_err(|e| sampler_error(format!("{e:?}")))
    })?);

    // Physics: every object moved, candidates from the unguided prior.
    tick("physics_checks");
    let all = scene.object_labels();
    let prior = BoundScene::new(scene, &all, planner.models(), pc.seed, false)?;
    let (x0, _) = prior.draw(pc, pc.seed, None)?;
    let sm = &prior.scene_model;
    let candidates: Vec<Vec<Matrix4<f32>>> = (0..b)
        .map(|c| {
            let full = prior.transforms(&x0, c);
            sm.moved.iter().filter_map(|&i| full.get(i).copied()).collect()
        })
        .collect();
    let checks = || {
        let projected: Vec<Vec<Matrix4<f32>>> = candidates.iter().map(|c| rest_on_support(sm, c).transforms).collect();
        check_candidates(sm, &projected)
    };
    rows.push(measure("physics_checks", format!("rest_on_support + check_candidates, {b} candidates, all {n} objects moved"), timing, Some((b as f64, "candidates/s")), || Ok(checks()))?);
    tick("settle");
    let reports = checks();
    let pick = reports.iter().position(|r| r.passed).unwrap_or(0);
    match reports.get(pick) {
        Some(r) => {
            let passed = r.passed;
            let ts = r.transforms.clone();
            let row = measure("settle", format!("rapier3d settle of one candidate ({n} objects moved, {})", if passed { "one that passed the checks" } else { "none passed the checks" }), timing, None, || Ok(settle_candidate(sm, &ts)?));
            match row {
                Ok(row) => rows.push(row),
                Err(e) => notes.push(format!("settle not timed: {e}")),
            }
        }
        None => notes.push("settle not timed: no candidate".into()),
    }

    tick("goal_parse");
    rows.push(measure("goal_parse", format!("plan::parse_goal of {goal_text:?}"), (settings.warmup, settings.reps, PARSE_INNER), Some((1.0, "goals/s")), || Ok(parse_goal(scene, goal_text)?))?);

    // MiniLM.
    tick("minilm");
    match SentenceEncoder::load(&settings.minilm) {
        Ok(encoder) => {
            let texts = sentences(&scene.object_labels(), goal_text, settings.sentences.max(1));
            let refs: Vec<&str> = texts.iter().map(|s| s.as_str()).collect();
            let k = refs.len();
            let enc_err = |e: SentenceError| EvalError::Config(format!("sentence encoder: {e}"));
            rows.push(measure("minilm_batch", format!("SentenceEncoder::encode of {k} goal sentences"), timing, Some((k as f64, "sentences/s")), || encoder.encode(&refs).map_err(enc_err))?);
            rows.push(measure("minilm_one", format!("SentenceEncoder::encode_one of {goal_text:?}"), timing, Some((1.0, "goals/s")), || encoder.encode_one(goal_text).map_err(enc_err))?);
        }
        Err(SentenceError::Missing(p)) => notes.push(format!("MiniLM skipped: {} not found (scripts/fetch-models.sh fetches it)", p.display())),
        Err(e) => notes.push(format!("MiniLM skipped: {e}")),
    }
    Ok(rows)
}

fn describe_sampler(cfg: &NamedConfig) -> String {
    let Method::Planner(pc) = &cfg.method else { return cfg.name.clone() };
    let sampler = match pc.sampler.kind {
        SamplerKind::Ddpm => format!("DDPM full T={}", cfg.steps),
        SamplerKind::Ddim => format!("DDIM-{}", pc.sampler.steps),
        SamplerKind::FlowEuler => format!("flow Euler-{}", pc.sampler.steps),
        SamplerKind::FlowHeun => format!("flow Heun-{}", pc.sampler.steps),
    };
    let g = &pc.guidance_config;
    format!("{sampler}, {:?} UG k={} m={}, {} cand.{}", pc.guidance, g.recurrence, g.backward_steps, pc.samples, if pc.settle { ", settle" } else { "" })
}

/// Plans every problem once per run with `cfg` (planner seed `seed + i` for run `i`).
fn end_to_end(cfg: &NamedConfig, problems: &[Problem], runs: usize, seed: u64, tick: &dyn Fn(&str)) -> EndToEndRow {
    reset_peak_rss();
    let mut judged: Vec<EpisodeResult> = Vec::new();
    let mut latencies = Vec::with_capacity(runs);
    let (mut feasible, mut errors) = (0usize, 0usize);
    for i in 0..runs {
        tick(&cfg.name);
        let Some(problem) = problems.get(i % problems.len().max(1)) else { break };
        let mut c = cfg.clone();
        if let Method::Planner(pc) = &mut c.method {
            pc.seed = seed + i as u64;
        }
        match (problem, &c.method) {
            (Problem::Judged(ep, _), _) => {
                let r = run_episode(&c, ep);
                latencies.push(r.latency_ms);
                feasible += r.feasible as usize;
                errors += r.error.is_some() as usize;
                judged.push(r);
            }
            (Problem::Plain { scene, name, goal }, Method::Planner(pc)) => {
                let t0 = Instant::now();
                let out = plan(scene, name, goal, pc);
                latencies.push(t0.elapsed().as_secs_f64() * 1e3);
                match out {
                    Ok(p) => feasible += p.output.feasible as usize,
                    Err(_) => errors += 1,
                }
            }
            (Problem::Plain { .. }, Method::Optimisation(_)) => errors += 1,
        }
    }
    let n = latencies.len();
    let truth = (!judged.is_empty() && judged.len() == n).then(|| summarise(cfg, &judged));
    EndToEndRow {
        name: cfg.name.clone(),
        sampler: describe_sampler(cfg),
        runs: n,
        errors,
        nfe_per_batch: cfg.nfe_per_batch,
        nfe_per_plan: cfg.nfe_per_plan,
        p50_ms: quantile(&latencies, 0.5),
        p95_ms: quantile(&latencies, 0.95),
        peak_rss_mib: peak_rss_mib(),
        feasible_claimed: if n == 0 { 0.0 } else { feasible as f64 / n as f64 },
        goal_success: truth.as_ref().map(|s| s.goal_success),
        physical_validity: truth.as_ref().map(|s| s.physical_validity),
        joint_success: truth.as_ref().map(|s| s.joint_success),
        latencies_ms: latencies,
    }
}

fn target_rows(report: &BenchReport) -> Vec<TargetCheck> {
    let mut out = Vec::new();
    let row = |what: &str, v: Option<f64>, fmt: &dyn Fn(f64) -> String, target: String, ok: &dyn Fn(f64) -> bool| TargetCheck {
        what: what.to_string(),
        measured: v.map(fmt).unwrap_or_else(|| "not measured".into()),
        target,
        met: v.map(ok),
    };
    let def = report.end_to_end.iter().find(|r| r.name == "default");
    let full = report.end_to_end.iter().find(|r| r.name == RESEARCH_BASELINE_NAME);
    out.push(row("end to end p50, default", def.and_then(|r| r.p50_ms), &|v| format!("{v:.0} ms"), format!("<= {:.0} ms", targets::E2E_P50_MS), &|v| v <= targets::E2E_P50_MS));
    out.push(row("peak RSS, default", def.and_then(|r| r.peak_rss_mib), &|v| format!("{v:.0} MiB"), format!("<= {:.0} MiB", targets::PEAK_RSS_MIB), &|v| v <= targets::PEAK_RSS_MIB));
    out.push(row("speed-up over full-T DDPM + UG (p50)", report.speedup, &|v| format!("{v:.1}x"), format!(">= {:.0}x", targets::SPEEDUP), &|v| v >= targets::SPEEDUP));
    let joint = match (def.and_then(|r| r.joint_success), full.and_then(|r| r.joint_success)) {
        (Some(a), Some(b)) => Some(a - b),
        _ => None,
    };
    out.push(row("joint success, default minus full-T", joint, &|v| format!("{:+.0} points", 100.0 * v), "no loss (>= 0)".into(), &|v| v >= 0.0));
    let t = |name: &str| report.timings.iter().find(|r| r.name == name);
    out.push(row("MiniLM batched", t("minilm_batch").and_then(|r| r.throughput), &|v| format!("{v:.0} sentences/s"), format!(">= {:.0} sentences/s", targets::MINILM_SENTENCES_PER_S), &|v| v >= targets::MINILM_SENTENCES_PER_S));
    out.push(row("MiniLM one goal (median)", t("minilm_one").map(|r| r.median_ms), &|v| format!("{v:.1} ms"), format!("<= {:.0} ms", targets::MINILM_ONE_MS), &|v| v <= targets::MINILM_ONE_MS));
    out
}

/// Runs the whole benchmark (see the module docs).
pub fn run_bench(settings: &BenchSettings) -> Result<BenchReport, EvalError> {
    let t0 = Instant::now();
    if settings.reps == 0 || settings.runs == 0 || settings.samples == 0 {
        return Err(EvalError::Config("the numbers of repetitions, runs and samples must be at least 1".into()));
    }
    let model_config = crate::model::io::load_config(&settings.model)?;
    let eval_settings = EvalSettings {
        ddpm_model: settings.model.clone(),
        flow_model: settings.model.clone(),
        samples: settings.samples,
        seed: settings.seed,
        progress: false,
        ..EvalSettings::default()
    };
    let mut configs = vec![planner_config("default", "default", default_config(&eval_settings))];
    let mut notes = Vec::new();
    if settings.full_ddpm {
        if model_config.objective == Objective::Ddpm {
            configs.push(research_baseline(&eval_settings));
        } else {
            notes.push(format!("full-T DDPM skipped: {} is a {:?} model", settings.model.display(), model_config.objective));
        }
    }

    let show = settings.progress;
    if show {
        eprintln!("bench: preparing scenes and goals…");
    }
    let (problems, workload) = match &settings.scene {
        Some(path) => {
            let p = file_problem(settings, path)?;
            let judged = matches!(p, Problem::Judged(..));
            let w = format!(
                "{} ({} objects), goal {:?}, {} runs with planner seeds {}..{}; {}",
                path.display(),
                p.scene().objects().count(),
                p.goal(),
                settings.runs,
                settings.seed,
                settings.seed + settings.runs as u64 - 1,
                if judged { "judged on its truth sidecar" } else { "no truth sidecar: only the planner's feasibility claim (proxies) is reported" }
            );
            (vec![p], w)
        }
        None => {
            let eps = bench_episodes(settings.seed_base, settings.runs, E2E_SCENE_OBJECTS, BENCH_GOAL_RELATIONS)?;
            let seeds: Vec<u64> = eps.iter().map(|e| e.scene.seed).collect();
            let w = format!(
                "{} generated held-out scenes of {E2E_SCENE_OBJECTS} objects (seeds {:?}), one {BENCH_GOAL_RELATIONS}-relation goal each, planner seeds {}..{}; judged on the truth",
                eps.len(),
                seeds,
                settings.seed,
                settings.seed + settings.runs as u64 - 1
            );
            (eps.into_iter().map(|e| { let name = format!("gen-{}", e.scene.seed); Problem::Judged(e, name) }).collect(), w)
        }
    };
    let micro = match &settings.scene {
        Some(_) => None,
        None => bench_episodes(settings.seed_base + MICRO_SEED_OFFSET, 1, MICRO_SCENE_OBJECTS, BENCH_GOAL_RELATIONS)?.into_iter().next(),
    };
    let (micro_scene, micro_goal, micro_name) = match (&micro, problems.first()) {
        (Some(ep), _) => (&ep.scene.scene, ep.goal.text.clone(), format!("gen-{}", ep.scene.seed)),
        (None, Some(p)) => (p.scene(), p.goal().to_string(), p.name()),
        (None, None) => return Err(EvalError::Config("no benchmark scene".into())),
    };

    let steps = configs.len() * settings.runs + HOT_PATHS.len() - 1;
    let progress = bar(steps as u64, "bench", show);
    let tick = |what: &str| {
        progress.set_message(what.to_string());
        progress.inc(1);
    };
    if !reset_peak_rss() {
        notes.push("peak RSS is cumulative over the process (/proc/self/clear_refs not writable)".into());
    }
    let end_to_end: Vec<EndToEndRow> = configs.iter().map(|c| end_to_end(c, &problems, settings.runs, settings.seed, &tick)).collect();
    let default_pc = match &configs[0].method {
        Method::Planner(pc) => pc.clone(),
        Method::Optimisation(_) => default_config(&eval_settings),
    };
    let timings = hot_paths(settings, &default_pc, micro_scene, &micro_goal, &mut notes, &tick)?;
    progress.finish_and_clear();

    let p50 = |name: &str| end_to_end.iter().find(|r| r.name == name).and_then(|r| r.p50_ms);
    let speedup = match (p50(RESEARCH_BASELINE_NAME), p50("default")) {
        (Some(full), Some(def)) => Some(full / def.max(1e-9)),
        _ => None,
    };
    if end_to_end.iter().any(|r| r.errors > 0) {
        notes.push("some plans returned an error (counted as failures; see the JSON)".into());
    }
    notes.push("NFE are the harness's estimates (steps x recurrence per candidate batch; x candidates per plan); every guided evaluation also back-propagates through the network".into());
    let mut report = BenchReport {
        settings: settings.clone(),
        micro_scene: format!("{micro_name} ({} objects), goal {micro_goal:?}", micro_scene.objects().count()),
        workload,
        episodes: problems.iter().map(|p| (p.name(), p.goal().to_string())).collect(),
        timings,
        end_to_end,
        speedup,
        targets: Vec::new(),
        notes,
        cpus: std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
        seconds: 0.0,
    };
    report.targets = target_rows(&report);
    report.seconds = t0.elapsed().as_secs_f64();
    Ok(report)
}

fn opt(v: Option<f64>, f: impl Fn(f64) -> String) -> String {
    v.map(f).unwrap_or_else(|| "–".into())
}

fn pct(v: f64) -> String {
    format!("{:.0}%", 100.0 * v)
}

/// The report as Markdown (also what `rearrange bench` prints).
pub fn bench_markdown(r: &BenchReport) -> String {
    let mut s = format!(
        "Benchmark ({} CPUs, {:.0} s). Model `{}`. Hot paths on {}: {} warm-up + {} timed calls each.\n\n",
        r.cpus,
        r.seconds,
        r.settings.model.display(),
        r.micro_scene,
        r.settings.warmup,
        r.settings.reps
    );
    s.push_str("| hot path | one call | median ms | p95 ms | min ms | throughput |\n|---|---|---|---|---|---|\n");
    for t in &r.timings {
        let thr = match (t.throughput, &t.unit) {
            (Some(v), Some(u)) => format!("{v:.1} {u}"),
            _ => "–".into(),
        };
        s.push_str(&format!("| {} | {} | {:.3} | {:.3} | {:.3} | {} |\n", t.name, t.what, t.median_ms, t.p95_ms, t.min_ms, thr));
    }
    s.push_str(&format!("\nEnd to end: {}.\n\n", r.workload));
    s.push_str("| config | sampler | runs | NFE/batch (est.) | NFE/plan (est.) | p50 ms | p95 ms | peak RSS MiB | emitted feasible | goal (truth) | valid (truth) | joint (truth) | errors |\n");
    s.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for e in &r.end_to_end {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            e.name,
            e.sampler,
            e.runs,
            e.nfe_per_batch.map(|v| v.to_string()).unwrap_or_else(|| "–".into()),
            e.nfe_per_plan.map(|v| v.to_string()).unwrap_or_else(|| "–".into()),
            opt(e.p50_ms, |v| format!("{v:.0}")),
            opt(e.p95_ms, |v| format!("{v:.0}")),
            opt(e.peak_rss_mib, |v| format!("{v:.0}")),
            pct(e.feasible_claimed),
            opt(e.goal_success, pct),
            opt(e.physical_validity, pct),
            opt(e.joint_success, pct),
            e.errors
        ));
    }
    if let Some(x) = r.speedup {
        s.push_str(&format!("\nSpeed-up of the default configuration over full-T DDPM with Universal Guidance (p50 ratio): {x:.1}x\n"));
    }
    s.push_str("\n| target | measured | wanted | met |\n|---|---|---|---|\n");
    for t in &r.targets {
        let met = match t.met {
            Some(true) => "yes",
            Some(false) => "**no**",
            None => "–",
        };
        s.push_str(&format!("| {} | {} | {} | {} |\n", t.what, t.measured, t.target, met));
    }
    if !r.notes.is_empty() {
        s.push('\n');
        for n in &r.notes {
            s.push_str(&format!("- {n}\n"));
        }
    }
    s
}

#[cfg(test)]
mod tests;
