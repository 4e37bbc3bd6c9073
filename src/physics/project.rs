//! Projection of sampled poses onto resting ones.
//!
//! The learned prior decides which board, where on it, which resting face and which yaw;
//! its output is accurate to a few degrees and centimetres, while the checks demand a
//! resting face within [`super::check::RESTING_FACE_DEG`] of down and contact within
//! [`super::check::SUPPORT_TOL_M`]. This step closes that gap the way physics would:
//!
//! 1. **Face**: among the proxy's stable faces, take the one whose world normal `w = R n` is
//!    closest to `-z`; if the angle is below [`FACE_SNAP_DEG`], pre-rotate by the smallest
//!    rotation `Q` taking `w` to `-z` (about the object's centre), so `R' = Q R`.
//! 2. **Drop**: move the object vertically so its lowest hull point touches the highest
//!    support under its centre (a board, or the top of another object) whose top lies in
//!    `[bottom - DROP_RANGE_M, bottom + LIFT_RANGE_M]`. Lower objects are projected first,
//!    so a stack settles bottom-up.
//!
//! Objects with no face or support in range are left as sampled; the checks then reject them.

use super::check::SceneModel;
use crate::geometry::{Aabb, Iso, Point, Vec3};
use nalgebra::{Matrix4, Rotation3, Translation3};

/// Largest tilt (degrees) of the nearest stable face that the projection corrects.
pub const FACE_SNAP_DEG: f32 = 30.0;
/// Farthest (m) an object is dropped onto a support below it.
pub const DROP_RANGE_M: f32 = 0.15;
/// Farthest (m) an object sunk into a support is lifted out of it.
pub const LIFT_RANGE_M: f32 = 0.04;
/// Margin (m) by which an object's centre must lie inside another object's top to rest on it.
pub const STACK_INSET_M: f32 = 0.005;

/// Result of projecting one candidate.
#[derive(Clone, Debug, PartialEq)]
pub struct Projection {
    /// Projected transforms, one per moved object (candidate order).
    pub transforms: Vec<Matrix4<f32>>,
    /// Objects whose orientation was corrected.
    pub rotated: usize,
    /// Objects moved vertically onto a support.
    pub dropped: usize,
}

/// Projects one candidate's moved-object transforms onto resting poses (module docs).
pub fn rest_on_support(model: &SceneModel, transforms: &[Matrix4<f32>]) -> Projection {
    // Current world transform of every object (fixed ones at the identity).
    let mut world = model.full_transforms(transforms);
    let (mut rotated, mut dropped) = (0, 0);
    // Face correction first (it changes the bottom height).
    for &i in &model.moved {
        if let Some(t) = upright(model, i, &world[i]) {
            world[i] = t;
            rotated += 1;
        }
    }
    let mut order: Vec<usize> = model.moved.clone();
    order.sort_by(|&a, &b| bottom(model, a, &world[a]).total_cmp(&bottom(model, b, &world[b])));
    for &i in &order {
        if let Some(dz) = drop_height(model, i, &world) {
            world[i] = Translation3::new(0.0, 0.0, dz).to_homogeneous() * world[i];
            dropped += 1;
        }
    }
    Projection { transforms: model.moved.iter().map(|&i| world[i]).collect(), rotated, dropped }
}

/// World pose of object `i`'s centred frame under transform `t` (contract: `p ↦ T p`).
fn centred_pose(model: &SceneModel, i: usize, t: &Matrix4<f32>) -> Iso {
    model.proxy_pose(i, t).unwrap_or_else(Iso::identity)
}

/// Lowest hull point (z) of object `i` under `t`.
fn bottom(model: &SceneModel, i: usize, t: &Matrix4<f32>) -> f32 {
    let pose = centred_pose(model, i, t);
    model.objects[i].hull_points.iter().map(|p| (pose * p).z).fold(f32::INFINITY, f32::min)
}

/// World AABB of object `i` under `t`.
fn world_bounds(model: &SceneModel, i: usize, t: &Matrix4<f32>) -> Option<Aabb> {
    let pose = centred_pose(model, i, t);
    let pts: Vec<Point> = model.objects[i].hull_points.iter().map(|p| pose * p).collect();
    Aabb::from_points(&pts)
}

/// The transform with the nearest stable face turned to face straight down, if it is tilted
/// by less than [`FACE_SNAP_DEG`] (and by more than a hair).
fn upright(model: &SceneModel, i: usize, t: &Matrix4<f32>) -> Option<Matrix4<f32>> {
    let proxy = &model.objects[i];
    let iso = crate::geometry::pose::iso_from_matrix(t);
    let rot = iso.rotation.to_rotation_matrix();
    let down = -Vec3::z();
    let (w, angle) = proxy
        .stable_faces
        .iter()
        .map(|f| {
            let w = rot * f.normal;
            (w, w.dot(&down).clamp(-1.0, 1.0).acos())
        })
        .min_by(|a, b| a.1.total_cmp(&b.1))?;
    if angle.to_degrees() >= FACE_SNAP_DEG || angle < 1e-5 {
        return None;
    }
    let q = Rotation3::rotation_between(&w, &down)?;
    let new_rot = q * rot;
    let centre = iso * proxy.centroid;
    Some(crate::geometry::pose::observed_to_target(&proxy.centroid, &new_rot, &centre))
}

/// Vertical shift putting object `i` onto the highest support in range, if any.
fn drop_height(model: &SceneModel, i: usize, world: &[Matrix4<f32>]) -> Option<f32> {
    let b = bottom(model, i, &world[i]);
    let pose = centred_pose(model, i, &world[i]);
    let c = pose.translation.vector;
    let mut tops: Vec<f32> = model.env.boards.iter().filter(|bd| bd.contains_xy(c.x, c.y, 0.0)).map(|bd| bd.top_z).collect();
    for (j, t) in world.iter().enumerate() {
        if j == i {
            continue;
        }
        if let Some(bb) = world_bounds(model, j, t) {
            let inside = c.x >= bb.min.x + STACK_INSET_M && c.x <= bb.max.x - STACK_INSET_M && c.y >= bb.min.y + STACK_INSET_M && c.y <= bb.max.y - STACK_INSET_M;
            if inside {
                tops.push(bb.max.z);
            }
        }
    }
    let top = tops.into_iter().filter(|&z| z >= b - DROP_RANGE_M && z <= b + LIFT_RANGE_M).fold(f32::NEG_INFINITY, f32::max);
    (top.is_finite() && (top - b).abs() > 1e-5).then_some(top - b)
}
