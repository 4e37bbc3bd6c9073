//! Exact geometric checks on candidate arrangements.
//!
//! A candidate gives one rigid transform per moved object (the transform contract: observed `p`
//! goes to `T·p`); fixed objects stay where they were observed. Per candidate, in order:
//!
//! 1. **Snap.** Moved objects are taken lowest first. An object's *support* is the highest
//!    board or already-placed object whose top lies at most [`SNAP_RANGE_M`] above the object's
//!    lowest point and whose top region overlaps the object's contact footprint in xy. If the
//!    gap (lowest point − support top) is within ±[`SNAP_RANGE_M`] the object is moved
//!    vertically by −gap onto it (the returned transforms include this shift). A board's top
//!    here is its estimate plus [`PLACEMENT_CLEARANCE_M`] ([`crate::perception::perceive()`]).
//! 2. **Support.** After the snap, `|gap| ≤ `[`SUPPORT_TOL_M`].
//! 3. **Stability.** The contact polygon is the xy hull of the hull vertices within
//!    [`SUPPORT_BAND_M`] of the lowest one, clipped by the support's region (the board rectangle
//!    or the support object's top polygon). Stable when the resting face (a hull face touching
//!    the lowest band) is within [`RESTING_FACE_DEG`] of −z and the centre of mass
//!    projects at least [`STABLE_MARGIN_M`] inside the contact polygon (signed distance to its
//!    boundary). Tilted objects touch along an edge: their contact polygon is a sliver and
//!    fails the margin.
//! 4. **Interpenetration.** parry contact queries (GJK/EPA on convex hulls) of each moved
//!    object against the other moved objects, the fixed objects and the shelf colliders, after
//!    an AABB prefilter; the depth is `max(0, −signed distance)` and must not exceed
//!    [`PROXY_PENETRATION_TOL_M`].
//! 5. **Bounds.** All hull vertices lie over the rectangle of the board the object (or the
//!    stack it is on) rests on, within [`BOUNDS_TOL_M`], and below that board's clearance.
//!
//! The ranking margin of a candidate is the smallest, over moved objects, of the stability
//! margin and the clearance to non-supporting neighbours (capped at [`MARGIN_CAP_M`]).

use super::error::PhysicsError;
use crate::geometry::convert::{to_glam, to_pose};
use crate::geometry::polygon::{self, P2};
use crate::perception::env::{ColliderKind, EnvModel};
use crate::perception::proxy::{ObjectProxy, STABLE_MARGIN_M, SUPPORT_BAND_M};
use crate::perception::{perceive, PerceivedScene};
pub use crate::perception::{PLACEMENT_CLEARANCE_M, SNAP_RANGE_M, SUPPORT_TOL_M};
use crate::geometry::pose::iso_from_matrix;
use crate::geometry::{Aabb, Iso, Point};
use crate::scene::Scene;
use nalgebra::{Matrix3, Matrix4, Translation3};
use rayon::prelude::*;
use serde::Serialize;

/// Interpenetration deeper than this (m) is invalid (the truth judge's tolerance).
pub const PENETRATION_TOL_M: f32 = 0.005;
/// Proxy interpenetration deeper than this (m) fails a candidate: tighter than
/// [`PENETRATION_TOL_M`] because proxies can be a few mm smaller than the true object.
pub const PROXY_PENETRATION_TOL_M: f32 = 0.003;
/// Vertical moves smaller than this (m) do not count as a snap.
pub const SNAP_EPS_M: f32 = 0.0005;
/// Vertices within this of the top form an object's top (support) polygon.
pub const TOP_BAND_M: f32 = SUPPORT_BAND_M;
/// Slack (m) of the within-shelf-bounds test.
pub const BOUNDS_TOL_M: f32 = 0.01;
/// Distances beyond this (m) are not measured (contact prediction); caps the margin.
pub const MARGIN_CAP_M: f32 = 0.05;
/// The resting face's normal must be within this angle (deg) of −z (an object resting
/// tilted by more would rotate down by more than the settle test's 5°).
pub const RESTING_FACE_DEG: f32 = 4.0;
/// Tolerance on `RᵀR = I`, `det R = 1` and the bottom row of a transform.
pub const RIGID_TOL: f32 = 1e-3;
/// Floor of reported margins (m), keeping them finite.
pub const MARGIN_FLOOR_M: f32 = -1.0;

/// What an object rests on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Support {
    /// Board `i` of [`EnvModel::boards`].
    Board(usize),
    /// The object with this segment id.
    Object(u32),
}

/// The other party of a contact.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Partner {
    /// The object with this segment id.
    Object(u32),
    /// A shelf collider.
    Shelf(ColliderKind),
}

/// One failed check of one object.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub enum Failure {
    /// Penetrates `with` by `depth_m`.
    Penetration {
        /// The other party.
        with: Partner,
        /// Penetration depth (m).
        depth_m: f32,
    },
    /// Nothing to rest on within the snap range (`gap_m`: height above the nearest support below).
    Unsupported {
        /// Gap to the nearest support below, if any.
        gap_m: Option<f32>,
    },
    /// Would tip over.
    Unstable {
        /// Signed distance of the centre of mass inside the contact polygon (m).
        margin_m: f32,
        /// Whether the resting face is one of the proxy's stable faces.
        resting_face_ok: bool,
    },
    /// Leaves the board's footprint or its clearance.
    OutOfBounds,
}

/// The kinds of check, for counting failures.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
pub enum CheckKind {
    /// Wrong number of transforms or a non-rigid transform.
    Malformed,
    /// Interpenetration.
    Penetration,
    /// Support.
    Support,
    /// Stability.
    Stability,
    /// Shelf bounds.
    Bounds,
}

/// The checks of one moved object.
#[derive(Clone, Debug, PartialEq)]
pub struct ObjectCheck {
    /// Segment id.
    pub segment: u32,
    /// Segment label.
    pub label: String,
    /// Vertical shift applied by the snap (m; 0 when none).
    pub snap_dz_m: f32,
    /// What it rests on.
    pub support: Option<Support>,
    /// Gap to the support after the snap (m), or to the nearest support below when unsupported.
    pub gap_m: Option<f32>,
    /// Deepest penetration (m).
    pub max_penetration_m: f32,
    /// Clearance to the nearest non-supporting neighbour (m, capped at [`MARGIN_CAP_M`]).
    pub clearance_m: f32,
    /// Signed distance of the centre of mass inside the contact polygon (m).
    pub stability_margin_m: f32,
    /// Whether the resting face is a stable face of the proxy.
    pub resting_face_ok: bool,
    /// Supported check.
    pub supported: bool,
    /// Stability check.
    pub stable: bool,
    /// Bounds check.
    pub in_bounds: bool,
    /// Every failed check.
    pub failures: Vec<Failure>,
}

/// The verdict on one candidate arrangement.
#[derive(Clone, Debug, PartialEq)]
pub struct CheckReport {
    /// The candidate's transforms after the snap, one per moved object.
    pub transforms: Vec<Matrix4<f32>>,
    /// Whether the snap moved any object.
    pub snapped: bool,
    /// How many objects the snap moved.
    pub snap_count: usize,
    /// Deepest interpenetration involving a moved object (m).
    pub max_penetration_m: f32,
    /// Every moved object is supported.
    pub supported: bool,
    /// Every moved object is stable.
    pub stable: bool,
    /// Every moved object is within the shelf's bounds.
    pub in_bounds: bool,
    /// No interpenetration beyond [`PROXY_PENETRATION_TOL_M`].
    pub collision_free: bool,
    /// All checks pass.
    pub passed: bool,
    /// Ranking margin (m): larger is safer; negative for failures.
    pub margin_m: f32,
    /// Per moved object, in the order of [`SceneModel::moved`].
    pub objects: Vec<ObjectCheck>,
    /// Why the candidate could not be checked at all.
    pub malformed: Option<String>,
}

impl CheckReport {
    /// The kinds of check this candidate fails (sorted, without repeats).
    pub fn failed_checks(&self) -> Vec<CheckKind> {
        let mut out = Vec::new();
        if self.malformed.is_some() {
            return vec![CheckKind::Malformed];
        }
        if !self.collision_free {
            out.push(CheckKind::Penetration);
        }
        if !self.supported {
            out.push(CheckKind::Support);
        }
        if !self.stable {
            out.push(CheckKind::Stability);
        }
        if !self.in_bounds {
            out.push(CheckKind::Bounds);
        }
        out.sort();
        out.dedup();
        out
    }

    fn malformed(transforms: &[Matrix4<f32>], why: String) -> CheckReport {
        CheckReport {
            transforms: transforms.to_vec(),
            snapped: false,
            snap_count: 0,
            max_penetration_m: 0.0,
            supported: false,
            stable: false,
            in_bounds: false,
            collision_free: false,
            passed: false,
            margin_m: MARGIN_FLOOR_M,
            objects: Vec::new(),
            malformed: Some(why),
        }
    }
}

/// An object's hull placed in the world.
#[derive(Clone, Debug)]
struct PlacedHull {
    /// World pose of the centred frame.
    iso: Iso,
    /// The candidate transform (snapped).
    transform: Matrix4<f32>,
    /// World hull vertices.
    verts: Vec<Point>,
    /// Their bounds.
    aabb: Aabb,
}

impl PlacedHull {
    fn new(proxy: &ObjectProxy, transform: &Matrix4<f32>) -> PlacedHull {
        let t_iso = iso_from_matrix(transform);
        let iso = t_iso * Translation3::from(proxy.centroid.coords);
        let verts: Vec<Point> = proxy.hull_points.iter().map(|q| iso.transform_point(q)).collect();
        let aabb = Aabb::from_points(&verts).unwrap_or(Aabb { min: iso.translation.vector.into(), max: iso.translation.vector.into() });
        PlacedHull { iso, transform: t_iso.to_homogeneous(), verts, aabb }
    }

    fn shift_z(&mut self, dz: f32) {
        self.iso.translation.vector.z += dz;
        self.transform[(2, 3)] += dz;
        for v in &mut self.verts {
            v.z += dz;
        }
        self.aabb.min.z += dz;
        self.aabb.max.z += dz;
    }

    /// xy hull of the vertices within `band` of the lowest (or highest) vertex.
    fn band_polygon(&self, top: bool, band: f32) -> Vec<P2> {
        let pts: Vec<P2> = if top {
            self.verts.iter().filter(|v| v.z >= self.aabb.max.z - band).map(|v| [v.x, v.y]).collect()
        } else {
            self.verts.iter().filter(|v| v.z <= self.aabb.min.z + band).map(|v| [v.x, v.y]).collect()
        };
        polygon::convex_hull(&pts)
    }

    fn footprint(&self) -> Vec<P2> {
        let pts: Vec<P2> = self.verts.iter().map(|v| [v.x, v.y]).collect();
        polygon::convex_hull(&pts)
    }
}

/// Everything the checks need about a scene, built once: the shelf model, one proxy per
/// object segment, and which objects candidates move.
#[derive(Clone, Debug)]
pub struct SceneModel {
    /// The shelf.
    pub env: EnvModel,
    /// One proxy per object segment, in scene order.
    pub objects: Vec<ObjectProxy>,
    /// Indices into `objects` of the moved objects, in candidate order.
    pub moved: Vec<usize>,
    /// Every object at its observed pose.
    rest: Vec<PlacedHull>,
}

impl SceneModel {
    /// Perceives `scene` ([`crate::perception::perceive()`]: the shelf model and one proxy per
    /// object) and assembles the model; `moved_ids` (segment ids) are the objects candidates
    /// move, in candidate order.
    pub fn build(scene: &Scene, moved_ids: &[u32]) -> Result<SceneModel, PhysicsError> {
        let PerceivedScene { env, objects } = perceive(scene)?;
        SceneModel::from_parts(env, objects, moved_ids)
    }

    /// Assembles a model from a shelf model and proxies.
    pub fn from_parts(env: EnvModel, objects: Vec<ObjectProxy>, moved_ids: &[u32]) -> Result<SceneModel, PhysicsError> {
        let rest = objects.iter().map(|o| PlacedHull::new(o, &Matrix4::identity())).collect();
        let mut m = SceneModel { env, objects, moved: Vec::new(), rest };
        m.set_moved(moved_ids)?;
        Ok(m)
    }

    /// Sets the moved objects (segment ids, in candidate order).
    pub fn set_moved(&mut self, moved_ids: &[u32]) -> Result<(), PhysicsError> {
        let mut moved = Vec::with_capacity(moved_ids.len());
        for &id in moved_ids {
            let i = self.object_index(id).ok_or_else(|| PhysicsError::UnknownSegment {
                id,
                known: self.objects.iter().map(|o| format!("{}:{}", o.segment, o.label)).collect::<Vec<_>>().join(", "),
            })?;
            if !moved.contains(&i) {
                moved.push(i);
            }
        }
        self.moved = moved;
        Ok(())
    }

    /// Index into `objects` of a segment id.
    pub fn object_index(&self, segment: u32) -> Option<usize> {
        self.objects.iter().position(|o| o.segment == segment)
    }

    /// Per-object transforms in scene order from a candidate's moved-object transforms
    /// (`moved` order); fixed objects get the identity.
    pub fn full_transforms(&self, moved: &[Matrix4<f32>]) -> Vec<Matrix4<f32>> {
        let mut all = vec![Matrix4::identity(); self.objects.len()];
        for (&i, m) in self.moved.iter().zip(moved) {
            all[i] = *m;
        }
        all
    }

    /// World pose of object `i`'s centred frame (proxy frame) under transform `t`.
    pub fn proxy_pose(&self, i: usize, t: &Matrix4<f32>) -> Option<Iso> {
        let o = self.objects.get(i)?;
        Some(iso_from_matrix(t) * Translation3::from(o.centroid.coords))
    }

    /// Checks that `t` is a finite rigid transform (within [`RIGID_TOL`]).
    pub fn validate_transform(&self, i: usize, t: &Matrix4<f32>) -> Result<(), PhysicsError> {
        let label = self.objects.get(i).map(|o| o.label.clone()).unwrap_or_default();
        if is_rigid(t) {
            Ok(())
        } else {
            Err(PhysicsError::BadTransform { label })
        }
    }
}

/// Whether `t` is finite, has bottom row `[0 0 0 1]`, and an orthonormal, right-handed rotation.
fn is_rigid(t: &Matrix4<f32>) -> bool {
    if !t.iter().all(|v| v.is_finite()) {
        return false;
    }
    let bottom = (t[(3, 0)].abs() + t[(3, 1)].abs() + t[(3, 2)].abs() + (t[(3, 3)] - 1.0).abs()) <= RIGID_TOL;
    let r: Matrix3<f32> = t.fixed_view::<3, 3>(0, 0).into_owned();
    let ortho = (r.transpose() * r - Matrix3::identity()).norm() <= RIGID_TOL * 3.0;
    bottom && ortho && (r.determinant() - 1.0).abs() <= RIGID_TOL * 3.0
}

/// Checks every candidate (in parallel); reports are in candidate order.
pub fn check_candidates(model: &SceneModel, candidates: &[Vec<Matrix4<f32>>]) -> Vec<CheckReport> {
    candidates.par_iter().map(|c| check_candidate(model, c)).collect()
}

/// Checks one candidate: `transforms[k]` moves object `model.moved[k]` (module docs).
pub fn check_candidate(model: &SceneModel, transforms: &[Matrix4<f32>]) -> CheckReport {
    if transforms.len() != model.moved.len() {
        return CheckReport::malformed(
            transforms,
            PhysicsError::TransformCount { expected: model.moved.len(), got: transforms.len() }.to_string(),
        );
    }
    let n = model.objects.len();
    let mut placed = model.rest.clone();
    let mut is_moved = vec![false; n];
    for (k, &i) in model.moved.iter().enumerate() {
        if let Err(e) = model.validate_transform(i, &transforms[k]) {
            return CheckReport::malformed(transforms, e.to_string());
        }
        placed[i] = PlacedHull::new(&model.objects[i], &transforms[k]);
        is_moved[i] = true;
    }

    // 1. Snap, lowest first.
    let mut order = model.moved.clone();
    order.sort_by(|&a, &b| placed[a].aabb.min.z.total_cmp(&placed[b].aabb.min.z));
    let mut done: Vec<bool> = is_moved.iter().map(|m| !m).collect();
    let mut support: Vec<Option<(Support, f32)>> = vec![None; n];
    let mut below: Vec<Option<f32>> = vec![None; n];
    let mut snap_dz = vec![0.0f32; n];
    for &i in &order {
        let (best, nearest_gap) = find_support(model, &placed, &done, i);
        below[i] = nearest_gap;
        if let Some((s, top)) = best {
            let gap = placed[i].aabb.min.z - top;
            if gap.abs() <= SNAP_RANGE_M {
                if gap.abs() > SNAP_EPS_M {
                    placed[i].shift_z(-gap);
                    snap_dz[i] = -gap;
                }
                support[i] = Some((s, top));
            }
        }
        done[i] = true;
    }

    // 2-5. Per moved object.
    let cos_face = RESTING_FACE_DEG.to_radians().cos();
    let mut objects = Vec::with_capacity(model.moved.len());
    for &i in &model.moved {
        let proxy = &model.objects[i];
        let p = &placed[i];
        let mut failures = Vec::new();
        // Support.
        let gap = support[i].map(|(_, top)| p.aabb.min.z - top);
        let supported = gap.is_some_and(|g| g.abs() <= SUPPORT_TOL_M);
        if !supported {
            failures.push(Failure::Unsupported { gap_m: gap.or(below[i]) });
        }
        // Stability.
        let resting_face_ok = resting_face_flat(proxy, p, cos_face);
        let contact = p.band_polygon(false, SUPPORT_BAND_M);
        let region: Vec<P2> = match support[i] {
            Some((Support::Board(b), _)) => {
                let bd = &model.env.boards[b];
                polygon::rect(bd.min_xy, bd.max_xy)
            }
            Some((Support::Object(id), _)) => model.object_index(id).map(|j| placed[j].band_polygon(true, TOP_BAND_M)).unwrap_or_default(),
            None => Vec::new(),
        };
        let support_poly = if region.len() >= 3 { polygon::clip(&contact, &region) } else { Vec::new() };
        let com = p.iso.transform_point(&proxy.mass_centre);
        let margin = polygon::signed_distance(&support_poly, [com.x, com.y]).max(MARGIN_FLOOR_M);
        let stable = supported && resting_face_ok && margin >= STABLE_MARGIN_M;
        if supported && !stable {
            failures.push(Failure::Unstable { margin_m: margin, resting_face_ok });
        }
        // Interpenetration and clearance.
        let support_partner = support[i].map(|(s, _)| match s {
            Support::Board(b) => Partner::Shelf(ColliderKind::Board(b)),
            Support::Object(id) => Partner::Object(id),
        });
        let mut max_pen = 0.0f32;
        let mut worst: Option<Partner> = None;
        let mut clearance = MARGIN_CAP_M;
        let pose_i = to_pose(&p.iso);
        let mut consider = |partner: Partner, dist: f32| {
            let pen = (-dist).max(0.0);
            if pen > max_pen {
                max_pen = pen;
                worst = Some(partner);
            }
            if Some(partner) != support_partner {
                clearance = clearance.min(dist);
            }
        };
        for j in 0..n {
            if j == i || !aabb_near(&p.aabb, &placed[j].aabb, MARGIN_CAP_M) {
                continue;
            }
            let pose_j = to_pose(&placed[j].iso);
            if let Ok(Some(c)) = parry3d::query::contact(&pose_i, &proxy.hull, &pose_j, &model.objects[j].hull, MARGIN_CAP_M) {
                consider(Partner::Object(model.objects[j].segment), c.dist);
            }
        }
        for col in &model.env.colliders {
            if !aabb_near(&p.aabb, &col.bounds(), MARGIN_CAP_M) {
                continue;
            }
            let pose_c = parry3d::math::Pose::from_translation(to_glam(&col.center));
            if let Ok(Some(c)) = parry3d::query::contact(&pose_i, &proxy.hull, &pose_c, &col.shape, MARGIN_CAP_M) {
                consider(Partner::Shelf(col.kind), c.dist);
            }
        }
        if max_pen > PROXY_PENETRATION_TOL_M {
            if let Some(w) = worst {
                failures.push(Failure::Penetration { with: w, depth_m: max_pen });
            }
        }
        // Bounds.
        let board = board_of(model, &placed, &support, i, 0);
        let in_bounds = board.is_some_and(|b| {
            let bd = &model.env.boards[b];
            p.verts.iter().all(|v| bd.contains_xy(v.x, v.y, -BOUNDS_TOL_M)) && p.aabb.max.z <= bd.top_z + bd.clearance + BOUNDS_TOL_M
        });
        if !in_bounds {
            failures.push(Failure::OutOfBounds);
        }
        objects.push(ObjectCheck {
            segment: proxy.segment,
            label: proxy.label.clone(),
            snap_dz_m: snap_dz[i],
            support: support[i].map(|s| s.0),
            gap_m: gap.or(below[i]),
            max_penetration_m: max_pen,
            clearance_m: clearance.max(MARGIN_FLOOR_M),
            stability_margin_m: margin,
            resting_face_ok,
            supported,
            stable,
            in_bounds,
            failures,
        });
    }
    let max_penetration_m = objects.iter().map(|o| o.max_penetration_m).fold(0.0, f32::max);
    let supported = objects.iter().all(|o| o.supported);
    let stable = objects.iter().all(|o| o.stable);
    let in_bounds = objects.iter().all(|o| o.in_bounds);
    let collision_free = max_penetration_m <= PROXY_PENETRATION_TOL_M;
    let margin_m = objects
        .iter()
        .map(|o| if o.max_penetration_m > PROXY_PENETRATION_TOL_M { -o.max_penetration_m } else { o.stability_margin_m.min(o.clearance_m) })
        .fold(MARGIN_CAP_M, f32::min)
        .max(MARGIN_FLOOR_M);
    let snap_count = model.moved.iter().filter(|&&i| snap_dz[i] != 0.0).count();
    CheckReport {
        transforms: model.moved.iter().map(|&i| placed[i].transform).collect(),
        snapped: snap_count > 0,
        snap_count,
        max_penetration_m,
        supported,
        stable,
        in_bounds,
        collision_free,
        passed: supported && stable && in_bounds && collision_free,
        margin_m,
        objects,
        malformed: None,
    }
}

/// Whether the placed hull rests on a face: some hull face touching the lowest band has its
/// world normal within [`RESTING_FACE_DEG`] of −z (otherwise it stands on an edge or a
/// vertex and would rotate down onto a face).
fn resting_face_flat(proxy: &ObjectProxy, p: &PlacedHull, cos_face: f32) -> bool {
    let hull = &proxy.hull;
    let pts = hull.points();
    let adj = hull.vertices_adj_to_face();
    hull.faces().iter().any(|f| {
        let n = p.iso.rotation * crate::geometry::Vec3::new(f.normal.x, f.normal.y, f.normal.z);
        if -n.z < cos_face {
            return false;
        }
        let (a, k) = (f.first_vertex_or_edge as usize, f.num_vertices_or_edges as usize);
        adj.get(a..a + k).is_some_and(|ids| {
            ids.iter().filter_map(|&i| pts.get(i as usize)).any(|v| p.iso.transform_point(&Point::new(v.x, v.y, v.z)).z <= p.aabb.min.z + SUPPORT_BAND_M)
        })
    })
}

/// Whether two boxes are within `d` of each other.
fn aabb_near(a: &Aabb, b: &Aabb, d: f32) -> bool {
    (0..3).all(|k| a.min[k] <= b.max[k] + d && b.min[k] <= a.max[k] + d)
}

/// The support of object `i`: the highest board or placed object (`done`) whose top is at
/// most [`SNAP_RANGE_M`] above `i`'s lowest point and overlaps its contact footprint, with its
/// top height; plus the gap to the nearest such support at any distance below (diagnostics).
fn find_support(model: &SceneModel, placed: &[PlacedHull], done: &[bool], i: usize) -> (Option<(Support, f32)>, Option<f32>) {
    let p = &placed[i];
    let z_min = p.aabb.min.z;
    let mut contact = p.band_polygon(false, SUPPORT_BAND_M);
    if contact.len() < 3 {
        // a vertex or an edge touches: test overlap with the whole footprint
        contact = p.footprint();
    }
    let mut best: Option<(Support, f32)> = None;
    let mut nearest_below: Option<f32> = None;
    let mut offer = |s: Support, top: f32, best: &mut Option<(Support, f32)>| {
        if top <= z_min + SNAP_RANGE_M && best.is_none_or(|b| top > b.1) {
            *best = Some((s, top));
        }
        if top <= z_min {
            let g = z_min - top;
            if nearest_below.is_none_or(|n| g < n) {
                nearest_below = Some(g);
            }
        }
    };
    for (k, b) in model.env.boards.iter().enumerate() {
        if polygon::footprints_overlap(&contact, &polygon::rect(b.min_xy, b.max_xy), 0.0) {
            offer(Support::Board(k), b.top_z, &mut best);
        }
    }
    for (j, o) in placed.iter().enumerate() {
        if j == i || !done[j] {
            continue;
        }
        let top = o.aabb.max.z;
        if top > z_min + SNAP_RANGE_M {
            continue;
        }
        if polygon::footprints_overlap(&contact, &o.band_polygon(true, TOP_BAND_M), 0.0) {
            offer(Support::Object(model.objects[j].segment), top, &mut best);
        }
    }
    (best, nearest_below)
}

/// The board under object `i`: its support board, or the board under the object it rests on
/// (followed down a stack), or the board under its centre of mass.
fn board_of(model: &SceneModel, placed: &[PlacedHull], support: &[Option<(Support, f32)>], i: usize, depth: usize) -> Option<usize> {
    match support.get(i).copied().flatten() {
        Some((Support::Board(b), _)) => Some(b),
        Some((Support::Object(id), _)) if depth < placed.len() => {
            let j = model.object_index(id)?;
            if support[j].is_some() {
                board_of(model, placed, support, j, depth + 1)
            } else {
                let c = placed[j].iso.translation.vector;
                model.env.board_under(c.x, c.y, placed[j].aabb.min.z, SUPPORT_TOL_M + SNAP_RANGE_M, 0.0)
            }
        }
        _ => {
            let c = placed[i].iso.translation.vector;
            model.env.board_under(c.x, c.y, placed[i].aabb.min.z, SUPPORT_TOL_M, 0.0)
        }
    }
}

#[cfg(test)]
pub(crate) mod tests;
