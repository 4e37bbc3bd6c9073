//! The settle test: a short rapier3d simulation of a candidate arrangement.
//!
//! The moved objects' proxies become dynamic convex bodies at their target poses; the fixed
//! objects (observed at rest, so their proxies are trusted only as obstacles) and the shelf
//! colliders are fixed bodies. Gravity is −z. After [`SETTLE_DURATION_S`] the displacement of
//! each moved object's centre of mass and its rotation angle `2·acos|w|` of `q_end·q_start⁻¹`
//! are reported; an object fails when it moved more than [`SETTLE_MAX_DISPLACEMENT_M`] or
//! turned more than [`SETTLE_MAX_ROTATION_DEG`].
//!
//! Where a moved object's label names a catalogue object that was fitted to its seen points
//! ([`ObjectProxy::known_pose`]), a second simulation runs with those objects as their known
//! shapes (the catalogue's settle collider and mass, at `T · pose`, with the generator's
//! length unit), the others as proxies, and every fitted fixed object is a fixed body of its
//! known shape at its fitted pose; an object also fails when it moves or turns beyond
//! [`KNOWN_SETTLE_MAX_DISPLACEMENT_M`] or [`KNOWN_SETTLE_MAX_ROTATION_DEG`] there (tighter
//! than the proxies' limits: the known shape moves much as the true object does). The fixed
//! objects are known shapes too because a fixed proxy can be smaller than the object. The
//! proxies' convex hulls miss what makes a known shape rock or roll (a banana's round tube, a
//! bottle's shoulder, the tilt of a face the camera saw at an angle), so requiring both
//! simulations to pass leaves fewer feasible claims that are truly invalid (docs/results.md).
//!
//! Contact generation in parry keeps at most four vertices of a face, so a hull with a
//! many-sided bottom (a can's lid) would rest on four clustered vertices and rock. A dynamic
//! proxy therefore enters the simulation as a compound of tetrahedra: the hull of its
//! [`ObjectProxy::proxy_points`] (≤ 64 vertices) plus its whole resting face, fanned from an interior point over each hull
//! triangle. Every piece face is a triangle, and the union is exactly that hull.

use super::check::SceneModel;
use crate::geometry::convert::{to_glam, to_iso, to_pose};
use super::error::PhysicsError;
use crate::perception::proxy::{ObjectProxy, SUPPORT_BAND_M};
use crate::catalog::lookup;
use crate::geometry::pose::iso_from_matrix;
use nalgebra::{Matrix4, Translation3};
use parry3d::shape::SharedShape;
use rapier3d::prelude::{ColliderBuilder, PhysicsWorld, RigidBodyBuilder};

/// Simulated time (s).
pub const SETTLE_DURATION_S: f32 = 1.0;
/// Time step (s).
pub const CANDIDATE_SETTLE_DT_S: f32 = 1.0 / 120.0;
/// Displacement (m) beyond which an object fails the settle test: 6 mm, inside the truth
/// judge's 1 cm, because the proxies' settle under-reports the true motion: the tighter limit
/// catches more of the plans that would fail only the truth's settle (docs/results.md).
pub const SETTLE_MAX_DISPLACEMENT_M: f32 = 0.006;
/// Rotation (deg) beyond which an object fails the settle test (4°, inside the judge's 5°;
/// see [`SETTLE_MAX_DISPLACEMENT_M`]).
pub const SETTLE_MAX_ROTATION_DEG: f32 = 4.0;
/// Displacement (m) beyond which an object fails the known-shape simulation: 3 mm. The known
/// shape is the catalogue object at its fitted pose, so it moves much as the true object
/// does, and a little less (fit error, a coarser step than the judge's): limits tighter than
/// the proxies' 6 mm and 4° make more of the feasible claims truly valid and deliver more
/// plans (docs/results.md).
pub const KNOWN_SETTLE_MAX_DISPLACEMENT_M: f32 = 0.003;
/// Rotation (deg) beyond which an object fails the known-shape simulation (see
/// [`KNOWN_SETTLE_MAX_DISPLACEMENT_M`]).
pub const KNOWN_SETTLE_MAX_ROTATION_DEG: f32 = 2.0;
/// Friction coefficient of every collider.
pub const SETTLE_FRICTION: f32 = 0.6;
/// Density (kg/m³) of the dynamic proxies (household objects, roughly).
pub const SETTLE_DENSITY: f32 = 500.0;
/// Standard gravity (m/s²).
pub const GRAVITY: f32 = 9.81;
/// Smallest tetrahedron volume (m³) kept in a settle collider.
pub const MIN_PIECE_VOLUME_M3: f32 = 1e-10;

/// Settle outcome of one moved object.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ObjectSettle {
    /// Segment id.
    pub segment: u32,
    /// Segment label.
    pub label: String,
    /// Centre-of-mass displacement (m), proxies.
    pub displacement_m: f32,
    /// Rotation (deg), proxies.
    pub rotation_deg: f32,
    /// Centre-of-mass displacement (m) in the simulation with the known shapes (module docs);
    /// `None` when no moved object had one.
    pub known_displacement_m: Option<f32>,
    /// Rotation (deg) in the simulation with the known shapes.
    pub known_rotation_deg: Option<f32>,
    /// Moved more than the limits.
    pub failed: bool,
}

/// Settle outcome of an arrangement.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct CandidateSettle {
    /// Per moved object, in the order of [`SceneModel::moved`].
    pub objects: Vec<ObjectSettle>,
    /// Largest displacement (m) in either simulation.
    pub max_displacement_m: f32,
    /// Largest rotation (deg) in either simulation.
    pub max_rotation_deg: f32,
    /// No object failed.
    pub passed: bool,
}

/// Simulates the arrangement (`transforms[k]` moves `model.moved[k]`, e.g. a
/// [`CheckReport`](super::CheckReport)'s snapped transforms) for [`SETTLE_DURATION_S`], with
/// the proxies and, where a moved object has a known shape, again with the known shapes
/// (module docs).
pub fn settle_candidate(model: &SceneModel, transforms: &[Matrix4<f32>]) -> Result<CandidateSettle, PhysicsError> {
    let proxies = simulate(model, transforms, Bodies::Proxies)?;
    let any_known = model.moved.iter().any(|&i| known_shape(&model.objects[i]).is_some());
    let known = if any_known { Some(simulate(model, transforms, Bodies::Known)?) } else { None };
    let exceeds = |d: f32, r: f32| d > SETTLE_MAX_DISPLACEMENT_M || r > SETTLE_MAX_ROTATION_DEG;
    let known_exceeds = |d: f32, r: f32| d > KNOWN_SETTLE_MAX_DISPLACEMENT_M || r > KNOWN_SETTLE_MAX_ROTATION_DEG;
    let objects: Vec<ObjectSettle> = proxies
        .iter()
        .enumerate()
        .map(|(k, &(displacement_m, rotation_deg))| {
            let o = &model.objects[model.moved[k]];
            let (known_displacement_m, known_rotation_deg) = known.as_ref().map(|m| m[k]).unzip();
            ObjectSettle {
                segment: o.segment,
                label: o.label.clone(),
                displacement_m,
                rotation_deg,
                known_displacement_m,
                known_rotation_deg,
                failed: exceeds(displacement_m, rotation_deg) || known_displacement_m.zip(known_rotation_deg).is_some_and(|(d, r)| known_exceeds(d, r)),
            }
        })
        .collect();
    let largest = |f: &dyn Fn(&ObjectSettle) -> f32| objects.iter().map(f).fold(0.0, f32::max);
    let max_displacement_m = largest(&|o| o.displacement_m.max(o.known_displacement_m.unwrap_or(0.0)));
    let max_rotation_deg = largest(&|o| o.rotation_deg.max(o.known_rotation_deg.unwrap_or(0.0)));
    let passed = objects.iter().all(|o| !o.failed);
    Ok(CandidateSettle { objects, max_displacement_m, max_rotation_deg, passed })
}

/// The fitted world pose and the catalogue object of `o`, when its known shape is trusted.
fn known_shape(o: &ObjectProxy) -> Option<(crate::geometry::Iso, &'static crate::catalog::CatalogObject)> {
    o.known_pose.zip(lookup(&o.label))
}

/// Which geometry a moved object enters a simulation with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Bodies {
    /// Its proxy.
    Proxies,
    /// Its known shape where fitted ([`known_shape`]), else its proxy.
    Known,
}

/// One simulation of the arrangement: per moved object, its centre-of-mass displacement (m)
/// and rotation (deg) after [`SETTLE_DURATION_S`].
fn simulate(model: &SceneModel, transforms: &[Matrix4<f32>], bodies: Bodies) -> Result<Vec<(f32, f32)>, PhysicsError> {
    if transforms.len() != model.moved.len() {
        return Err(PhysicsError::TransformCount { expected: model.moved.len(), got: transforms.len() });
    }
    for (k, &i) in model.moved.iter().enumerate() {
        model.validate_transform(i, &transforms[k])?;
    }
    let mut world = PhysicsWorld::new();
    world.gravity = parry3d::math::Vector::new(0.0, 0.0, -GRAVITY);
    world.integration_parameters.dt = CANDIDATE_SETTLE_DT_S;
    if bodies == Bodies::Known {
        // The catalogue's colliders, simulated at the scale the generator settles them at.
        world.integration_parameters.length_unit = crate::sim::place::SETTLE_LENGTH_UNIT;
    }
    for col in &model.env.colliders {
        let body = RigidBodyBuilder::fixed().translation(to_glam(&col.center));
        world.insert(body, ColliderBuilder::new(SharedShape::new(col.shape)).friction(SETTLE_FRICTION));
    }
    for (i, o) in model.objects.iter().enumerate() {
        if model.moved.contains(&i) {
            continue;
        }
        // A fitted fixed object is an obstacle of its known shape, where it was seen.
        if let Some((pose, obj)) = (bodies == Bodies::Known).then(|| known_shape(o)).flatten() {
            world.insert(RigidBodyBuilder::fixed().pose(to_pose(&pose)), ColliderBuilder::new(obj.physics_collider.clone()).friction(SETTLE_FRICTION));
            continue;
        }
        let body = RigidBodyBuilder::fixed().translation(to_glam(&o.centroid));
        world.insert(body, ColliderBuilder::new(SharedShape::new(o.hull.clone())).friction(SETTLE_FRICTION));
    }
    // Per moved object: its body, its start pose and its centre of mass in the body frame.
    let mut handles = Vec::with_capacity(model.moved.len());
    for (k, &i) in model.moved.iter().enumerate() {
        let o = &model.objects[i];
        let moved = iso_from_matrix(&transforms[k]);
        let known = (bodies == Bodies::Known).then(|| known_shape(o)).flatten();
        let (start, collider, com) = match known {
            Some((pose, obj)) => {
                let start = moved * pose;
                let c = ColliderBuilder::new(obj.physics_collider.clone()).mass_properties(obj.mass_properties).friction(SETTLE_FRICTION);
                (start, c, nalgebra::Point3::origin())
            }
            None => {
                let start = moved * Translation3::from(o.centroid.coords);
                let down_local = start.rotation.inverse() * -crate::geometry::Vec3::z();
                let c = ColliderBuilder::new(settle_collider(o, &down_local)).friction(SETTLE_FRICTION).density(SETTLE_DENSITY);
                (start, c, o.mass_centre)
            }
        };
        let (h, _) = world.insert(RigidBodyBuilder::dynamic().pose(to_pose(&start)), collider);
        handles.push((h, start, com));
    }
    let steps = (SETTLE_DURATION_S / CANDIDATE_SETTLE_DT_S).round() as usize;
    for _ in 0..steps {
        world.step();
    }
    let mut motions = Vec::with_capacity(handles.len());
    for (&i, (h, start, com)) in model.moved.iter().zip(&handles) {
        let diverged = || PhysicsError::SettleDiverged { label: model.objects[i].label.clone() };
        let end = world.bodies.get(*h).map(|b| to_iso(b.position())).ok_or_else(diverged)?;
        let d = (end.transform_point(com) - start.transform_point(com)).norm();
        let dq = end.rotation * start.rotation.inverse();
        let rot_deg = (2.0 * dq.quaternion().w.abs().min(1.0).acos()).to_degrees();
        if !(d.is_finite() && rot_deg.is_finite()) {
            return Err(diverged());
        }
        motions.push((d, rot_deg));
    }
    Ok(motions)
}

/// The tetrahedral fan of a proxy's simplified hull (module docs); the plain hull when the
/// fan cannot be built.
fn settle_collider(o: &ObjectProxy, down_local: &crate::geometry::Vec3) -> SharedShape {
    let mut local = o.proxy_points();
    // Keep the whole resting face: every vertex within the support band of the lowest one.
    let h = crate::perception::proxy::support_height(&o.hull_points, down_local);
    local.extend(o.hull_points.iter().filter(|p| p.coords.dot(down_local) >= h - SUPPORT_BAND_M));
    let pts: Vec<parry3d::math::Vector> = local.iter().map(to_glam).collect();
    let Ok((verts, tris)) = parry3d::transformation::try_convex_hull(&pts) else {
        return SharedShape::new(o.hull.clone());
    };
    let n = verts.len().max(1) as f32;
    let apex = verts.iter().fold(parry3d::math::Vector::ZERO, |a, v| a + *v) / n;
    let mut pieces = Vec::with_capacity(tris.len());
    for t in &tris {
        let (Some(&a), Some(&b), Some(&c)) = (verts.get(t[0] as usize), verts.get(t[1] as usize), verts.get(t[2] as usize)) else {
            continue;
        };
        let vol = (a - apex).dot((b - apex).cross(c - apex)).abs() / 6.0;
        if vol < MIN_PIECE_VOLUME_M3 {
            continue;
        }
        if let Some(tet) = SharedShape::convex_hull(&[apex, a, b, c]) {
            pieces.push((parry3d::math::Pose::IDENTITY, tet));
        }
    }
    if pieces.is_empty() {
        return SharedShape::new(o.hull.clone());
    }
    SharedShape::compound(pieces)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::check::tests::{scene_with_boxes, translation};
    use crate::physics::check::{check_candidate, SceneModel};
    use crate::geometry::Point;

    #[test]
    fn stable_box_stays_and_overhanging_box_falls() {
        let bx = (Point::new(0.51, -0.06, 0.42), Point::new(0.59, 0.06, 0.57));
        let scene = scene_with_boxes(&[bx]);
        let model = SceneModel::build(&scene, &[1]).unwrap();
        let r = check_candidate(&model, &[translation(0.0, 0.1, 0.0)]);
        assert!(r.passed);
        let s = settle_candidate(&model, &r.transforms).unwrap();
        assert!(s.passed && s.max_displacement_m < 0.01, "{s:?}");
        // centre of mass 3 cm past the board's front edge: tips over
        let r = check_candidate(&model, &[translation(-0.18, 0.0, 0.0)]);
        let s = settle_candidate(&model, &r.transforms).unwrap();
        assert!(!s.passed, "{s:?}");
        assert!(settle_candidate(&model, &[]).is_err());
    }

    /// Held-out scene 7000020 with only its mustard bottle moved, and the bottle's index.
    /// The bottle's catalogue shape is fitted to its seen points (6.6 mm, 1.1° from its true
    /// pose).
    fn scene_7000020_mustard_moved() -> (SceneModel, usize) {
        let seed = 7_000_020;
        let g = crate::eval::GeneratedScene::generate(seed, crate::eval::scene_objects(seed)).unwrap();
        let mut model = SceneModel::build(&g.scene, &[]).unwrap();
        let i = model.objects.iter().position(|o| o.label == "mustard_bottle").unwrap();
        let segment = model.objects[i].segment;
        model.set_moved(&[segment]).unwrap();
        (model, i)
    }

    #[test]
    fn a_known_shape_that_would_tip_fails_the_settle_where_its_proxy_stands() {
        let (mut model, i) = scene_7000020_mustard_moved();
        let stay = [Matrix4::identity()];
        let s = settle_candidate(&model, &stay).unwrap();
        assert!(s.passed, "{s:?}");
        assert!(s.objects[0].known_displacement_m.unwrap() < 0.003, "{s:?}");
        // Tilt the known shape 25° about a horizontal axis, lifted so that it still touches
        // the board at one point: the proxy stands, the bottle falls.
        let pose = model.objects[i].known_pose.unwrap();
        let obj = lookup("mustard_bottle").unwrap();
        let lowest = |p: &crate::geometry::Iso| obj.mesh.vertices.iter().map(|v| (p * v).z).fold(f32::INFINITY, f32::min);
        let turn = nalgebra::UnitQuaternion::from_axis_angle(&crate::geometry::Vec3::y_axis(), 25f32.to_radians());
        let mut tilted = crate::geometry::Iso::from_parts(pose.translation, turn * pose.rotation);
        tilted.translation.vector.z += lowest(&pose) - lowest(&tilted);
        model.objects[i].known_pose = Some(tilted);
        let s = settle_candidate(&model, &stay).unwrap();
        assert!(!s.passed, "{s:?}");
        let o = &s.objects[0];
        assert!(o.displacement_m < SETTLE_MAX_DISPLACEMENT_M && o.rotation_deg < SETTLE_MAX_ROTATION_DEG, "{o:?}");
        assert!(o.known_rotation_deg.unwrap() > SETTLE_MAX_ROTATION_DEG, "{o:?}");
    }

    #[test]
    fn a_fixed_known_shape_is_an_obstacle_of_the_known_simulation() {
        // The mustard bottle moved (left standing). Put a fitted fixed object's known shape
        // where the bottle stands: its proxy is elsewhere, so the proxy simulation is
        // undisturbed, and in the known one the bottle is pushed out.
        let (mut model, i) = scene_7000020_mustard_moved();
        let segment = model.objects[i].segment;
        let stay = [Matrix4::identity()];
        assert!(settle_candidate(&model, &stay).unwrap().passed);
        let f = model.objects.iter().position(|o| o.segment != segment && o.known_pose.is_some()).expect("another fitted object");
        let bottle = model.objects[i].known_pose.unwrap();
        let mut pose = model.objects[f].known_pose.unwrap();
        pose.translation = bottle.translation;
        model.objects[f].known_pose = Some(pose);
        let s = settle_candidate(&model, &stay).unwrap();
        let o = &s.objects[0];
        assert!(o.displacement_m < SETTLE_MAX_DISPLACEMENT_M && o.rotation_deg < SETTLE_MAX_ROTATION_DEG, "{o:?}");
        assert!(!s.passed && o.known_displacement_m.unwrap() > SETTLE_MAX_DISPLACEMENT_M, "{o:?}");
    }
}
