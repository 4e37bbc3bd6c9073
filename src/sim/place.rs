//! Placing catalog objects on shelf boards: random stable pose and yaw, inside the board,
//! below the board above, no interpenetration (exact parry3d test), then a rapier3d settle
//! that rejects arrangements in which anything moves more than 1 cm or 5° in 1 s.

use crate::catalog::{library, CatalogObject};
use super::shelf::Shelf;
use super::SimError;
use crate::geometry::convert::to_pose;
use crate::geometry::{Iso, Point, Vec3};
use nalgebra::{Rotation3, Translation3, UnitQuaternion};
use parry3d::math::{Pose, Vector};
use parry3d::query::intersection_test;
use rand::Rng;
use rapier3d::prelude::{ColliderBuilder, PhysicsWorld, RigidBodyBuilder, RigidBodyHandle};

/// Keep objects this far (m) inside the board's edges and walls.
pub const BOARD_EDGE_MARGIN: f32 = 0.01;
/// Free space (m) kept between an object's top and the board above.
pub const HEADROOM: f32 = 0.02;
/// Stable poses are only used when the object must tip by at least this angle (rad) before
/// its COM passes the facet edge, `atan(margin / height)`: a can on its side (5.6°) rolls away
/// at the slightest disturbance and is not used, a lying mustard bottle (9°) is.
pub const MIN_TIP_ANGLE: f32 = 8.0 * std::f32::consts::PI / 180.0;

/// Whether a stable pose is robust enough to place objects in.
pub fn usable_pose(p: &crate::catalog::stable::StablePose) -> bool {
    p.height > 0.0 && (p.margin / p.height).atan() >= MIN_TIP_ANGLE
}
/// Random candidates tried per object before the arrangement attempt is abandoned.
pub const TRIES_PER_OBJECT: usize = 40;
/// Whole-arrangement attempts (placement + settle) before giving up.
pub const ARRANGEMENT_ATTEMPTS: usize = 12;
/// Lift (m) used when testing an object against the shelf, so resting contact is not overlap.
pub const CONTACT_LIFT: f32 = 0.001;
/// Settle: simulated time (s).
pub const SETTLE_TIME: f32 = 1.0;
/// Settle: time step (s) of the generator's placement settle. Its placements start exactly at
/// rest, where 1/60 s gives the same verdicts as 1/480 s (0 of 200 held-out arrangements
/// unstable at any rate). It is *not* converged for objects released
/// a few mm above their support; the truth judge uses [`crate::eval::judge::JUDGE_SETTLE_DT`].
pub const GENERATOR_SETTLE_DT: f32 = 1.0 / 60.0;
/// Settle: rapier's length unit (m), the typical object size.
pub const SETTLE_LENGTH_UNIT: f32 = 0.1;
/// Settle: maximum translation (m) of any object.
pub const SETTLE_MAX_SHIFT: f32 = 0.01;
/// Settle: maximum rotation (rad) of any object (5°).
pub const SETTLE_MAX_TURN: f32 = 5.0 * std::f32::consts::PI / 180.0;
/// Settle: after this much simulated time (s) an arrangement whose bodies are all nearly at
/// rest is accepted early.
pub const SETTLE_EARLY_TIME: f32 = 0.35;
/// Settle: "nearly at rest" linear speed (m/s).
pub const REST_LINVEL: f32 = 0.003;
/// Settle: "nearly at rest" angular speed (rad/s).
pub const REST_ANGVEL: f32 = 0.03;
/// Friction coefficient of every collider in the settle.
pub const FRICTION: f32 = 0.7;

/// One placed object: catalog index, world pose of its frame, board it stands on.
#[derive(Clone, Debug, PartialEq)]
pub struct Placed {
    /// Index into `catalog::library()` (the catalogue's objects keep their `catalog()` index).
    pub object: usize,
    /// World pose of the object frame (world = pose × local).
    pub pose: Iso,
    /// Index of the board it rests on.
    pub board: usize,
}

/// An object counts as upright (upside down) when its catalogue z axis is within
/// acos(0.9) = 25.8° of world up (down): `Placed::up_z` beyond ±this. Diagnostics only.
pub const UPRIGHT_COS: f32 = 0.9;

impl Placed {
    /// The catalog entry.
    pub fn catalog(&self) -> &'static CatalogObject {
        library()[self.object]
    }

    /// Tilt (degrees) of the nearest resting face off level: the least angle, over the
    /// catalogue's stable facets, between the facet's outward normal under this pose and
    /// straight down; 0 when the object rests flat on a facet the catalogue knows.
    pub fn resting_face_tilt_deg(&self) -> f32 {
        let down = -Vec3::z();
        self.catalog().stable_poses.iter().map(|f| (self.pose.rotation * f.normal).angle(&down).to_degrees()).fold(f32::INFINITY, f32::min)
    }

    /// Which way the catalogue frame's z axis points: its world z component under this pose
    /// (1 upright as catalogued, e.g. a banana on its flat face; -1 upside down).
    pub fn up_z(&self) -> f32 {
        (self.pose.rotation * Vec3::z()).z
    }

    /// Height (m) of the object's lowest mesh point under this pose.
    pub fn lowest_z(&self) -> f32 {
        self.catalog().mesh.vertices.iter().map(|v| (self.pose * v).z).fold(f32::INFINITY, f32::min)
    }
}

/// World AABB of an object's mesh at `pose`.
fn world_aabb(obj: &CatalogObject, rot: &Rotation3<f32>, t: &Vec3) -> (Point, Point) {
    let mut lo = Point::new(f32::INFINITY, f32::INFINITY, f32::INFINITY);
    let mut hi = Point::new(f32::NEG_INFINITY, f32::NEG_INFINITY, f32::NEG_INFINITY);
    for v in &obj.mesh.vertices {
        let w = Point::from(rot * v.coords + t);
        lo = lo.inf(&w);
        hi = hi.sup(&w);
    }
    (lo, hi)
}

fn aabb_overlap(a: &(Point, Point), b: &(Point, Point)) -> bool {
    (0..3).all(|k| a.0[k] <= b.1[k] && b.0[k] <= a.1[k])
}

/// Whether two placed objects' colliders interpenetrate (unsupported pairs count as touching).
pub fn objects_intersect(a: &Placed, b: &Placed) -> bool {
    let (pa, pb) = (to_pose(&a.pose), to_pose(&b.pose));
    intersection_test(&pa, a.catalog().collider.as_ref(), &pb, b.catalog().collider.as_ref()).map(|r| r.intersecting).unwrap_or(true)
}

/// Whether an object (lifted by `CONTACT_LIFT` off its support) interpenetrates the shelf.
pub fn hits_shelf(shelf: &Shelf, p: &Placed) -> bool {
    let mut lifted = p.pose;
    lifted.translation.vector.z += CONTACT_LIFT;
    let po = to_pose(&lifted);
    let col = p.catalog().collider.as_ref();
    shelf.boxes.iter().any(|b| {
        let (pb, cub) = b.collider();
        intersection_test(&po, col, &pb, &cub).map(|r| r.intersecting).unwrap_or(true)
    })
}

/// Draws a usable stable pose index by probability (the most probable pose if none is usable).
fn sample_pose<R: Rng + ?Sized>(rng: &mut R, obj: &CatalogObject) -> usize {
    let total: f32 = obj.stable_poses.iter().filter(|p| usable_pose(p)).map(|p| p.probability).sum();
    if total <= 0.0 {
        return 0;
    }
    let mut x = rng.random::<f32>() * total;
    for (i, p) in obj.stable_poses.iter().enumerate() {
        if !usable_pose(p) {
            continue;
        }
        x -= p.probability;
        if x <= 0.0 {
            return i;
        }
    }
    0
}

/// One random candidate pose for `obj` on a random board that can hold it, or `None`.
fn candidate<R: Rng + ?Sized>(rng: &mut R, shelf: &Shelf, object: usize) -> Option<(Placed, (Point, Point))> {
    let obj = library()[object];
    let sp = &obj.stable_poses[sample_pose(rng, obj)];
    let yaw = rng.random_range(0.0..std::f32::consts::TAU);
    let rot = Rotation3::from_axis_angle(&Vec3::z_axis(), yaw) * sp.rotation;
    let (lo, hi) = world_aabb(obj, &rot, &Vec3::zeros());
    let size = hi - lo;
    let fits: Vec<usize> = (0..shelf.boards.len())
        .filter(|&i| {
            let b = &shelf.boards[i];
            size.z + HEADROOM <= b.clearance
                && size.x + 2.0 * BOARD_EDGE_MARGIN <= b.max_xy[0] - b.min_xy[0]
                && size.y + 2.0 * BOARD_EDGE_MARGIN <= b.max_xy[1] - b.min_xy[1]
        })
        .collect();
    if fits.is_empty() {
        return None;
    }
    let bi = fits[rng.random_range(0..fits.len())];
    let b = &shelf.boards[bi];
    // Translation t puts the rotated AABB [lo + t, hi + t] inside the board rectangle.
    let tx = rng.random_range((b.min_xy[0] + BOARD_EDGE_MARGIN - lo.x)..=(b.max_xy[0] - BOARD_EDGE_MARGIN - hi.x));
    let ty = rng.random_range((b.min_xy[1] + BOARD_EDGE_MARGIN - lo.y)..=(b.max_xy[1] - BOARD_EDGE_MARGIN - hi.y));
    let tz = b.top_z - lo.z;
    let t = Vec3::new(tx, ty, tz);
    let pose = Iso::from_parts(Translation3::from(t), UnitQuaternion::from_rotation_matrix(&rot));
    let aabb = (lo + t, hi + t);
    Some((Placed { object, pose, board: bi }, aabb))
}

/// One attempt at placing `objects` (catalog indices) around the already placed `fixed`
/// objects, without settling. Returns only the new placements, in input order.
pub fn place_once<R: Rng + ?Sized>(rng: &mut R, shelf: &Shelf, objects: &[usize], fixed: &[Placed]) -> Option<Vec<Placed>> {
    let mut all: Vec<(Placed, (Point, Point))> =
        fixed.iter().map(|p| (p.clone(), world_aabb(p.catalog(), &p.pose.rotation.to_rotation_matrix(), &p.pose.translation.vector))).collect();
    let mut out = Vec::with_capacity(objects.len());
    for &o in objects {
        let mut placed = None;
        for _ in 0..TRIES_PER_OBJECT {
            let Some((cand, aabb)) = candidate(rng, shelf, o) else { continue };
            let clash = all.iter().any(|(q, qa)| aabb_overlap(&aabb, qa) && objects_intersect(&cand, q));
            if clash || hits_shelf(shelf, &cand) {
                continue;
            }
            placed = Some((cand, aabb));
            break;
        }
        let (p, a) = placed?;
        out.push(p.clone());
        all.push((p, a));
    }
    Some(out)
}

/// Result of a settle: the largest translation (m) and rotation (rad) of any object, and
/// whether it passes the thresholds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlacementSettle {
    /// Largest translation of any object (m).
    pub max_shift: f32,
    /// Largest rotation of any object (rad).
    pub max_turn: f32,
    /// Simulated time actually run (s), less than `SETTLE_TIME` on early accept/reject.
    pub time: f32,
    /// Whether every object stayed within `SETTLE_MAX_SHIFT` and `SETTLE_MAX_TURN`.
    pub stable: bool,
    /// Index (into the settled placements) of the object that moved most relative to the
    /// thresholds, `max(shift / SETTLE_MAX_SHIFT, turn / SETTLE_MAX_TURN)`; `None` when
    /// nothing was settled. Names the culprit of a failed settle.
    pub worst: Option<usize>,
}

/// Simulates the objects on the shelf for up to `SETTLE_TIME` under gravity with
/// integration step `dt` (s; the number of steps is `SETTLE_TIME / dt`) and reports how far
/// they moved. Rejects as soon as a threshold is exceeded; accepts early once all bodies are
/// nearly at rest after `SETTLE_EARLY_TIME`. The generator settles at
/// [`GENERATOR_SETTLE_DT`], the truth judge at [`crate::eval::judge::JUDGE_SETTLE_DT`].
pub fn settle_placements(shelf: &Shelf, placed: &[Placed], dt: f32) -> PlacementSettle {
    simulate(shelf, placed, dt, true).0
}

/// Simulates like [`settle_placements`] but without stopping at the thresholds: until every
/// body is nearly at rest (after `SETTLE_EARLY_TIME`) or `SETTLE_TIME` has passed. Returns the
/// report (its `stable` judged at the end) and where the objects ended.
pub fn settle_to_rest(shelf: &Shelf, placed: &[Placed], dt: f32) -> (PlacementSettle, Vec<Placed>) {
    simulate(shelf, placed, dt, false)
}

fn simulate(shelf: &Shelf, placed: &[Placed], dt: f32, stop_at_thresholds: bool) -> (PlacementSettle, Vec<Placed>) {
    let mut world = PhysicsWorld::new();
    world.gravity = Vector::new(0.0, 0.0, -9.81);
    world.integration_parameters.dt = dt;
    // Objects are ~0.1 m: rapier scales its slop (allowed penetration 0.005 × unit) and
    // contact prediction distance (0.02 × unit) by this length unit.
    world.integration_parameters.length_unit = SETTLE_LENGTH_UNIT;
    let ground = world.insert_body(RigidBodyBuilder::fixed());
    for b in &shelf.boxes {
        let (pose, _) = b.collider();
        let h = b.half_extents;
        let c = ColliderBuilder::cuboid(h[0], h[1], h[2]).position(pose).friction(FRICTION);
        world.insert_collider(c, Some(ground));
    }
    let mut bodies: Vec<(RigidBodyHandle, Pose)> = Vec::with_capacity(placed.len());
    for p in placed {
        let obj = p.catalog();
        let pose = to_pose(&p.pose);
        let body = RigidBodyBuilder::dynamic().pose(pose);
        let col = ColliderBuilder::new(obj.physics_collider.clone()).mass_properties(obj.mass_properties).friction(FRICTION).restitution(0.0);
        let (h, _) = world.insert(body, col);
        bodies.push((h, pose));
    }
    let steps = (SETTLE_TIME / dt).round() as usize;
    let mut report = PlacementSettle { max_shift: 0.0, max_turn: 0.0, time: 0.0, stable: true, worst: None };
    let mut worst_motion = f32::NEG_INFINITY;
    for step in 1..=steps {
        world.step();
        let mut at_rest = true;
        for (k, (h, p0)) in bodies.iter().enumerate() {
            let Some(b) = world.bodies.get(*h) else { continue };
            let p = b.position();
            let shift = (p.translation - p0.translation).length();
            let turn = p.rotation.angle_between(p0.rotation);
            report.max_shift = report.max_shift.max(shift);
            report.max_turn = report.max_turn.max(turn);
            let motion = (shift / SETTLE_MAX_SHIFT).max(turn / SETTLE_MAX_TURN);
            if motion > worst_motion {
                worst_motion = motion;
                report.worst = Some(k);
            }
            at_rest &= b.linvel().length() < REST_LINVEL && b.angvel().length() < REST_ANGVEL;
        }
        report.time = step as f32 * dt;
        if report.max_shift > SETTLE_MAX_SHIFT || report.max_turn > SETTLE_MAX_TURN {
            report.stable = false;
            if stop_at_thresholds {
                break;
            }
        }
        if at_rest && report.time >= SETTLE_EARLY_TIME {
            break;
        }
    }
    let rested = placed
        .iter()
        .zip(&bodies)
        .map(|(p, (h, _))| {
            let pose = world.bodies.get(*h).map(|b| crate::geometry::convert::to_iso(b.position())).unwrap_or(p.pose);
            Placed { pose, ..p.clone() }
        })
        .collect();
    (report, rested)
}

/// Places `objects` (catalog indices) around `fixed` (kept as they are) so that the whole
/// arrangement is collision-free and survives the settle. Returns the new placements.
pub fn arrange<R: Rng + ?Sized>(rng: &mut R, shelf: &Shelf, objects: &[usize], fixed: &[Placed], seed: u64) -> Result<Vec<Placed>, SimError> {
    for _ in 0..ARRANGEMENT_ATTEMPTS {
        let Some(new) = place_once(rng, shelf, objects, fixed) else { continue };
        let mut all: Vec<Placed> = fixed.to_vec();
        all.extend(new.iter().cloned());
        if settle_placements(shelf, &all, GENERATOR_SETTLE_DT).stable {
            return Ok(new);
        }
    }
    Err(SimError::PlacementFailed { objects: objects.len() + fixed.len(), attempts: ARRANGEMENT_ATTEMPTS, seed })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::catalog::index_of;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn a_banana_on_its_stable_pose_is_level_and_upright_and_flipped_it_is_not() {
        let banana = index_of("banana").unwrap();
        let sp = &library()[banana].stable_poses[0];
        let flat = Placed { object: banana, pose: Iso::from_parts(Vec3::zeros().into(), nalgebra::UnitQuaternion::from_rotation_matrix(&sp.rotation)), board: 0 };
        assert!(flat.resting_face_tilt_deg() < 1e-3, "{}", flat.resting_face_tilt_deg());
        let tipped = Rotation3::from_axis_angle(&Vec3::x_axis(), 10f32.to_radians()) * sp.rotation;
        let tipped = Placed { pose: Iso::from_parts(Vec3::zeros().into(), nalgebra::UnitQuaternion::from_rotation_matrix(&tipped)), ..flat.clone() };
        assert!(tipped.resting_face_tilt_deg() > 1.0, "{}", tipped.resting_face_tilt_deg());
        let upside_down = Rotation3::from_axis_angle(&Vec3::y_axis(), std::f32::consts::PI) * sp.rotation;
        let upside_down = Placed { pose: Iso::from_parts(Vec3::zeros().into(), nalgebra::UnitQuaternion::from_rotation_matrix(&upside_down)), ..flat };
        assert!((upside_down.up_z() + flat.up_z()).abs() < 1e-5, "a half turn about a horizontal axis flips z: {} vs {}", upside_down.up_z(), flat.up_z());
    }

    fn names(v: &[&str]) -> Vec<usize> {
        v.iter().map(|n| index_of(n).unwrap()).collect()
    }

    #[test]
    fn placements_are_collision_free_on_boards_and_settle() {
        for seed in 0..6u64 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let shelf = Shelf::random(&mut rng);
            let objs = names(&["mustard_bottle", "tomato_soup_can", "bowl", "mug", "banana", "cracker_box"]);
            let placed = arrange(&mut rng, &shelf, &objs, &[], seed).expect("placeable");
            assert_eq!(placed.len(), objs.len());
            for (i, a) in placed.iter().enumerate() {
                assert!(!hits_shelf(&shelf, a));
                let b = &shelf.boards[a.board];
                let t = a.pose.translation.vector;
                assert!(b.contains_xy(t.x, t.y, 0.0));
                // The object's lowest point touches the board.
                let low = a.lowest_z();
                assert!((low - b.top_z).abs() < 1e-4, "{} vs {}", low, b.top_z);
                for c in &placed[i + 1..] {
                    assert!(!objects_intersect(a, c));
                }
            }
            assert!(settle_placements(&shelf, &placed, GENERATOR_SETTLE_DT).stable);
        }
    }

    #[test]
    fn unstable_arrangement_is_rejected() {
        // A wood block balanced on its 85 mm edge (rotated 45° about x) must fall over.
        let shelf = Shelf::build(0.8, 0.4, &[0.1, 0.5], 0.02, 0.02, true, None);
        let obj = index_of("wood_block").unwrap();
        let th = std::f32::consts::FRAC_PI_4;
        let rot = UnitQuaternion::from_axis_angle(&Vec3::y_axis(), th);
        // Lowest point of the rotated box: hx cos θ + hz sin θ below its centre.
        let pose = Iso::from_parts(Translation3::new(0.7, 0.0, 0.1 + 0.0425 * th.cos() + 0.1 * th.sin()), rot);
        let r = settle_placements(&shelf, &[Placed { object: obj, pose, board: 0 }], GENERATOR_SETTLE_DT);
        assert!(!r.stable, "{r:?}");
    }

    #[test]
    fn placement_is_deterministic() {
        let go = || {
            let mut rng = ChaCha8Rng::seed_from_u64(42);
            let shelf = Shelf::random(&mut rng);
            arrange(&mut rng, &shelf, &names(&["apple", "sugar_box", "tuna_fish_can"]), &[], 42).unwrap()
        };
        assert_eq!(go(), go());
    }
}
