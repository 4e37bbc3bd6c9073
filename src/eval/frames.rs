//! The same scene in other frames. Each held-out episode is planned in the generator's own
//! frame (the shelf frame) and again after rigid motions `M` of the whole scene, points and
//! camera: [`RANDOM_MOTIONS`] random ones (a turn about a random axis and a shift of up to
//! [`MAX_SHIFT_M`]) and the camera's own optical frame
//! ([`crate::perception::frame::optical_frame`]). A plan made in a moved frame is brought back
//! as `M⁻¹·T·M` and judged on the truth like the original. It is *the same plan* when its
//! feasibility and relation verdicts agree with the original's and every object's transform
//! puts the object's observed centroid within [`SAME_PLAN_M`] of where the original puts it,
//! turned by at most [`SAME_PLAN_DEG`] from the original's rotation.

use super::harness::{default_config, episodes, EvalSettings};
use super::judge::judge;
use super::EvalError;
use crate::geometry::pose::matrix_from_rows;
use crate::geometry::{Iso, Point};
use crate::perception::frame::optical_frame;
use crate::plan::{PlanOutput, Planner};
use nalgebra::{Matrix4, Translation3, Unit, UnitQuaternion, Vector3};
use rand::Rng;
use serde::{Deserialize, Serialize};

/// Random rigid motions per episode (besides the camera's optical frame).
pub const RANDOM_MOTIONS: usize = 5;
/// Largest shift (m) of a random motion along each axis.
pub const MAX_SHIFT_M: f32 = 3.0;
/// Largest distance (m) between where two plans put an object's observed centroid for them
/// to be the same plan.
pub const SAME_PLAN_M: f32 = 0.001;
/// Largest angle (degrees) between two plans' rotations of an object for them to be the same.
pub const SAME_PLAN_DEG: f32 = 0.5;
/// Salt of the motions' random choices.
const FRAME_SALT: u64 = 0xF8A3_E5ED;

/// What the plans in one kind of frame came to.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct FrameKindSummary {
    /// `original`, `random` or `camera_optical`.
    pub frame: String,
    /// Plans made.
    pub plans: usize,
    /// Planning errors (the frame not found, ...).
    pub errors: usize,
    /// Plans meeting the goal with a valid arrangement on the truth.
    pub joint: usize,
    /// Plans claimed feasible.
    pub claimed: usize,
    /// Plans equal to the original's after bringing them back (the original counts itself).
    pub same_plan: usize,
}

/// The frames suite's report.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct FramesSummary {
    /// Episodes planned.
    pub episodes: usize,
    /// One row per kind of frame.
    pub kinds: Vec<FrameKindSummary>,
    /// Plans that differ from the original, as `seed frame: why`.
    pub differing: Vec<String>,
}

/// The plan's transforms in the original frame: `M⁻¹·T·M` for the motion `m`.
fn brought_back(plan: &PlanOutput, m: &Iso) -> Vec<Matrix4<f32>> {
    let (to, back) = (m.to_homogeneous(), m.inverse().to_homogeneous());
    plan.objects.iter().map(|o| back * matrix_from_rows(&o.transform) * to).collect()
}

/// Why plan `b` (transforms `tb`) is not the same as `a` (transforms `ta`), for objects with
/// observed centroids `centroids`; `None` when it is.
fn difference(a: &PlanOutput, ta: &[Matrix4<f32>], b: &PlanOutput, tb: &[Matrix4<f32>], centroids: &[Point]) -> Option<String> {
    if a.feasible != b.feasible {
        return Some(format!("feasible {} vs {}", a.feasible, b.feasible));
    }
    let verdicts = |p: &PlanOutput| p.relations.iter().map(|r| r.satisfied).collect::<Vec<_>>();
    if verdicts(a) != verdicts(b) {
        return Some("relation verdicts differ".into());
    }
    for ((x, y), c) in ta.iter().zip(tb).zip(centroids) {
        let gap = (x.transform_point(c) - y.transform_point(c)).norm();
        let turn = nalgebra::Rotation3::from_matrix(&(x.fixed_view::<3, 3>(0, 0) * y.fixed_view::<3, 3>(0, 0).transpose())).angle().to_degrees();
        if gap > SAME_PLAN_M || turn > SAME_PLAN_DEG {
            return Some(format!("an object {:.1} mm and {turn:.1}° apart", gap * 1e3));
        }
    }
    None
}

/// A random rigid motion: a turn about a random axis and a shift of up to [`MAX_SHIFT_M`].
fn random_motion<R: Rng>(rng: &mut R) -> Iso {
    let axis = Unit::new_normalize(Vector3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0f32..1.0)));
    let shift = Vector3::from_fn(|_, _| rng.random_range(-MAX_SHIFT_M..MAX_SHIFT_M));
    Iso::from_parts(Translation3::from(shift), UnitQuaternion::from_axis_angle(&axis, rng.random_range(-std::f32::consts::PI..std::f32::consts::PI)))
}

/// Plans each of `settings.scenes` held-out episodes in its own frame and in moved ones.
pub fn run_frames(settings: &EvalSettings) -> Result<FramesSummary, EvalError> {
    let planner = Planner::load(&default_config(settings)).map_err(EvalError::Plan)?;
    let (eps, _) = episodes(settings.seed_base, settings.scenes, settings.progress);
    let mut kinds: Vec<FrameKindSummary> = ["original", "random", "camera_optical"].iter().map(|k| FrameKindSummary { frame: k.to_string(), ..Default::default() }).collect();
    let mut differing = Vec::new();
    let bar = crate::progress::bar(eps.len() as u64, "frames", settings.progress);
    for ep in &eps {
        bar.inc(1);
        let scene = &ep.scene.scene;
        let seed = ep.scene.seed;
        let judged = |p: &PlanOutput, ts: &[Matrix4<f32>], k: &mut FrameKindSummary| {
            let order = ep.scene.judge.transforms_by_segment(p.objects.iter().map(|o| o.segment).zip(ts.iter().copied()));
            let v = judge(&ep.scene.judge, &order, &ep.goal.relations);
            k.plans += 1;
            k.claimed += p.feasible as usize;
            k.joint += (v.goal_met && v.physically_valid) as usize;
        };
        let original = match planner.plan(scene, &ep.goal.text) {
            Ok(p) => p.output,
            Err(e) => {
                kinds[0].plans += 1;
                kinds[0].errors += 1;
                differing.push(format!("{seed} original: error: {e}"));
                continue;
            }
        };
        let t_original = brought_back(&original, &Iso::identity());
        judged(&original, &t_original, &mut kinds[0]);
        kinds[0].same_plan += 1;
        let centroids: Vec<Point> = original.objects.iter().map(|o| scene.centroid_of(o.segment)).collect();
        let mut rng = crate::sim::rng_for(seed ^ FRAME_SALT);
        let mut motions: Vec<(usize, Iso)> = (0..RANDOM_MOTIONS).map(|_| (1, random_motion(&mut rng))).collect();
        if let Some(camera) = scene.camera {
            let env = scene.env_points();
            let target = Point::from(env.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / env.len().max(1) as f32);
            motions.push((2, optical_frame(&camera, &target)));
        }
        for (kind, m) in motions {
            let k = &mut kinds[kind];
            match planner.plan(&scene.transformed(&m), &ep.goal.text) {
                Ok(p) => {
                    let ts = brought_back(&p.output, &m);
                    judged(&p.output, &ts, k);
                    match difference(&original, &t_original, &p.output, &ts, &centroids) {
                        None => k.same_plan += 1,
                        Some(why) => differing.push(format!("{seed} {}: {why}", k.frame)),
                    }
                }
                Err(e) => {
                    k.plans += 1;
                    k.errors += 1;
                    differing.push(format!("{seed} {}: error: {e}", k.frame));
                }
            }
        }
    }
    bar.finish_and_clear();
    Ok(FramesSummary { episodes: eps.len(), kinds, differing })
}

/// The Markdown report of [`run_frames`].
pub fn frames_markdown(s: &FramesSummary, settings: &EvalSettings) -> String {
    let pct = |a: usize, b: usize| if b == 0 { "-".to_string() } else { format!("{:.1}%", 100.0 * a as f64 / b as f64) };
    let mut md = format!(
        "The same scenes in other frames: {} held-out episodes from seed {} (default configuration), each planned in its own frame, after {RANDOM_MOTIONS} random rigid motions and in the camera's optical frame. Same plan: feasibility and relation verdicts equal, every object within {:.0} mm and {SAME_PLAN_DEG}° of the original plan after bringing it back.\n\n| frame | plans | errors | joint | claimed | same plan as the original |\n|---|---|---|---|---|---|\n",
        s.episodes,
        settings.seed_base,
        SAME_PLAN_M * 1e3
    );
    for k in &s.kinds {
        md.push_str(&format!("| {} | {} | {} | {} | {} | {} |\n", k.frame, k.plans, k.errors, pct(k.joint, k.plans), k.claimed, pct(k.same_plan, k.plans)));
    }
    if !s.differing.is_empty() {
        md.push_str("\nPlans that differ from the original:\n\n");
        for d in &s.differing {
            md.push_str(&format!("- {d}\n"));
        }
    }
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan_with(feasible: bool, satisfied: bool) -> PlanOutput {
        let json = serde_json::json!({
            "version": 1, "scene": "", "goal": "", "feasible": feasible,
            "relations": [{"relation": "left_of", "args": ["a", "b"], "satisfied": satisfied}],
            "objects": [], "checks": {"max_penetration_m": 0.0, "supported": true, "stable": true, "in_bounds": true, "snapped": false, "settle_displacement_m": null},
            "candidates": {"sampled": 0, "passed_checks": 0, "failed_penetration": 0, "failed_support": 0, "failed_stability": 0, "failed_bounds": 0, "failed_goal": 0, "failed_settle": 0, "snapped": 0, "projected_rotated": 0, "projected_dropped": 0, "rounds": 1},
            "config": null, "timing_ms": {}
        });
        serde_json::from_value(json).unwrap()
    }

    #[test]
    fn plans_a_millimetre_or_half_a_degree_apart_differ() {
        let (a, b) = (plan_with(true, true), plan_with(true, true));
        let c = [Point::new(0.7, 0.1, 0.3)];
        let t = Iso::translation(0.0, 0.2, 0.0).to_homogeneous();
        assert_eq!(difference(&a, &[t], &b, &[t], &c), None);
        let near = Iso::translation(0.0, 0.2005, 0.0).to_homogeneous();
        assert_eq!(difference(&a, &[t], &b, &[near], &c), None);
        let far = Iso::translation(0.0, 0.202, 0.0).to_homogeneous();
        assert!(difference(&a, &[t], &b, &[far], &c).is_some());
        let turned = (Iso::translation(0.0, 0.2, 0.0) * Iso::rotation(Vector3::z() * 0.6f32.to_radians())).to_homogeneous();
        assert!(difference(&a, &[t], &b, &[turned], &c).unwrap().contains('°'));
        assert!(difference(&a, &[t], &plan_with(false, true), &[t], &c).is_some());
        assert!(difference(&a, &[t], &plan_with(true, false), &[t], &c).is_some());
    }

    #[test]
    fn bringing_a_plan_back_undoes_the_motion() {
        let mut rng = crate::sim::rng_for(1);
        let m = random_motion(&mut rng);
        let t = Iso::translation(0.0, 0.1, 0.0);
        let mut plan = plan_with(true, true);
        let moved = (m * t * m.inverse()).to_homogeneous();
        plan.objects.push(crate::plan::ObjectOutcome::new(1, "a", true, &moved, &Point::origin()));
        let back = brought_back(&plan, &m);
        assert!((back[0] - t.to_homogeneous()).norm() < 1e-4);
    }

    #[test]
    fn the_generators_scenes_and_the_real_builders_map_nearly_to_themselves() {
        // Both write scenes in the shelf frame, so the estimate must be near the identity: a
        // wrong up or into shows as a turn of 90° or 180°.
        let (eps, _) = episodes(7_000_000, 60, false);
        let mut scenes: Vec<(u64, crate::scene::Scene)> = eps.into_iter().map(|e| (e.scene.seed, e.scene.scene)).collect();
        scenes.extend((9_000_000..9_000_010u64).filter_map(|s| Some((s, crate::eval::real::build_real_scene(s).ok()?.scene))));
        assert!(scenes.len() >= 65, "{} scenes", scenes.len());
        for (seed, scene) in &scenes {
            let f = crate::perception::ShelfFrame::estimate(scene, &Default::default()).unwrap_or_else(|e| panic!("{seed}: {e}"));
            assert!(f.rotation_deg() < 0.5, "{seed}: {}°", f.rotation_deg());
            // The origin is the environment's front, centre and lowest seen point: x and y are the
            // generator's; z is where the lowest seen point is, not the floor.
            let t = f.to_shelf.translation.vector;
            assert!(t.x.abs() < 0.02 && t.y.abs() < 0.02, "{seed}: {t:?}");
        }
    }
}
