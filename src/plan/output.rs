//! The plan JSON (docs/formats.md "Plan JSON"): the one output every consumer reads.

use super::{CandidatePool, Choice, PlannerConfig};
use crate::geometry::pose::{iso_from_matrix, matrix_rows};
use crate::geometry::Point;
use crate::language::{Goal, Relation};
use crate::physics::SceneModel;
use crate::scene::{Scene, Segment};
use nalgebra::Matrix4;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Plan JSON schema version.
pub const PLAN_VERSION: u32 = 1;

/// A relation of the goal and whether the emitted plan satisfies it (judged on the proxies).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct RelationOutcome {
    /// The relation in the form `rearrange parse` prints (`relation`, `args`, `level`).
    #[serde(flatten)]
    pub relation: Relation,
    /// Whether it holds on the emitted plan.
    pub satisfied: bool,
}

/// One reason the emitted candidate is not feasible: a check it failed, on which object, with
/// the measured value and the limit where the check measures one.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Rejection {
    /// `penetration`, `support`, `stability`, `bounds`, `settle`, `goal` or `malformed`.
    pub check: String,
    /// The object label (for `goal`, the relation as `left_of(mug, bowl)`).
    pub subject: String,
    /// What was measured, in `unit`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub measured: Option<f32>,
    /// The limit the measurement broke, in `unit`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub limit: Option<f32>,
    /// Unit of `measured` and `limit` (`mm` or `deg`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unit: Option<String>,
    /// The finding in words ("moved 6.7 mm in the settle, limit 6.0 mm").
    pub detail: String,
}

impl Rejection {
    fn new(check: &str, subject: &str, detail: String) -> Rejection {
        Rejection { check: check.into(), subject: subject.into(), measured: None, limit: None, unit: None, detail }
    }

    fn measured(check: &str, subject: &str, what: &str, measured: f32, limit: f32, unit: &str) -> Rejection {
        let detail = format!("{what} {measured:.1} {unit}, limit {limit:.1} {unit}");
        Rejection { measured: Some(measured), limit: Some(limit), unit: Some(unit.into()), ..Rejection::new(check, subject, detail) }
    }
}

/// One object of the scene and the transform the plan applies to it.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ObjectOutcome {
    pub segment: u32,
    pub label: String,
    pub moved: bool,
    /// Row-major 4x4 world-frame matrix mapping each observed point `p` to `T·p`.
    pub transform: [[f32; 4]; 4],
    /// Translation of `transform`.
    pub position: [f32; 3],
    /// Rotation of `transform` as a unit quaternion (x, y, z, w).
    pub quaternion_xyzw: [f32; 4],
    /// How far the object's observed centre moves (m): `|T·c − c|` for the centroid `c` of
    /// its points.
    #[serde(default)]
    pub distance_m: f32,
    /// Angle of `transform`'s rotation (degrees, 0 to 180).
    #[serde(default)]
    pub rotation_deg: f32,
}

impl ObjectOutcome {
    /// This entry with its transform `T` replaced by `frame`'s `F⁻¹·T·F`, for an object whose
    /// observed centroid in the input frame is `centroid`.
    pub fn in_input_frame(&self, frame: &crate::perception::ShelfFrame, centroid: &Point) -> ObjectOutcome {
        let t = frame.to_input(&crate::geometry::pose::matrix_from_rows(&self.transform));
        ObjectOutcome::new(self.segment, &self.label, self.moved, &t, centroid)
    }

    /// Entry for a segment with its transform; position, quaternion and the motion of the
    /// segment's observed `centroid` derive from it.
    pub fn new(segment: u32, label: &str, moved: bool, transform: &Matrix4<f32>, centroid: &Point) -> ObjectOutcome {
        let iso = iso_from_matrix(transform);
        let q = iso.rotation;
        ObjectOutcome {
            segment,
            label: label.to_string(),
            moved,
            transform: matrix_rows(transform),
            position: [iso.translation.x, iso.translation.y, iso.translation.z],
            quaternion_xyzw: [q.i, q.j, q.k, q.w],
            distance_m: (iso * centroid - centroid).norm(),
            rotation_deg: q.angle().to_degrees(),
        }
    }
}

/// Physical checks of the emitted candidate.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ChecksOutcome {
    pub max_penetration_m: f32,
    pub supported: bool,
    pub stable: bool,
    pub in_bounds: bool,
    pub snapped: bool,
    pub settle_displacement_m: Option<f32>,
}

/// How many candidates were drawn and how many passed, with counts per failed check.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, Default)]
pub struct CandidateCounts {
    pub sampled: usize,
    pub passed_checks: usize,
    pub failed_penetration: usize,
    pub failed_support: usize,
    pub failed_stability: usize,
    pub failed_bounds: usize,
    pub failed_goal: usize,
    pub failed_settle: usize,
    pub snapped: usize,
    /// Objects (over all candidates) whose resting face the projection turned down.
    pub projected_rotated: usize,
    /// Objects (over all candidates) the projection dropped onto a support.
    pub projected_dropped: usize,
    /// Sampling rounds drawn (1, plus one per retry while no candidate was feasible).
    #[serde(default = "one_round")]
    pub rounds: usize,
}

fn one_round() -> usize {
    1
}

/// The whole plan document.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct PlanOutput {
    pub version: u32,
    pub scene: String,
    pub goal: String,
    pub feasible: bool,
    pub relations: Vec<RelationOutcome>,
    pub objects: Vec<ObjectOutcome>,
    pub checks: ChecksOutcome,
    pub candidates: CandidateCounts,
    /// Further ranked alternatives (`--top K` > 1), best first, excluding the chosen plan.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub alternatives: Vec<Vec<ObjectOutcome>>,
    /// References of the goal that the plan moves as well ("the can" of "the mustard left of
    /// the can"): only when no feasible plan moved the goal's subjects alone.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub moved_references: Vec<String>,
    /// The goal already held on the observed scene: nothing moves (every transform the
    /// identity) and no candidate was drawn.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub already_met: bool,
    /// Objects that did not move although the goal names them: those the goal says stay
    /// ("do not move the bowl"). Every object not moved is fixed; these are fixed by request.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub kept_by_goal: Vec<String>,
    /// Why the emitted candidate is not feasible (only when `feasible` is false): each failed
    /// check with its measured value and limit, settle included.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub rejected_by: Vec<Rejection>,
    /// Goal phrases the rule parser did not know, resolved by Sentence-BERT similarity.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub grounded: Vec<crate::language::grounding::Resolution>,
    /// The shelf frame the plan was made in and how it was found; every transform above is in
    /// the input's frame.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frame: Option<crate::perception::FrameOutcome>,
    pub config: serde_json::Value,
    pub timing_ms: std::collections::BTreeMap<String, f64>,
}

/// What [`describe`] turns into the plan document.
pub(crate) struct Described<'a> {
    pub scene: &'a Scene,
    pub goal_text: &'a str,
    pub goal: &'a Goal,
    pub grounded: Vec<crate::language::grounding::Resolution>,
    pub config: &'a PlannerConfig,
    pub pool: &'a CandidatePool,
    pub order: &'a [usize],
    pub choice: &'a Choice,
    pub moved: &'a [bool],
    pub rounds: usize,
    pub feasible: bool,
    pub timing_ms: BTreeMap<String, f64>,
}

/// The plan document of the chosen candidate: its relations, objects, checks, the pool's
/// counts and the `top_k - 1` next-ranked alternatives. `scene` is left empty.
pub(crate) fn describe(d: Described) -> PlanOutput {
    let (pool, chosen) = (d.pool, d.choice.chosen);
    let objects: Vec<&Segment> = d.scene.objects().collect();
    let outcomes = |ts: &[Matrix4<f32>]| -> Vec<ObjectOutcome> { objects.iter().zip(d.moved).zip(ts).map(|((s, m), t)| ObjectOutcome::new(s.id, &s.label, *m, t, &s.centroid())).collect() };
    let relations = d
        .goal
        .relations
        .iter()
        .zip(&pool.relations_met[chosen])
        .map(|(r, ok)| RelationOutcome { relation: r.clone(), satisfied: *ok })
        .collect::<Vec<_>>();
    let rc = &pool.reports[chosen];
    let checks = ChecksOutcome {
        max_penetration_m: rc.max_penetration_m,
        supported: rc.supported,
        stable: rc.stable,
        in_bounds: rc.in_bounds,
        snapped: rc.snapped,
        settle_displacement_m: d.choice.settle.as_ref().map(|s| s.max_displacement_m),
    };
    let rejected_by = if d.feasible { Vec::new() } else { rejections(pool, chosen, d.choice, &relations) };
    PlanOutput {
        version: PLAN_VERSION,
        scene: String::new(),
        goal: d.goal_text.to_string(),
        feasible: d.feasible,
        relations,
        objects: outcomes(&pool.full[chosen]),
        checks,
        candidates: CandidateCounts::of(pool, d.choice.settle_failures, d.rounds),
        alternatives: d.order.iter().skip(1).take(d.config.top_k.saturating_sub(1)).map(|&i| outcomes(&pool.full[i])).collect(),
        moved_references: Vec::new(),
        already_met: false,
        kept_by_goal: d.goal.fixed.clone(),
        rejected_by,
        grounded: d.grounded,
        frame: None,
        config: serde_json::to_value(d.config).unwrap_or(serde_json::Value::Null),
        timing_ms: d.timing_ms,
    }
}

/// Why candidate `chosen` is not feasible: its failed checks per object, its settle (limits
/// of [`crate::physics::settle`]) and its unmet relations.
fn rejections(pool: &CandidatePool, chosen: usize, choice: &Choice, relations: &[RelationOutcome]) -> Vec<Rejection> {
    use crate::physics::settle::{KNOWN_SETTLE_MAX_DISPLACEMENT_M, KNOWN_SETTLE_MAX_ROTATION_DEG, SETTLE_MAX_DISPLACEMENT_M, SETTLE_MAX_ROTATION_DEG};
    use crate::perception::proxy::STABLE_MARGIN_M;
    use crate::physics::check::{PROXY_PENETRATION_TOL_M, SUPPORT_TOL_M};
    use crate::physics::Failure;
    let report = &pool.reports[chosen];
    let mut out = Vec::new();
    if let Some(why) = &report.malformed {
        out.push(Rejection::new("malformed", "", why.clone()));
    }
    for o in &report.objects {
        for f in &o.failures {
            out.push(match *f {
                Failure::Penetration { depth_m, .. } => Rejection::measured("penetration", &o.label, "penetrates by", depth_m * 1e3, PROXY_PENETRATION_TOL_M * 1e3, "mm"),
                Failure::Unsupported { gap_m: Some(g) } => Rejection::measured("support", &o.label, "gap to the support below", g * 1e3, SUPPORT_TOL_M * 1e3, "mm"),
                Failure::Unsupported { gap_m: None } => Rejection::new("support", &o.label, "nothing to rest on below it".into()),
                Failure::Unstable { resting_face_ok: false, .. } => Rejection::new("stability", &o.label, "does not rest on a stable face".into()),
                Failure::Unstable { margin_m, .. } => Rejection::measured("stability", &o.label, "centre of mass inside the contact polygon by", margin_m * 1e3, STABLE_MARGIN_M * 1e3, "mm"),
                Failure::OutOfBounds => Rejection::new("bounds", &o.label, "leaves its board or the clearance above it".into()),
            });
        }
    }
    for s in choice.settle.iter().flat_map(|s| &s.objects).filter(|s| s.failed) {
        let known = s.known_displacement_m.zip(s.known_rotation_deg);
        if s.displacement_m > SETTLE_MAX_DISPLACEMENT_M {
            out.push(Rejection::measured("settle", &s.label, "moved in the settle", s.displacement_m * 1e3, SETTLE_MAX_DISPLACEMENT_M * 1e3, "mm"));
        } else if s.rotation_deg > SETTLE_MAX_ROTATION_DEG {
            out.push(Rejection::measured("settle", &s.label, "turned in the settle", s.rotation_deg, SETTLE_MAX_ROTATION_DEG, "deg"));
        } else if let Some((d, _)) = known.filter(|(d, _)| *d > KNOWN_SETTLE_MAX_DISPLACEMENT_M) {
            out.push(Rejection::measured("settle", &s.label, "moved in the known-shape settle", d * 1e3, KNOWN_SETTLE_MAX_DISPLACEMENT_M * 1e3, "mm"));
        } else if let Some((_, r)) = known {
            out.push(Rejection::measured("settle", &s.label, "turned in the known-shape settle", r, KNOWN_SETTLE_MAX_ROTATION_DEG, "deg"));
        }
    }
    for r in relations.iter().filter(|r| !r.satisfied) {
        out.push(Rejection::new("goal", &r.relation.to_string(), "the relation does not hold".into()));
    }
    out
}

impl CandidateCounts {
    /// Counts over every candidate of `pool`: passed (checks and goal), failed per check,
    /// snapped, what the projection did, and the settle failures and rounds of the plan.
    pub fn of(pool: &CandidatePool, failed_settle: usize, rounds: usize) -> CandidateCounts {
        let mut counts = CandidateCounts { sampled: pool.len(), rounds, failed_settle, ..CandidateCounts::default() };
        for (r, g) in pool.reports.iter().zip(&pool.goal_met) {
            counts.passed_checks += (r.passed && *g) as usize;
            counts.failed_penetration += (!r.collision_free) as usize;
            counts.failed_support += (!r.supported) as usize;
            counts.failed_stability += (!r.stable) as usize;
            counts.failed_bounds += (!r.in_bounds) as usize;
            counts.failed_goal += (!g) as usize;
            counts.snapped += r.snapped as usize;
        }
        counts.projected_rotated = pool.projections.iter().map(|p| p.rotated).sum();
        counts.projected_dropped = pool.projections.iter().map(|p| p.dropped).sum();
        counts
    }
}

/// Labels of the moved objects that `full` (every object's transform) rests on a side the
/// camera did not see ([`crate::perception::ObjectProxy::rests_on_seen_side`]).
pub(crate) fn unseen_rests(model: &SceneModel, full: &[Matrix4<f32>]) -> Vec<String> {
    model
        .moved
        .iter()
        .filter_map(|&i| {
            let rot = iso_from_matrix(full.get(i)?).rotation.to_rotation_matrix();
            let proxy = &model.objects[i];
            (!proxy.rests_on_seen_side(&rot)).then(|| proxy.label.clone())
        })
        .collect()
}
