//! The real-scan suite: shelves of real scanned objects, built by a builder that is not the
//! training generator, seen by a sensor with real errors, judged on the scans themselves.
//!
//! What differs from the generator ([`crate::sim::generate_scene`]):
//! - **Shapes**: YCB scans ([`crate::catalog::scan`]). Odd seeds hold four scans of catalogue
//!   objects (whose labels the planner knows, but whose known shape is its procedural one);
//!   even seeds hold two of those and two leave-out scans that no training data and no
//!   catalogue holds.
//! - **Shelves**: 2-4 boards, 0.6-1.2 m wide, 0.28-0.45 m deep, board gaps 0.24-0.40 m.
//! - **Camera**: 0.5-1.4 m in front of the shelf, ±0.35 m to the side, its own height range.
//! - **Sensor**: [`SensorNoise::depth_camera`] (range-squared noise, grazing dropout, flying
//!   pixels, segmentation bleed).
//! - **Rest**: proposals are settled at [`REAL_SETTLE_DT`] (the generator uses
//!   [`crate::sim::place::GENERATOR_SETTLE_DT`]) and the objects keep the poses they came to
//!   rest in; an arrangement is used when a second settle from there moves nothing by more
//!   than [`TRUTH_REST_SHIFT_M`] or [`TRUTH_REST_TURN_DEG`] (the judge allows 1 cm and 5°).
//!
//! Goals, by seed: three in four are one horizontal relation from the default suite's witness
//! sampler ([`generate_goal_of`]), put in a public benchmark's sentence form, "Place the X to
//! the left of the Y on the shelf."; one in four is a stacking goal, "Place the X on top of
//! the Y.", for a random pair, judged possible when the builder can rest X on Y's top
//! ([`stack_witness`]). A possible stacking goal succeeds when the plan meets it and is truly
//! valid; an impossible one succeeds when the planner refuses it (no feasible claim).

use super::goals::{generate_goal_of, parses_as, GeneratedGoal};
use super::harness::{default_config, plan_episode, summarise, planner_config, ConfigSummary, EpisodeResult, EvalSettings, Episode};
use super::judge::{GeneratedScene, TruthScene};
use super::{EvalError, GOAL_SEED_SALT};
use crate::catalog::scan::ScanGroup;
use crate::catalog::{library, library_indices, ShapeSource};
use crate::language::RelationKind;
use crate::plan::Planner;
use crate::scene::MIN_OBJECT_POINTS;
use crate::sim::camera::{render, Camera, CameraConfig};
use crate::sim::place::{place_once, settle_placements, settle_to_rest};

use crate::sim::sensor::SensorNoise;
use crate::sim::shelf::{Shelf, SHELF_FRONT_X};
use crate::sim::{scene_and_truth, Observed};
use crate::geometry::Point;
use rand::seq::index::sample;
use rand::Rng;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// First scene seed of the real-scan suite (apart from the generated suites' seeds).
pub const REAL_SEED_BASE: u64 = 9_000_000;
/// Settle step (s) of the real-scan builder: 1/240 s.
pub const REAL_SETTLE_DT: f32 = 1.0 / 240.0;
/// The builder's truth is at rest when a settle from it moves no object further than this (m).
pub const TRUTH_REST_SHIFT_M: f32 = 0.005;
/// ... and turns none by more than this (degrees).
pub const TRUTH_REST_TURN_DEG: f32 = 2.5;
/// Objects per real-scan scene.
pub const REAL_SCENE_OBJECTS: usize = 4;
/// Salt of the builder's random choices.
const REAL_SALT: u64 = 0x5CA7_5CA7;
/// Shelf and arrangement attempts before a scene is given up.
const ATTEMPTS: usize = 12;

/// Horizontal relations a one-relation goal is drawn from.
const HORIZONTAL: [RelationKind; 4] = [RelationKind::LeftOf, RelationKind::RightOf, RelationKind::InFrontOf, RelationKind::Behind];

/// Whether real-scan scene `seed` gets a stacking goal (one pair of seeds in four, so that
/// scenes with and without leave-out objects get them alike).
pub fn has_stacking_goal(seed: u64) -> bool {
    (seed / 2) % 4 == 1
}

/// Rests tried per stacking witness (usable stable poses, most probable first) × yaws.
pub const STACK_RESTS: usize = 3;
/// Yaws tried per rest of a stacking witness.
pub const STACK_YAWS: usize = 2;

/// Whether object `a` of `scene` can rest on top of object `b` (indices): some usable rest of
/// `a` ([`STACK_RESTS`] most probable, [`STACK_YAWS`] yaws each), centred over `b`'s top and
/// released 1 mm above it, after a [`REAL_SETTLE_DT`] settle to rest is judged truly valid with
/// `on_top_of(a, b)` holding and `a` supported by `b`, by the same judge that grades the plans.
/// Returns the transform of `a` that does it.
pub fn stack_witness(scene: &TruthScene, a: usize, b: usize) -> Option<nalgebra::Matrix4<f32>> {
    use crate::sim::place::usable_pose;
    let pb = &scene.placed[b];
    let top_pts: Vec<Point> = pb.catalog().mesh.vertices.iter().map(|v| pb.pose * v).collect();
    let top = top_pts.iter().map(|p| p.z).fold(f32::NEG_INFINITY, f32::max);
    let near_top: Vec<&Point> = top_pts.iter().filter(|p| p.z > top - 0.01).collect();
    let cx = near_top.iter().map(|p| p.x).sum::<f32>() / near_top.len() as f32;
    let cy = near_top.iter().map(|p| p.y).sum::<f32>() / near_top.len() as f32;
    let obj = scene.placed[a].catalog();
    let relation = crate::language::Relation::new(RelationKind::OnTopOf, &[&scene.labels[a], &scene.labels[b]]);
    let mut rests: Vec<_> = obj.stable_poses.iter().filter(|p| usable_pose(p)).take(STACK_RESTS).collect();
    if rests.is_empty() {
        rests.extend(obj.stable_poses.first());
    }
    for rest in rests {
        for k in 0..STACK_YAWS {
            let yaw = nalgebra::UnitQuaternion::from_axis_angle(&nalgebra::Vector3::z_axis(), std::f32::consts::PI * k as f32 / STACK_YAWS as f32);
            let rot = yaw * nalgebra::UnitQuaternion::from_rotation_matrix(&rest.rotation);
            let mut witness = scene.placed.clone();
            witness[a].pose = crate::geometry::Iso::from_parts(nalgebra::Translation3::new(cx, cy, 0.0), rot);
            witness[a].pose.translation.vector.z = top - witness[a].lowest_z() + 0.001;
            let (_, rested) = settle_to_rest(&scene.shelf, &witness, REAL_SETTLE_DT);
            let t = (rested[a].pose * scene.placed[a].pose.inverse()).to_homogeneous();
            let mut transforms = scene.identity();
            transforms[a] = t;
            let v = super::judge::judge(scene, &transforms, std::slice::from_ref(&relation));
            // Resting on `b` itself (a bowl turned over an orange stands on the board).
            let on_b = v.objects[a].support == Some(super::judge::SupportKind::Object(scene.labels[b].clone()));
            if v.physically_valid && v.goal_met && on_b {
                return Some(t);
            }
        }
    }
    None
}

/// Whether real-scan scene `seed` holds leave-out objects (every even seed).
pub fn has_leave_out(seed: u64) -> bool {
    seed % 2 == 0
}

/// A random shelf in the real suite's ranges.
fn real_shelf<R: Rng + ?Sized>(rng: &mut R) -> Shelf {
    let boards = rng.random_range(2..=4usize);
    let thick = rng.random_range(0.018..0.026);
    let mut tops = vec![rng.random_range(0.04..0.12)];
    for _ in 1..boards {
        let last = tops[tops.len() - 1];
        tops.push(last + rng.random_range(0.24..0.40));
    }
    let top_panel = tops[tops.len() - 1] + rng.random_range(0.26..0.40);
    Shelf::build(rng.random_range(0.6..1.2), rng.random_range(0.28..0.45), &tops, thick, rng.random_range(0.015..0.022), true, Some(top_panel))
}

/// A camera in front of `shelf` in the real suite's ranges.
fn real_camera<R: Rng + ?Sized>(rng: &mut R, shelf: &Shelf, cfg: &CameraConfig) -> Camera {
    let (lo, hi) = shelf.bounds();
    let mid_z = (lo.z + hi.z) / 2.0;
    let d = rng.random_range(0.5..1.4) + 0.3 * (hi.z - lo.z);
    let pos = Point::new(SHELF_FRONT_X - d, rng.random_range(-0.35..0.35), mid_z + rng.random_range(-0.25..0.35));
    let target = Point::new(SHELF_FRONT_X + shelf.depth * rng.random_range(0.3..0.7), rng.random_range(-0.08..0.08), mid_z + rng.random_range(-0.08..0.08));
    Camera::look_at(pos, target, shelf, cfg.width, cfg.height)
}

/// The library indices a scene of `seed` draws from: catalogue scans, and leave-out scans.
fn pools() -> (Vec<usize>, Vec<usize>) {
    (library_indices(ShapeSource::Scan(ScanGroup::Catalogue)), library_indices(ShapeSource::Scan(ScanGroup::LeaveOut)))
}

/// Builds real-scan scene `seed` (deterministic by seed).
pub fn build_real_scene(seed: u64) -> Result<GeneratedScene, EvalError> {
    let mut rng = crate::sim::rng_for(seed ^ REAL_SALT);
    let (known, unseen) = pools();
    let cfg = CameraConfig { sensor: Some(SensorNoise::depth_camera()), ..CameraConfig::scene() };
    // The objects are drawn once per seed: redrawing them on a failed attempt would leave out
    // the objects that are hard to bring to rest (balls), and the suite would not see them.
    let mut objects: Vec<usize> = if has_leave_out(seed) {
        let mut o: Vec<usize> = sample(&mut rng, known.len(), 2).into_iter().map(|i| known[i]).collect();
        o.extend(sample(&mut rng, unseen.len(), 2).into_iter().map(|i| unseen[i]));
        o
    } else {
        sample(&mut rng, known.len(), REAL_SCENE_OBJECTS).into_iter().map(|i| known[i]).collect()
    };
    objects.sort();
    for _ in 0..ATTEMPTS {
        let shelf = real_shelf(&mut rng);
        let Some(proposal) = place_once(&mut rng, &shelf, &objects, &[]) else { continue };
        let (_, mut rested) = settle_to_rest(&shelf, &proposal, REAL_SETTLE_DT);
        // Objects may roll or rock into place, but not fall off or topple.
        if rested.iter().zip(&proposal).any(|(r, p)| (r.pose.translation.vector - p.pose.translation.vector).norm() > 0.05) {
            continue;
        }
        // The contact solver leaves objects sunk by its slop: lift each onto its board.
        for r in &mut rested {
            let low = r.lowest_z();
            let top = shelf.boards[r.board].top_z;
            if low < top {
                r.pose.translation.vector.z += top - low;
            }
        }
        // At rest: a second settle from there moves nothing by more than a few millimetres.
        let check = settle_placements(&shelf, &rested, REAL_SETTLE_DT);
        if check.max_shift > TRUTH_REST_SHIFT_M || check.max_turn > TRUTH_REST_TURN_DEG.to_radians() {
            continue;
        }
        let camera = real_camera(&mut rng, &shelf, &cfg);
        let observation = render(&mut rng, &camera, &shelf, &rested, &cfg);
        if observation.objects.iter().any(|o| o.len() < MIN_OBJECT_POINTS) {
            continue;
        }
        let obs = Observed { shelf, placed: rested, camera, observation };
        let (scene, truth) = scene_and_truth(seed, &obs);
        let judge = TruthScene::new(&truth)?;
        return Ok(GeneratedScene { seed, scene, truth, judge });
    }
    let names: Vec<&str> = objects.iter().map(|&o| library()[o].name).collect();
    Err(EvalError::Config(format!("real-scan scene {seed}: no arrangement of {} came to rest in {ATTEMPTS} attempts", names.join(", "))))
}

/// The goal the suite gives real-scan scene `seed` (module docs), and whether it is possible.
pub fn suite_goal(seed: u64, scene: &TruthScene) -> Result<(GeneratedGoal, bool), EvalError> {
    let mut rng = crate::sim::rng_for(seed ^ GOAL_SEED_SALT);
    if has_stacking_goal(seed) {
        return Ok(stacking_goal(&mut rng, scene));
    }
    let mut goal = generate_goal_of(&mut rng, scene, seed, 1..=1, Some(&HORIZONTAL))?;
    if let Some(text) = benchmark_sentence(&goal) {
        goal.parses_as_intended = parses_as(&text, &scene.labels, &goal.relations);
        goal.text = text;
    }
    Ok((goal, true))
}

/// A stacking goal for a random ordered pair of `scene`'s objects, and whether the builder
/// could rest the first on the second ([`stack_witness`]).
fn stacking_goal<R: Rng + ?Sized>(rng: &mut R, scene: &TruthScene) -> (GeneratedGoal, bool) {
    let n = scene.len();
    let a = rng.random_range(0..n);
    let b = (a + rng.random_range(1..n)) % n;
    let (la, lb) = (&scene.labels[a], &scene.labels[b]);
    let relation = crate::language::Relation::new(RelationKind::OnTopOf, &[la, lb]);
    let text = format!("Place the {} on top of the {}.", la.replace('_', " "), lb.replace('_', " "));
    let parses_as_intended = parses_as(&text, &scene.labels, std::slice::from_ref(&relation));
    let possible = stack_witness(scene, a, b).is_some();
    (GeneratedGoal { text, relations: vec![relation], parses_as_intended, witness_moved: vec![la.clone()] }, possible)
}

/// The benchmark's sentence for a one-relation horizontal goal, `None` for other goals.
fn benchmark_sentence(goal: &GeneratedGoal) -> Option<String> {
    let [r] = goal.relations.as_slice() else { return None };
    let words = |label: &str| label.replace('_', " ");
    let (a, b) = match r.args.as_slice() {
        [a, b] => (words(a), words(b)),
        _ => return None,
    };
    let phrase = match r.relation {
        RelationKind::LeftOf => "to the left of",
        RelationKind::RightOf => "to the right of",
        RelationKind::InFrontOf => "in front of",
        RelationKind::Behind => "behind",
        RelationKind::NextTo => "next to",
        _ => return None,
    };
    Some(format!("Place the {a} {phrase} the {b} on the shelf."))
}

/// The goal class a result is reported under.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GoalClass {
    /// One horizontal relation, in the benchmark's sentence form.
    Horizontal,
    /// "Place the X on top of the Y." where the builder could rest X on Y.
    Stacking,
    /// A stacking goal the builder could not rest (a ball, a fruit, no clearance): the planner
    /// should refuse it.
    ImpossibleStacking,
    /// Other goals (several relations, levels).
    Other,
}

/// One planned real-scan episode.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RealEpisode {
    /// Whether the scene holds leave-out objects.
    pub leave_out: bool,
    /// The goal's class.
    pub class: GoalClass,
    /// The episode's result.
    pub result: EpisodeResult,
}

/// Everything one run of the real-scan suite produced.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RealReport {
    /// Settings.
    pub settings: EvalSettings,
    /// Scenes built.
    pub built: usize,
    /// Scenes skipped (seed, why).
    pub skipped: Vec<(u64, String)>,
    /// Summary over all episodes.
    pub all: ConfigSummary,
    /// Summaries by (leave-out scenes, goal class).
    pub groups: Vec<(String, ConfigSummary)>,
    /// Per episode.
    pub episodes: Vec<RealEpisode>,
    /// Wall time (s).
    pub seconds: f64,
}

/// Runs the default planner on `settings.scenes` real-scan scenes from `settings.seed_base`.
pub fn run_real(settings: &EvalSettings) -> Result<RealReport, EvalError> {
    if settings.scenes == 0 {
        return Err(EvalError::Config("the number of scenes must be at least 1".into()));
    }
    let t0 = Instant::now();
    let cfg = planner_config("default", "real", default_config(settings));
    let planner = Planner::load(&default_config(settings)).map_err(EvalError::Plan)?;
    let bar = crate::progress::bar(settings.scenes as u64, "real-scan scenes", settings.progress);
    let (mut episodes, mut skipped) = (Vec::new(), Vec::new());
    for seed in settings.seed_base..settings.seed_base + settings.scenes as u64 {
        bar.inc(1);
        let made = build_real_scene(seed).and_then(|scene| {
            let (goal, possible) = suite_goal(seed, &scene.judge)?;
            Ok((Episode { scene, goal }, possible))
        });
        let (ep, possible) = match made {
            Ok(ep) => ep,
            Err(e) => {
                skipped.push((seed, e.to_string()));
                continue;
            }
        };
        let class = match (has_stacking_goal(seed), possible) {
            (true, true) => GoalClass::Stacking,
            (true, false) => GoalClass::ImpossibleStacking,
            _ if benchmark_sentence(&ep.goal).is_some() => GoalClass::Horizontal,
            _ => GoalClass::Other,
        };
        let result = plan_episode(&planner, &ep, Instant::now());
        episodes.push(RealEpisode { leave_out: has_leave_out(seed), class, result });
    }
    bar.finish_and_clear();
    let of = |keep: &dyn Fn(&RealEpisode) -> bool| -> Vec<EpisodeResult> { episodes.iter().filter(|e| keep(e)).map(|e| e.result.clone()).collect() };
    let mut groups = Vec::new();
    for (name, leave_out) in [("catalogue objects only", false), ("with leave-out objects", true)] {
        for class in [GoalClass::Horizontal, GoalClass::Stacking, GoalClass::ImpossibleStacking, GoalClass::Other] {
            let rs = of(&|e| e.leave_out == leave_out && e.class == class);
            if !rs.is_empty() {
                groups.push((format!("{name}, {class:?}").to_lowercase(), summarise(&cfg, &rs)));
            }
        }
    }
    let all = summarise(&cfg, &of(&|_| true));
    Ok(RealReport { settings: settings.clone(), built: episodes.len(), skipped, all, groups, episodes, seconds: t0.elapsed().as_secs_f64() })
}

/// The Markdown report of [`run_real`].
pub fn real_markdown(r: &RealReport) -> String {
    let s = &r.settings;
    let mut md = format!(
        "Real-scan scenes {}..{} (YCB scans, sensor noise, the real-scan builder; even seeds hold two leave-out objects), default planner, seed {}: {} scenes built, {} skipped.\n\n",
        s.seed_base,
        s.seed_base + s.scenes as u64 - 1,
        s.seed,
        r.built,
        r.skipped.len()
    );
    md.push_str("| scenes, goals | episodes | goal met | truly valid | joint | claimed feasible | claims truly valid | claims joint | p50 ms |\n|---|---|---|---|---|---|---|---|---|\n");
    let pct = |x: f64| format!("{:.1}%", 100.0 * x);
    let opt = |x: Option<f64>| x.map(pct).unwrap_or_else(|| "-".into());
    let row = |name: &str, c: &ConfigSummary| {
        format!(
            "| {name} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            c.episodes,
            pct(c.goal_success),
            pct(c.physical_validity),
            pct(c.joint_success),
            c.feasible_claimed,
            opt(c.feasible_precision_valid),
            opt(c.feasible_precision_joint),
            c.latency_p50_ms.map(|x| format!("{x:.0}")).unwrap_or_else(|| "-".into())
        )
    };
    md.push_str(&row("all", &r.all));
    for (name, c) in &r.groups {
        md.push_str(&row(name, c));
    }
    let impossible: Vec<&RealEpisode> = r.episodes.iter().filter(|e| e.class == GoalClass::ImpossibleStacking).collect();
    let possible: Vec<&RealEpisode> = r.episodes.iter().filter(|e| e.class == GoalClass::Stacking).collect();
    md.push_str(&format!(
        "\nStacking: {} of {} possible stacking goals met and truly valid; {} of {} impossible ones refused (no feasible claim).\n",
        possible.iter().filter(|e| e.result.goal_met && e.result.physically_valid).count(),
        possible.len(),
        impossible.iter().filter(|e| !e.result.feasible).count(),
        impossible.len()
    ));
    let false_claims: Vec<&RealEpisode> = r.episodes.iter().filter(|e| e.result.feasible && !e.result.physically_valid).collect();
    if !false_claims.is_empty() {
        md.push_str("\nClaimed feasible but not truly valid:\n\n");
        for e in false_claims {
            md.push_str(&format!("- {}: \"{}\": {}\n", e.result.seed, e.result.goal, e.result.failures.join(", ")));
        }
    }
    md
}


#[cfg(test)]
mod tests {
    use super::*;

    /// Labels of the objects in a real-scan scene that no catalogue holds.
    fn unseen_labels(scene: &GeneratedScene) -> Vec<String> {
        scene.judge.labels.iter().zip(&scene.truth.objects).filter(|(_, o)| crate::catalog::library_index(&o.catalog_name).is_some_and(|i| library()[i].source == ShapeSource::Scan(ScanGroup::LeaveOut))).map(|(l, _)| l.clone()).collect()
    }

    #[test]
    fn real_scenes_hold_scans_at_rest_and_even_seeds_hold_unseen_objects() {
        // The first even and the first odd seed that build (some find no arrangement at rest).
        let even = (0..20).map(|k| REAL_SEED_BASE + 2 * k).find(|&s| build_real_scene(s).is_ok()).unwrap();
        let odd = (0..20).map(|k| REAL_SEED_BASE + 2 * k + 1).find(|&s| build_real_scene(s).is_ok()).unwrap();
        for seed in [even, odd] {
            let g = build_real_scene(seed).unwrap();
            assert_eq!(g.truth.objects.len(), REAL_SCENE_OBJECTS);
            assert!(g.truth.objects.iter().all(|o| o.catalog_name.starts_with("scan:")), "every object is a scan");
            let unseen = unseen_labels(&g);
            assert_eq!(unseen.len(), if has_leave_out(seed) { 2 } else { 0 }, "seed {seed}: {unseen:?}");
            for l in &unseen {
                assert!(crate::catalog::lookup(l).is_none(), "{l} is unknown to the catalogue");
            }
            // The builder's truth is at rest under the judge's own settle.
            let v = super::super::judge::judge(&g.judge, &g.judge.identity(), &[]);
            assert!(v.settle.stable && v.collision_free, "seed {seed}: {v:?}");
            // Real boards are 0.6-1.2 m wide.
            let (lo, hi) = g.judge.shelf.bounds();
            assert!((0.6..1.3).contains(&(hi.y - lo.y)), "{}", hi.y - lo.y);
        }
        assert_eq!(build_real_scene(even).unwrap().scene.segments[1].points, build_real_scene(even).unwrap().scene.segments[1].points, "deterministic by seed");
        // A seed that fails names its objects.
        let failing = (REAL_SEED_BASE..REAL_SEED_BASE + 20).find_map(|s| build_real_scene(s).err()).unwrap();
        assert!(failing.to_string().contains("no arrangement of "), "{failing}");
    }

    #[test]
    fn a_box_rests_on_a_box_but_not_on_a_ball() {
        // Over a few built scenes: some small box can rest on some flat-topped object (where
        // the board above leaves room), and no box rests on a ball (a cup turned over one can).
        let (mut box_on_box, mut on_ball) = (0, 0);
        for seed in REAL_SEED_BASE..REAL_SEED_BASE + 40 {
            if box_on_box > 0 && on_ball > 0 {
                break;
            }
            // Some seeds find no arrangement at rest (the suite skips and counts them).
            let Ok(g) = build_real_scene(seed) else { continue };
            let labels = &g.judge.labels;
            let of = |names: &[&str]| -> Vec<usize> { (0..labels.len()).filter(|&i| names.contains(&labels[i].as_str())).collect() };
            let flat = ["foam_brick", "gelatin_box", "pudding_box", "tuna_fish_can", "cracker_box", "wood_block", "potted_meat_can", "master_chef_can", "sugar_box", "duplo", "toy_blocks"];
            for a in of(&flat) {
                for b in of(&flat) {
                    if a != b && stack_witness(&g.judge, a, b).is_some() {
                        box_on_box += 1;
                    }
                }
            }
            let boxes = of(&["foam_brick", "gelatin_box", "pudding_box", "cracker_box", "sugar_box", "wood_block", "potted_meat_can", "duplo"]);
            for b in of(&["softball", "racquetball"]) {
                for &a in &boxes {
                    assert!(stack_witness(&g.judge, a, b).is_none(), "seed {seed}: {} rests on a {}", labels[a], labels[b]);
                    on_ball += 1;
                }
            }
        }
        assert!(box_on_box > 0 && on_ball > 0, "{box_on_box} box-on-box witnesses, {on_ball} balls tried");
    }

    #[test]
    fn one_horizontal_relation_reads_as_the_benchmark_sentence() {
        let goal = GeneratedGoal {
            text: String::new(),
            relations: vec![crate::language::Relation::new(RelationKind::LeftOf, &["mustard_bottle", "tomato_soup_can"])],
            parses_as_intended: false,
            witness_moved: vec![],
        };
        let text = benchmark_sentence(&goal).unwrap();
        assert_eq!(text, "Place the mustard bottle to the left of the tomato soup can on the shelf.");
        assert!(parses_as(&text, &["mustard_bottle".to_string(), "tomato_soup_can".to_string()], &goal.relations));
    }
}
