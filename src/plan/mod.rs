//! The planning pipeline: scene + goal → ranked, physically checked transforms.
//!
//! [`Planner::load`] reads the weights once; [`Planner::plan`] then runs the stages, each a
//! function or type of its own and none with math of its own:
//!
//! 1. parse and ground the goal, and choose what moves ([`goal`]);
//! 2. perceive the scene (collision proxies, shelf boards and walls) and bind the network to
//!    it ([`bind`]);
//! 3. build the goal's losses ([`GoalScore`]: relational, or the text loss with sbert);
//! 4. draw guided candidates (`diffusion`, `guidance`), project them onto their supports and
//!    check them exactly (`physics`), judge the goal on the checked geometry (`relations`),
//!    all into one [`CandidatePool`];
//! 5. rank the pool and settle the best candidates ([`Choice`]); while none is feasible, draw
//!    another round (up to [`PlannerConfig::retry_rounds`]);
//! 6. report the chosen plan and its alternatives ([`output`]).

pub mod bind;
pub mod choose;
pub mod config;
pub mod goal;
pub mod output;
pub mod pool;

pub use bind::{network_scene, BoundScene, LoadedModels};
pub use choose::Choice;
pub use config::{default_sampler_for, round_seed, GuidanceMode, PlanOptions, PlannerConfig, PoseExpert, DEFAULT_MODEL, DEFAULT_PLAN_STEPS, DEFAULT_RETRY_ROUNDS, DEFAULT_SAMPLES, PLAN_SPACING, SETTLE_TRIES};
pub use goal::{check_levels, moved_labels, parse_goal, parse_goal_grounded, MAX_GOAL_BYTES};
pub use output::{CandidateCounts, ChecksOutcome, ObjectOutcome, PlanOutput, RelationOutcome, PLAN_VERSION};
pub use pool::{project_and_check, CandidatePool, GoalScore};

use crate::sampler::Trace;
use crate::geometry::pose::observed_to_target;
use crate::geometry::Point;
use crate::language::grounding::GroundedGoal;
use crate::language::{Goal, LanguageError};
use crate::model::sentence::SentenceEncoder;
use crate::model::{ModelError, PoseNormalizer, PreparedScene};
use crate::perception::ShelfFrame;
use crate::physics::{CheckReport, PhysicsError};
use crate::relations::{RelationError, RelationalLoss};
use crate::scene::{Scene, SceneError};
use crate::textmap::{load_text_map, TextGoalLoss, TextMapConfig, TextMapper};
use burn::tensor::Device;
use nalgebra::Matrix4;
use std::collections::BTreeMap;
use std::time::Instant;
use thiserror::Error;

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
    /// The shelf frame could not be found from the points.
    #[error("shelf frame: {0}")]
    Frame(#[from] crate::perception::FrameError),
    #[error("sampler: {0}")]
    Sampler(String),
    #[error("{0}")]
    Config(String),
    /// The goal does not hold and every object it relates is one the goal says stays.
    #[error("the goal does not hold, and every object it relates stays where it is ({})", .0.join(", "))]
    NothingMayMove(Vec<String>),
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
    /// Per-step sampler record of the first round's candidates, when [`PlannerConfig::trace`].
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
    pub normalizer: PoseNormalizer,
    /// Observed centroid of each object, scene object order.
    pub centroids: Vec<Point>,
    /// Whether the sampler moved each object, scene object order.
    pub moved: Vec<bool>,
    /// The shelf frame the plan was made in: `candidates`, `centroids` and `normalizer` are in
    /// it, `output`'s transforms in the input's frame.
    pub frame: ShelfFrame,
    /// Labels of the moved objects that the chosen candidate rests on a side the camera did not
    /// see ([`crate::perception::ObjectProxy::rests_on_seen_side`]); for diagnosing claims.
    pub unseen_rests: Vec<String>,
}

impl Plan {
    /// Transform (docs/architecture.md contract) of object `i` at normalised 9-D pose `v`
    /// (e.g. a trace entry); the identity for a fixed object or an out-of-range index.
    pub fn pose_transform(&self, v: &[f32], i: usize) -> Matrix4<f32> {
        let (Some(true), Some(c), Ok(v)) = (self.moved.get(i).copied(), self.centroids.get(i), <[f32; 9]>::try_from(v)) else {
            return Matrix4::identity();
        };
        let pose = self.normalizer.to_world(&v);
        observed_to_target(c, &pose.rotation(), &Point::from(pose.translation()))
    }
}

/// The learned map ψ and the sentence encoder of sbert guidance, loaded once.
struct TextGuidance {
    encoder: std::sync::Arc<SentenceEncoder>,
    mapper: TextMapper,
    config: TextMapConfig,
}

/// The planner: weights loaded once, then any number of plans. This example runs as a test,
/// on the shipped model and scene:
///
/// ```
/// use rearrange::{read_ply, Planner, PlannerConfig};
/// let planner = Planner::load(&PlannerConfig::default())?;
/// let scene = read_ply("scenes/shelf.ply")?;
/// let plan = planner.plan(&scene, "mustard left of can")?;
/// assert!(plan.output.feasible);
/// assert_eq!(plan.output.objects.len(), scene.objects().count());
/// let moved: Vec<&str> = plan.output.objects.iter().filter(|o| o.moved).map(|o| o.label.as_str()).collect();
/// assert_eq!(moved, ["mustard_bottle"], "the goal's subject moves, the can stays");
/// // A plan reads back from its JSON (the contract types are serde types).
/// let json = serde_json::to_string(&plan.output)?;
/// let back: rearrange::PlanOutput = serde_json::from_str(&json)?;
/// assert_eq!((back.objects, back.relations), (plan.output.objects, plan.output.relations));
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub struct Planner {
    config: PlannerConfig,
    models: LoadedModels,
    text: Option<TextGuidance>,
}

/// Wall-clock time of the plan's stages (ms), for the plan JSON's `timing_ms`.
struct StageClock {
    start: Instant,
    lap: Instant,
    ms: BTreeMap<String, f64>,
}

impl StageClock {
    fn start() -> StageClock {
        let now = Instant::now();
        StageClock { start: now, lap: now, ms: BTreeMap::new() }
    }

    /// Adds the time since the last lap to `stage` (stages of retry rounds add up).
    fn lap(&mut self, stage: &str) {
        *self.ms.entry(stage.to_string()).or_insert(0.0) += self.lap.elapsed().as_secs_f64() * 1e3;
        self.lap = Instant::now();
    }

    fn finish(mut self) -> BTreeMap<String, f64> {
        self.ms.insert("total".to_string(), self.start.elapsed().as_secs_f64() * 1e3);
        self.ms
    }
}

impl Planner {
    /// Loads the weights of `config` (and, for sbert guidance, ψ and the sentence encoder).
    pub fn load(config: &PlannerConfig) -> Result<Planner, PlanError> {
        let models = LoadedModels::load(config, config.guides())?;
        let text = match config.guidance {
            GuidanceMode::Sbert => Some(TextGuidance::load(config, &Device::flex().autodiff())?),
            _ => None,
        };
        Ok(Planner { config: config.clone(), models, text })
    }

    /// The configuration the planner was loaded with.
    pub fn config(&self) -> &PlannerConfig {
        &self.config
    }

    /// The loaded network (and expert), e.g. to bind it to a scene with [`BoundScene::new`].
    pub fn models(&self) -> &LoadedModels {
        &self.models
    }

    /// Plans `goal_text` on `scene` (module docs: the stages). `output.scene` is left empty
    /// for the caller to name the scene.
    ///
    /// What moves: the objects the configuration names, else the goal's subjects ("the
    /// mustard" in "the mustard left of the can"), with the references and every other object
    /// fixed. Only when no feasible plan moves the subjects alone are the references moved
    /// too, and the plan lists them ([`PlanOutput::moved_references`]).
    pub fn plan(&self, scene: &Scene, goal_text: &str) -> Result<Plan, PlanError> {
        self.plan_configured(scene, goal_text, &self.config)
    }

    /// [`Planner::plan`] with per-plan `options` (seed, samples, ...) over the loaded
    /// configuration; the same options give the same plan as a planner loaded with them.
    pub fn plan_with(&self, scene: &Scene, goal_text: &str, options: &PlanOptions) -> Result<Plan, PlanError> {
        let config = options.apply(&self.config).map_err(PlanError::Config)?;
        self.plan_configured(scene, goal_text, &config)
    }

    /// [`Planner::plan`] under `config`, which differs from the loaded one only in
    /// [`PlanOptions`] fields: the scene is moved into its shelf frame, planned there, and the
    /// plan's transforms are brought back to the input's frame.
    fn plan_configured(&self, scene: &Scene, goal_text: &str, config: &PlannerConfig) -> Result<Plan, PlanError> {
        let start = Instant::now();
        scene.validate()?;
        let frame = ShelfFrame::estimate(scene, &config.frame)?;
        let frame_ms = start.elapsed().as_secs_f64() * 1e3;
        let mut plan = self.plan_in_shelf_frame(&frame.scene(scene), goal_text, config)?;
        let output = &mut plan.output;
        for o in output.objects.iter_mut().chain(output.alternatives.iter_mut().flatten()) {
            *o = o.in_input_frame(&frame, &scene.centroid_of(o.segment));
        }
        output.frame = Some(frame.outcome());
        output.timing_ms.insert("frame".to_string(), frame_ms);
        *output.timing_ms.entry("total".to_string()).or_insert(0.0) += frame_ms;
        plan.frame = frame;
        Ok(plan)
    }

    /// [`Planner::plan_configured`] on a scene in its shelf frame.
    fn plan_in_shelf_frame(&self, scene: &Scene, goal_text: &str, config: &PlannerConfig) -> Result<Plan, PlanError> {
        let mut clock = StageClock::start();
        let objects = scene.objects().count();
        if objects > crate::model::scene::MAX_OBJECTS {
            return Err(PlanError::Config(format!("the scene has {objects} object segments; the planner handles at most {} (the network's object budget)", crate::model::scene::MAX_OBJECTS)));
        }
        let grounded = parse_goal_grounded(scene, goal_text, &config.sentence_encoder)?;
        if let Some(requested) = config.move_labels.as_deref().filter(|r| !r.is_empty()) {
            if let Some(kept) = requested.iter().find(|r| grounded.goal.fixed.contains(r)) {
                return Err(PlanError::Config(format!("{kept} is to be moved, but the goal says it stays where it is")));
            }
            let moving = moved_labels(scene, &grounded.goal, Some(requested))?;
            return self.plan_moving(config, scene, goal_text, grounded, &moving, clock);
        }
        let subjects = goal_subjects(&grounded.goal);
        let named = moved_labels(scene, &grounded.goal, None)?;
        clock.lap("parse");
        let first = self.plan_moving(config, scene, goal_text, grounded.clone(), &subjects, clock)?;
        if first.output.feasible || named.len() == subjects.len() {
            return Ok(first);
        }
        let mut second = self.plan_moving(config, scene, goal_text, grounded, &named, StageClock::start())?;
        if !second.output.feasible {
            return Ok(first);
        }
        second.output.moved_references = named.into_iter().filter(|l| !subjects.contains(l)).collect();
        for (stage, ms) in &first.output.timing_ms {
            *second.output.timing_ms.entry(stage.clone()).or_insert(0.0) += ms;
        }
        Ok(second)
    }

    /// Plans the parsed goal moving the objects `moving` (labels), everything else fixed.
    fn plan_moving(&self, config: &PlannerConfig, scene: &Scene, goal_text: &str, grounded: GroundedGoal, moving: &[String], mut clock: StageClock) -> Result<Plan, PlanError> {
        let GroundedGoal { goal, resolutions } = grounded;
        clock.lap("parse");

        let guided = config.guides() && !goal.relations.is_empty();
        let bound = BoundScene::new(scene, moving, &self.models, config.seed, guided)?;
        clock.lap("prepare");
        let score = self.goal_score(&goal, goal_text, &bound, guided)?;
        clock.lap("goal_embedding");
        if let Some(pool) = CandidatePool::observed_if_met(&bound, &score)? {
            return Ok(zero_motion(config, scene, goal_text, goal, resolutions, &bound, pool, clock));
        }
        if moving.is_empty() {
            return Err(PlanError::NothingMayMove(goal.fixed.clone()));
        }

        let (mut pool, mut choice, mut trace, mut rounds) = (CandidatePool::default(), Choice::default(), None, 0);
        let feasible = loop {
            let (x0, round_trace) = bound.draw(config, round_seed(config.seed, rounds), score.guide())?;
            if rounds == 0 {
                trace = round_trace;
            }
            rounds += 1;
            clock.lap("sample");
            let checked = project_and_check(&bound.scene_model, &bound.moved_transforms(&x0, config.samples));
            clock.lap("checks");
            pool.add(checked, &bound, &score)?;
            let order = pool.ranking(score.by_text);
            clock.lap("rank");
            let last_round = rounds > config.retry_rounds;
            choice.update(&bound.scene_model, &pool, &order, score.by_text, config.settle, last_round)?;
            clock.lap("settle");
            let feasible = choice.feasible(&pool, config.settle);
            if feasible || last_round {
                break (feasible, order);
            }
        };
        let (feasible, order) = feasible;
        let output = output::describe(output::Described { scene, goal_text, goal: &goal, grounded: resolutions, config, pool: &pool, order: &order, choice: &choice, moved: &bound.moved, rounds, feasible, timing_ms: clock.finish() });
        let unseen_rests = output::unseen_rests(&bound.scene_model, &pool.full[choice.chosen]);
        let prepared = &bound.prepared;
        Ok(Plan { output, goal, trace, candidates: pool.full, reports: pool.reports, goal_met: pool.goal_met, chosen: choice.chosen, normalizer: prepared.normalizer, centroids: prepared.centroids.clone(), moved: bound.moved, frame: ShelfFrame::identity(), unseen_rests })
    }

    /// The goal's losses on the bound scene: relational always (it judges the relations), the
    /// text loss with sbert guidance.
    fn goal_score(&self, goal: &Goal, goal_text: &str, bound: &BoundScene, guided: bool) -> Result<GoalScore, PlanError> {
        let norm = &bound.prepared.normalizer;
        let relational = RelationalLoss::new(goal, &bound.labels, &bound.local_points, &bound.scene_model.env.boards, norm.center, norm.half_extent)?;
        let text = match (&self.text, guided) {
            (Some(t), true) => Some(t.loss(goal_text, &bound.prepared)?),
            _ => None,
        };
        Ok(GoalScore { relational, text, guided, by_text: self.config.guidance == GuidanceMode::Sbert })
    }
}

/// The plan of a goal that already holds: nothing moves, feasible, no candidate drawn.
#[allow(clippy::too_many_arguments)]
fn zero_motion(config: &PlannerConfig, scene: &Scene, goal_text: &str, goal: Goal, grounded: Vec<crate::language::grounding::Resolution>, bound: &BoundScene, pool: CandidatePool, mut clock: StageClock) -> Plan {
    clock.lap("checks");
    let unmoved = vec![false; bound.labels.len()];
    let choice = Choice::default();
    let mut output = output::describe(output::Described { scene, goal_text, goal: &goal, grounded, config, pool: &pool, order: &[0], choice: &choice, moved: &unmoved, rounds: 0, feasible: true, timing_ms: clock.finish() });
    output.candidates = CandidateCounts { rounds: 0, ..CandidateCounts::default() };
    output.already_met = true;
    let prepared = &bound.prepared;
    Plan { output, goal, trace: None, candidates: pool.full, reports: pool.reports, goal_met: pool.goal_met, chosen: 0, normalizer: prepared.normalizer, centroids: prepared.centroids.clone(), moved: unmoved, frame: ShelfFrame::identity(), unseen_rests: Vec::new() }
}


impl TextGuidance {
    fn load(config: &PlannerConfig, device: &Device) -> Result<TextGuidance, PlanError> {
        let encoder = SentenceEncoder::load_shared(&config.sentence_encoder).map_err(|e| PlanError::TextGuidance(e.to_string()))?;
        let (mapper, config) = load_text_map(&config.textmap, device).map_err(|e| PlanError::TextGuidance(e.to_string()))?;
        Ok(TextGuidance { encoder, mapper, config })
    }

    /// The sbert guidance loss of `goal_text` for the prepared scene.
    fn loss(&self, goal_text: &str, prepared: &PreparedScene) -> Result<TextGoalLoss, PlanError> {
        let embedding = self.encoder.encode_one(goal_text).map_err(|e| PlanError::TextGuidance(e.to_string()))?;
        TextGoalLoss::new(self.mapper.clone(), &self.config, &prepared.object_points, prepared.num_objects(), &embedding).map_err(|e| PlanError::TextGuidance(e.to_string()))
    }
}

/// The objects a goal is about: the first argument of each relation ("the mustard" of
/// `left_of(mustard, can)`), in order, each once; the other arguments are references. Where
/// the goal says a subject stays ([`Goal::fixed`]), that relation's references stand in for it.
pub fn goal_subjects(goal: &Goal) -> Vec<String> {
    let free = |a: &&String| !goal.fixed.contains(a);
    let mut out: Vec<String> = Vec::new();
    for r in &goal.relations {
        let movers: Vec<&String> = match r.args.first() {
            Some(a) if free(&a) => vec![a],
            _ => r.args.iter().filter(free).collect(),
        };
        for a in movers {
            if !out.contains(a) {
                out.push(a.clone());
            }
        }
    }
    out
}

/// Plans `goal_text` on `scene` with a planner loaded for this one plan, naming the scene
/// `scene_name` in the output. To plan more than once, load a [`Planner`] and reuse it.
pub fn plan(scene: &Scene, scene_name: &str, goal_text: &str, config: &PlannerConfig) -> Result<Plan, PlanError> {
    let mut plan = Planner::load(config)?.plan(scene, goal_text)?;
    plan.output.scene = scene_name.to_string();
    Ok(plan)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampler::SamplerConfig;
    use crate::model::ModelConfig;

    #[test]
    fn a_model_reading_completed_extents_is_given_the_plans_own_proxies() {
        let cfg = ModelConfig { train_steps: 6, ..ModelConfig::tiny() }.with_inputs(|i| i.completed_extents = true);
        let (_dir, path) = crate::model::io::tiny_model_file(&cfg, 3);
        let (scene, _) = crate::sim::generate_scene(11, 3).unwrap();
        let labels = scene.object_labels();
        let config = PlannerConfig { model: path, samples: 4, sampler: SamplerConfig { steps: 3, ..PlannerConfig::default().sampler }, ..PlannerConfig::default() };
        let planner = Planner::load(&config).unwrap();
        let p = BoundScene::new(&scene, &labels[..1], planner.models(), config.seed, false).unwrap();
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
        // A goal that does not already hold, so candidates are drawn.
        let out = ["top", "bottom"]
            .iter()
            .map(|level| planner.plan(&scene, &format!("put the {} on the {level} shelf", labels[0].replace('_', " "))).unwrap())
            .find(|p| !p.output.already_met)
            .expect("the object is on one board only");
        let c = &out.output.candidates;
        assert!((1..=1 + config.retry_rounds).contains(&c.rounds), "{c:?}");
        assert!(out.output.feasible || c.rounds == 1 + config.retry_rounds, "an infeasible plan draws every retry round: {c:?}");
        assert_eq!(c.sampled, 4 * c.rounds);
    }

    #[test]
    fn a_loaded_planner_gives_the_same_plan_twice_and_as_the_one_shot_entry() {
        let cfg = ModelConfig { train_steps: 6, ..ModelConfig::tiny() };
        let (_dir, path) = crate::model::io::tiny_model_file(&cfg, 3);
        let (scene, _) = crate::sim::generate_scene(12, 3).unwrap();
        let labels = scene.object_labels();
        let config = PlannerConfig { model: path, samples: 3, retry_rounds: 0, sampler: SamplerConfig { steps: 3, ..PlannerConfig::default().sampler }, ..PlannerConfig::default() };
        let goal = format!("the {} left of the {}", labels[0].replace('_', " "), labels[1].replace('_', " "));
        let planner = Planner::load(&config).unwrap();
        let strip = |p: &Plan| PlanOutput { timing_ms: BTreeMap::new(), scene: String::new(), ..p.output.clone() };
        let a = planner.plan(&scene, &goal).unwrap();
        let b = planner.plan(&scene, &goal).unwrap();
        let c = plan(&scene, "named", &goal, &config).unwrap();
        assert_eq!(strip(&a), strip(&b));
        assert_eq!(strip(&a), strip(&c));
        assert_eq!(c.output.scene, "named");
    }

    #[test]
    fn a_goals_subjects_are_the_first_arguments_of_its_relations() {
        use crate::language::{Relation, RelationKind, ShelfLevel};
        let goal = Goal {
            relations: vec![
                Relation::new(RelationKind::LeftOf, &["mustard", "can"]),
                Relation::new(RelationKind::Between, &["apple", "mustard", "can"]),
                Relation::on_shelf("mustard", ShelfLevel::TOP),
            ],
            ..Goal::default()
        };
        assert_eq!(goal_subjects(&goal), ["mustard", "apple"]);
        let kept = Goal { fixed: vec!["mustard".into()], ..goal };
        assert_eq!(goal_subjects(&kept), ["can", "apple"], "a subject that stays leaves its relation to the references");
    }

    #[test]
    fn zero_samples_is_a_config_error_that_names_no_flag() {
        let config = PlannerConfig { samples: 0, ..PlannerConfig::default() };
        let e = Planner::load(&config).err().expect("zero samples must be refused");
        assert!(matches!(e, PlanError::Config(_)), "{e}");
        assert!(!e.to_string().contains("--"), "{e}");
    }
}
