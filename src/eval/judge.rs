//! The truth verdict of an arrangement on a generated scene.
//!
//! Input: the scene's [`Truth`] and one 4x4 transform per object (the transform contract of
//! docs/architecture.md: the transform maps every observed point `p` to `T·p`, so the
//! object's new true pose is `T · P_true`). Everything is judged on the true geometry, never on proxies:
//!
//! - interpenetration: exact parry3d contact depth between the catalog colliders (convex
//!   hulls, or compounds of convex pieces for concave objects) of every pair of objects and
//!   between each object and every shelf box; valid when at most [`MAX_PENETRATION_M`];
//! - support: the true mesh's lowest point is within [`JUDGE_SUPPORT_TOL_M`] of a board top (centre
//!   of mass over the board), of the top face of another shelf box (e.g. the roof of the top
//!   panel; reported as [`SupportKind::ShelfBox`]) or of the top of another object it
//!   overlaps in xy;
//! - settle: the simulator's rapier3d settle ([`crate::sim::place::settle_placements`], 1 s,
//!   true colliders and masses) at the finer step [`JUDGE_SETTLE_DT`], failing when anything
//!   moves more than 1 cm or 5°;
//! - relations: [`crate::relations::holds`] on the world AABB and true centre of mass of each
//!   transformed true mesh, with the truth's boards.
//!
//! "Physically valid" = all three physical parts pass.

use super::EvalError;
use crate::geometry::pose::{iso_from_matrix, matrix_from_rows};
use crate::geometry::{Aabb, Board, Iso, Point};
use crate::language::Relation;
use crate::plan::ObjectOutcome;
use crate::relations::{sorted_boards, ObjectGeometry};
use crate::catalog::library_index;
use crate::sim::place::{settle_placements, Placed, SETTLE_MAX_SHIFT, SETTLE_MAX_TURN};
use crate::sim::shelf::Shelf;
use crate::sim::truth::Truth;
use crate::scene::Scene;
use crate::geometry::convert::to_pose;
use nalgebra::Matrix4;
use serde::{Deserialize, Serialize};

/// Deepest interpenetration (m) a physically valid arrangement may have.
pub const MAX_PENETRATION_M: f32 = 0.005;
/// Largest gap (m) between an object's lowest point and its support for it to rest there.
pub const JUDGE_SUPPORT_TOL_M: f32 = 0.01;
/// A board counts as the candidate support of an object sunk at most this far (m) into it.
pub const SUPPORT_SEARCH_BELOW_M: f32 = 0.2;
/// Name prefix of the shelf boxes that are boards (`board_<i>`).
pub const BOARD_BOX_PREFIX: &str = "board_";
/// Height band (m) above an object's lowest point whose vertices form its footprint.
pub const FOOTPRINT_BAND_M: f32 = 0.005;

/// Time step (s) of the judge's settle. Objects released a few mm above their support must
/// fall that far and stop; at the generator's 1/60 s they do not, and 1/240 s is the
/// coarsest step whose motions agree with 1/480 s's to 0.1 mm (`tools/settle_step.rs`,
/// docs/evaluation.md).
pub const JUDGE_SETTLE_DT: f32 = 1.0 / 240.0;

/// The true geometry of a generated scene, prepared once for many verdicts.
#[derive(Clone, Debug)]
pub struct TruthScene {
    /// The shelf rebuilt from the truth's boxes and boards.
    pub shelf: Shelf,
    /// Boards sorted bottom to top (what relations bind levels to).
    pub boards: Vec<Board>,
    /// Segment id per object (truth order).
    pub segments: Vec<u32>,
    /// Label per object (truth order).
    pub labels: Vec<String>,
    /// Catalog index and true pose per object (truth order).
    pub placed: Vec<Placed>,
}

/// A shelf from a truth sidecar's boxes and boards (width and depth from the boards).
pub fn shelf_from_truth(truth: &Truth) -> Shelf {
    let boards = truth.shelf.boards.clone();
    let (width, depth) = boards.first().map(|b| (b.max_xy[1] - b.min_xy[1], b.max_xy[0] - b.min_xy[0])).unwrap_or((0.0, 0.0));
    Shelf { width, depth, boards, boxes: truth.shelf.boxes.clone() }
}

impl TruthScene {
    /// Prepares a truth sidecar (fails on a catalog name the catalog lacks).
    pub fn new(truth: &Truth) -> Result<TruthScene, EvalError> {
        let shelf = shelf_from_truth(truth);
        let boards = sorted_boards(&shelf.boards);
        let mut placed = Vec::with_capacity(truth.objects.len());
        for o in &truth.objects {
            let object = library_index(&o.catalog_name).ok_or_else(|| EvalError::UnknownObject(o.catalog_name.clone()))?;
            placed.push(Placed { object, pose: iso_from_matrix(&matrix_from_rows(&o.pose)), board: o.board });
        }
        Ok(TruthScene {
            shelf,
            boards,
            segments: truth.objects.iter().map(|o| o.segment).collect(),
            labels: truth.objects.iter().map(|o| o.label.clone()).collect(),
            placed,
        })
    }

    /// Number of objects.
    pub fn len(&self) -> usize {
        self.placed.len()
    }

    /// Whether the scene has no objects.
    pub fn is_empty(&self) -> bool {
        self.placed.is_empty()
    }

    /// Identity transforms (the truth arrangement itself).
    pub fn identity(&self) -> Vec<Matrix4<f32>> {
        vec![Matrix4::identity(); self.len()]
    }

    /// Transforms in truth order from plan-JSON object entries (matched by segment id;
    /// objects without an entry keep the identity).
    pub fn transforms_from_outcomes(&self, objects: &[ObjectOutcome]) -> Vec<Matrix4<f32>> {
        self.transforms_by_segment(objects.iter().map(|o| (o.segment, matrix_from_rows(&o.transform))))
    }

    /// Transforms in truth order from `(segment id, transform)` pairs (segments without a
    /// pair keep the identity).
    pub fn transforms_by_segment(&self, pairs: impl Iterator<Item = (u32, Matrix4<f32>)> + Clone) -> Vec<Matrix4<f32>> {
        self.segments.iter().map(|s| pairs.clone().find(|(id, _)| id == s).map_or_else(Matrix4::identity, |(_, t)| t)).collect()
    }

    /// Index (truth order) of a segment id.
    pub fn index_of_segment(&self, segment: u32) -> Option<usize> {
        self.segments.iter().position(|s| *s == segment)
    }

    /// Placements after applying `transforms` (truth order): pose ↦ `T · pose`.
    pub fn moved(&self, transforms: &[Matrix4<f32>]) -> Vec<Placed> {
        self.placed
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let mut q = p.clone();
                if let Some(t) = transforms.get(i) {
                    q.pose = iso_from_matrix(t) * p.pose;
                }
                q
            })
            .collect()
    }

    /// The transform (contract form) that takes object `i` from its true pose to `target`.
    pub fn transform_to(&self, i: usize, target: &Iso) -> Matrix4<f32> {
        (target * self.placed[i].pose.inverse()).to_homogeneous()
    }

    /// World geometry (AABB of the true mesh, true centre of mass) of each placement.
    pub fn geometry(placed: &[Placed]) -> Vec<ObjectGeometry> {
        placed.iter().map(placed_geometry).collect()
    }
}

/// World AABB and centre of mass of a placed catalog object's true mesh.
pub fn placed_geometry(p: &Placed) -> ObjectGeometry {
    let verts: Vec<Point> = p.catalog().mesh.vertices.iter().map(|v| p.pose * v).collect();
    let aabb = Aabb::from_points(&verts).unwrap_or(Aabb { min: Point::from(p.pose.translation.vector), max: Point::from(p.pose.translation.vector) });
    // The catalog object frame has its origin at the centre of mass.
    ObjectGeometry { aabb, com: Point::from(p.pose.translation.vector) }
}

/// What an object rests on.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SupportKind {
    /// A board (index bottom = 0).
    Board(usize),
    /// Another object (its label).
    Object(String),
    /// The top face of a shelf box that is not a board (e.g. the top panel's roof): physically
    /// a support, but no shelf level for the relations.
    ShelfBox(String),
}

/// The verdict on one object.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObjectVerdict {
    /// Segment id.
    pub segment: u32,
    /// Label.
    pub label: String,
    /// Whether its transform is not the identity.
    pub moved: bool,
    /// Deepest penetration with another object (m, 0 when none).
    pub object_penetration_m: f32,
    /// Deepest penetration with the shelf (m, 0 when none).
    pub shelf_penetration_m: f32,
    /// What it penetrates deepest (label or shelf box name), when anything.
    pub deepest_partner: Option<String>,
    /// Penetration within [`MAX_PENETRATION_M`].
    pub collision_free: bool,
    /// What it rests on, if anything within [`JUDGE_SUPPORT_TOL_M`].
    pub support: Option<SupportKind>,
    /// Gap (m) from the lowest point to the nearest support top below or slightly above it
    /// (`None` when nothing is under it).
    pub support_gap_m: Option<f32>,
    /// Whether it rests on something.
    pub supported: bool,
}

/// The settle part of a verdict.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SettleVerdict {
    /// Largest translation of any object (m).
    pub max_shift_m: f32,
    /// Largest rotation of any object (degrees).
    pub max_turn_deg: f32,
    /// Within 1 cm and 5° after the simulated time.
    pub stable: bool,
    /// Segment id of the object that moved most relative to those limits (absent in older
    /// reports).
    #[serde(default)]
    pub worst_segment: Option<u32>,
}

/// A goal relation and whether it holds on the true meshes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RelationVerdict {
    /// Relation name.
    pub relation: String,
    /// Object labels (and level for `on_shelf`).
    pub args: Vec<String>,
    /// Whether the predicate holds (false when it cannot be bound to this scene).
    pub holds: bool,
}

/// The truth verdict on a whole arrangement.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Verdict {
    /// Per object, truth order.
    pub objects: Vec<ObjectVerdict>,
    /// Deepest penetration anywhere (m).
    pub max_penetration_m: f32,
    /// Every object within [`MAX_PENETRATION_M`].
    pub collision_free: bool,
    /// Every object rests on a board or another object.
    pub supported: bool,
    /// The rapier settle.
    pub settle: SettleVerdict,
    /// collision-free, supported and settle-stable.
    pub physically_valid: bool,
    /// Goal relations on the true meshes (empty when no goal was given).
    pub relations: Vec<RelationVerdict>,
    /// Every relation holds (true for an empty goal).
    pub goal_met: bool,
}

impl Verdict {
    /// Physically valid and goal met.
    pub fn success(&self) -> bool {
        self.physically_valid && self.goal_met
    }

    /// The object that moved most in the settle ([`SettleVerdict::worst_segment`]).
    pub fn settle_culprit(&self) -> Option<&ObjectVerdict> {
        self.settle.worst_segment.and_then(|seg| self.objects.iter().find(|o| o.segment == seg))
    }
}

/// Penetration depth of two colliders (0 when apart); an unsupported pair that intersects
/// counts as `f32::INFINITY`.
fn depth(pa: &parry3d::math::Pose, a: &dyn parry3d::shape::Shape, pb: &parry3d::math::Pose, b: &dyn parry3d::shape::Shape) -> f32 {
    match parry3d::query::contact(pa, a, pb, b, 0.0) {
        Ok(Some(c)) => (-c.dist).max(0.0),
        Ok(None) => 0.0,
        Err(_) => match parry3d::query::intersection_test(pa, a, pb, b) {
            Ok(r) if r.intersecting => f32::INFINITY,
            _ => 0.0,
        },
    }
}

fn aabbs_near(a: &Aabb, b: &Aabb, pad: f32) -> bool {
    (0..3).all(|k| a.min[k] <= b.max[k] + pad && b.min[k] <= a.max[k] + pad)
}

fn xy_overlap(a: &Aabb, b: &Aabb) -> bool {
    (0..2).all(|k| a.min[k] < b.max[k] && b.min[k] < a.max[k])
}

/// The physical parts of the verdict (no relations): penetration, support, settle.
pub fn judge_physics(scene: &TruthScene, transforms: &[Matrix4<f32>]) -> Verdict {
    judge(scene, transforms, &[])
}

/// Judges `transforms` (one per object, truth order; missing ones are the identity) on the
/// true geometry, with the goal `relations` evaluated on the true meshes.
pub fn judge(scene: &TruthScene, transforms: &[Matrix4<f32>], relations: &[Relation]) -> Verdict {
    let placed = scene.moved(transforms);
    let geom = TruthScene::geometry(&placed);
    let poses: Vec<parry3d::math::Pose> = placed.iter().map(|p| to_pose(&p.pose)).collect();
    let boxes: Vec<(String, parry3d::math::Pose, parry3d::shape::Cuboid)> = scene
        .shelf
        .boxes
        .iter()
        .map(|b| {
            let (p, c) = b.collider();
            (b.name.clone(), p, c)
        })
        .collect();
    let n = placed.len();
    // Pairwise object penetration.
    let mut obj_pen = vec![(0.0f32, None::<String>); n];
    for i in 0..n {
        for j in i + 1..n {
            if !aabbs_near(&geom[i].aabb, &geom[j].aabb, 1e-3) {
                continue;
            }
            let d = depth(&poses[i], placed[i].catalog().collider.as_ref(), &poses[j], placed[j].catalog().collider.as_ref());
            if d > obj_pen[i].0 {
                obj_pen[i] = (d, Some(scene.labels[j].clone()));
            }
            if d > obj_pen[j].0 {
                obj_pen[j] = (d, Some(scene.labels[i].clone()));
            }
        }
    }
    let mut objects = Vec::with_capacity(n);
    for i in 0..n {
        let p = &placed[i];
        let g = &geom[i];
        let mut shelf_pen = (0.0f32, None::<String>);
        for (name, bp, cub) in &boxes {
            let d = depth(&poses[i], p.catalog().collider.as_ref(), bp, cub);
            if d > shelf_pen.0 {
                shelf_pen = (d, Some(name.clone()));
            }
        }
        let (op, opn) = obj_pen[i].clone();
        let deepest_partner = if shelf_pen.0 >= op { shelf_pen.1.clone() } else { opn };
        let pen = op.max(shelf_pen.0);
        // Support: nearest support top (board or object) to the lowest point.
        let z = g.aabb.min.z;
        let mut best: Option<(f32, SupportKind)> = None;
        let mut consider = |gap: f32, kind: SupportKind| {
            if best.as_ref().is_none_or(|(b, _)| gap.abs() < b.abs()) {
                best = Some((gap, kind));
            }
        };
        for (k, b) in scene.boards.iter().enumerate() {
            if b.contains_xy(g.com.x, g.com.y, 0.0) && z >= b.top_z - SUPPORT_SEARCH_BELOW_M {
                consider(z - b.top_z, SupportKind::Board(k));
            }
        }
        for bx in scene.shelf.boxes.iter().filter(|b| !b.name.starts_with(BOARD_BOX_PREFIX) && b.rotation_xyzw == [0.0, 0.0, 0.0, 1.0]) {
            let (c, h) = (bx.center, bx.half_extents);
            let top = c[2] + h[2];
            let over = (g.com.x - c[0]).abs() <= h[0] && (g.com.y - c[1]).abs() <= h[1];
            if over && z >= top - SUPPORT_SEARCH_BELOW_M {
                consider(z - top, SupportKind::ShelfBox(bx.name.clone()));
            }
        }
        let foot: Vec<Point> = p.catalog().mesh.vertices.iter().map(|v| p.pose * v).filter(|v| v.z <= z + FOOTPRINT_BAND_M).collect();
        let foot_box = Aabb::from_points(&foot).unwrap_or(g.aabb);
        for (j, h) in geom.iter().enumerate() {
            if j != i && xy_overlap(&foot_box, &h.aabb) && h.aabb.max.z <= z + JUDGE_SUPPORT_TOL_M && h.aabb.min.z < z {
                consider(z - h.aabb.max.z, SupportKind::Object(scene.labels[j].clone()));
            }
        }
        let supported = best.as_ref().is_some_and(|(gap, _)| gap.abs() <= JUDGE_SUPPORT_TOL_M);
        objects.push(ObjectVerdict {
            segment: scene.segments[i],
            label: scene.labels[i].clone(),
            moved: transforms.get(i).is_some_and(|t| *t != Matrix4::identity()),
            object_penetration_m: op,
            shelf_penetration_m: shelf_pen.0,
            deepest_partner: if pen > 0.0 { deepest_partner } else { None },
            collision_free: pen <= MAX_PENETRATION_M,
            support: if supported { best.as_ref().map(|(_, k)| k.clone()) } else { None },
            support_gap_m: best.map(|(gap, _)| gap),
            supported,
        });
    }
    let max_penetration_m = objects.iter().map(|o| o.object_penetration_m.max(o.shelf_penetration_m)).fold(0.0, f32::max);
    let collision_free = objects.iter().all(|o| o.collision_free);
    let supported = objects.iter().all(|o| o.supported);
    let s = settle_placements(&scene.shelf, &placed, JUDGE_SETTLE_DT);
    let settle = SettleVerdict {
        max_shift_m: s.max_shift,
        max_turn_deg: s.max_turn.to_degrees(),
        stable: s.stable && s.max_shift <= SETTLE_MAX_SHIFT && s.max_turn <= SETTLE_MAX_TURN,
        worst_segment: s.worst.and_then(|k| scene.segments.get(k).copied()),
    };
    let rel = judge_relations(scene, &geom, relations);
    let goal_met = rel.iter().all(|r| r.holds);
    Verdict {
        objects,
        max_penetration_m,
        collision_free,
        supported,
        settle,
        physically_valid: collision_free && supported && settle.stable,
        relations: rel,
        goal_met,
    }
}

/// Evaluates the goal `relations` on world geometry `geom` (truth order) with the truth's
/// boards (the goal's relations together decide `relations::needs_same_level`).
pub fn judge_relations(scene: &TruthScene, geom: &[ObjectGeometry], relations: &[Relation]) -> Vec<RelationVerdict> {
    relations
        .iter()
        .map(|r| {
            let holds = crate::relations::bind_in(r, relations, &scene.labels, &scene.boards).map(|b| crate::relations::holds(&b, geom, &scene.boards)).unwrap_or(false);
            RelationVerdict { relation: r.relation.name().to_string(), args: r.printed_args(), holds }
        })
        .collect()
}

/// Scene and truth of a generated scene, ready to judge.
pub struct GeneratedScene {
    /// Generator seed.
    pub seed: u64,
    /// The observed, segmented scene.
    pub scene: Scene,
    /// Its truth sidecar.
    pub truth: Truth,
    /// The truth prepared for judging.
    pub judge: TruthScene,
}

impl GeneratedScene {
    /// Generates scene `seed` with `n_objects` objects.
    pub fn generate(seed: u64, n_objects: usize) -> Result<GeneratedScene, EvalError> {
        let (scene, truth) = crate::sim::generate_scene(seed, n_objects)?;
        let judge = TruthScene::new(&truth)?;
        Ok(GeneratedScene { seed, scene, truth, judge })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::language::RelationKind;
    use nalgebra::Translation3;

    fn scene(seed: u64) -> GeneratedScene {
        GeneratedScene::generate(seed, 4).unwrap()
    }

    fn shift(dz: f32) -> Matrix4<f32> {
        Translation3::new(0.0, 0.0, dz).to_homogeneous()
    }

    #[test]
    fn truth_arrangement_is_valid_and_relations_match_truth() {
        for seed in [7_000_000u64, 7_000_001, 7_000_002] {
            let g = scene(seed);
            let v = judge(&g.judge, &g.judge.identity(), &[]);
            assert!(v.physically_valid, "seed {seed}: {v:?}");
            assert!(v.max_penetration_m <= MAX_PENETRATION_M);
            for o in &v.objects {
                assert!(matches!(o.support, Some(SupportKind::Board(_))), "{o:?}");
            }
            // Relations read off the truth's own y-intervals agree with the judge.
            let geom = TruthScene::geometry(&g.judge.placed);
            for i in 0..g.judge.len() {
                for j in 0..g.judge.len() {
                    if i == j {
                        continue;
                    }
                    let r = Relation::new(RelationKind::LeftOf, &[&g.judge.labels[i], &g.judge.labels[j]]);
                    let beside = crate::relations::same_level(&geom[i], &geom[j], &g.judge.boards);
                    let expect = beside && geom[i].aabb.min.y >= geom[j].aabb.max.y - crate::relations::TOLERANCE;
                    let rv = judge_relations(&g.judge, &geom, std::slice::from_ref(&r));
                    assert_eq!(rv[0].holds, expect);
                }
                // Every object is on the board the truth says, counted from the bottom.
                let level = crate::language::ShelfLevel::Number(g.truth.objects[i].board as u32 + 1);
                let r = Relation::on_shelf(&g.judge.labels[i], level);
                assert!(judge_relations(&g.judge, &geom, &[r])[0].holds);
            }
        }
    }

    #[test]
    fn concave_objects_get_finite_depths() {
        let names: Vec<String> = ["bowl", "mug", "tomato_soup_can"].iter().map(|s| s.to_string()).collect();
        let (_, truth) = crate::sim::generate_scene_of(7_000_020, &names, &crate::sim::CameraConfig::scene()).unwrap();
        let t = TruthScene::new(&truth).unwrap();
        assert!(judge_physics(&t, &t.identity()).physically_valid);
        // Move the mug onto the bowl's centre: a finite, large depth.
        let (b, m) = (t.placed[0].pose.translation.vector, t.placed[1].pose.translation.vector);
        let mut ts = t.identity();
        ts[1] = Translation3::from(b - m).to_homogeneous();
        let v = judge_physics(&t, &ts);
        assert!(v.objects[1].object_penetration_m.is_finite() && v.objects[1].object_penetration_m > 0.01, "{:?}", v.objects[1]);
    }

    #[test]
    fn sinking_into_the_board_is_invalid_and_lifting_is_unsupported() {
        let g = scene(7_000_003);
        let mut ts = g.judge.identity();
        ts[0] = shift(-0.05);
        let v = judge_physics(&g.judge, &ts);
        assert!(!v.physically_valid);
        assert!(!v.objects[0].collision_free && v.objects[0].shelf_penetration_m > 0.02, "{:?}", v.objects[0]);
        let mut ts = g.judge.identity();
        ts[0] = shift(0.05);
        let v = judge_physics(&g.judge, &ts);
        assert!(!v.objects[0].supported, "{:?}", v.objects[0]);
        assert!(!v.physically_valid);
        assert!(v.objects[0].moved && !v.objects[1].moved);
    }

    #[test]
    fn a_small_release_height_is_a_fall_not_a_failure() {
        // Every object released 4 mm above its true resting pose falls 4 mm and stops: valid,
        // and the settle names the object that moved most. (At the generator's 1/60 s step
        // most such arrangements were judged unstable; see JUDGE_SETTLE_DT.)
        for seed in [7_000_000u64, 7_000_001, 7_000_002] {
            let g = scene(seed);
            let ts = vec![shift(0.004); g.judge.len()];
            let v = judge_physics(&g.judge, &ts);
            assert!(v.physically_valid, "seed {seed}: {:?}", v.settle);
            assert!(v.settle.max_shift_m > 0.003 && v.settle.max_shift_m < 0.006, "seed {seed}: {:?}", v.settle);
            assert!(v.settle.worst_segment.is_some_and(|s| g.judge.index_of_segment(s).is_some()));
        }
        // One object released 3 cm high falls 3 cm: unstable, and it is the culprit.
        let g = scene(7_000_003);
        let mut ts = g.judge.identity();
        ts[1] = shift(0.03);
        let v = judge_physics(&g.judge, &ts);
        assert!(!v.settle.stable && v.settle.max_shift_m > 0.01, "{:?}", v.settle);
        assert_eq!(v.settle.worst_segment, Some(g.judge.segments[1]), "{:?}", v.settle);
    }
}
