//! Collision proxies from partial single-view clouds.
//!
//! A depth camera sees the front (and, from above, the top) of an object, never its back.
//! [`complete_by_symmetry`] restores the back by assuming the object is symmetric under a
//! half-turn about a vertical axis (true for boxes at any yaw, cylinders, most bottles and
//! cans):
//!
//! * Work in a horizontal view frame: `v` = horizontal direction from the camera to the
//!   observed centroid, `u = z × v` (to the left of the view). Each point has a depth
//!   `s = (p - c)·v` and a lateral offset `t = (p - c)·u`.
//! * The lateral silhouette extremes (`t_min`, `t_max`) of a half-turn-symmetric object are a
//!   symmetric pair, so the axis has `t_c = (t_min + t_max) / 2`, and its depth is the mean of
//!   the depths read within [`SILHOUETTE_BAND_M`] of each extreme: the deepest `s` there (a
//!   round object's tangent points lie level with its axis, a yawed box's side corners are
//!   opposite corners) — or, when a *flat top* is seen from above (points within
//!   [`FLAT_TOP_BAND_M`] of the highest spanning most of the width: a box or can lid, a bowl
//!   rim), the mid-range of `s` there, since the lid's edge spans the band symmetrically about
//!   the axis while its deepest point is the back edge.
//! * That estimate collapses when a box is seen face-on (both extremes are front corners), or
//!   an elongated object lies across the view. In that case, with the top seen from above the
//!   seen depth extent is the depth; otherwise the depth is assumed equal to the width (a conservative prior: a larger proxy errs towards
//!   "collides", never towards "valid").
//! * When the label names a known object, its size prior ([`super::size_prior`]) sets the
//!   depth instead: the object's footprint, over its stable poses and yaws, fitted to the
//!   seen front contour (a lying bottle's mirrored back falls short, a face-on box has no
//!   axis cue); when no fit is close enough, the estimate is clamped into the depth range
//!   the seen width and height allow.
//! * Mirror every point: `(s, t, z) -> (2 s_c - s, 2 t_c - t, z)`.
//!
//! Depth noise is removed first ([`denoise`]: projection onto local least-squares planes).
//! The proxy is the convex hull of observed ∪ mirrored points (extended down to the board
//! the object stands on when its lowest points were hidden), in the *centred frame* (world
//! axes, origin at the observed centroid).

use crate::geometry::pointcloud::{first_near_max, SHAPE_TIE_REL};
use crate::geometry::convert::{to_glam, to_point};
use super::error::PerceptionError;
use crate::geometry::polygon;
use super::size_prior::{FrontFit, SizePrior, FIT_MAX_RMS_M, SOLID_FRONT_MAX_RMS_M};
use crate::geometry::{Aabb, Iso, Point, Vec3};
use nalgebra::Rotation3;
use parry3d::shape::{ConvexPolyhedron, Shape};
use std::collections::HashMap;

/// Fewest finite points an object cloud needs for a proxy.
pub const MIN_PROXY_POINTS: usize = 4;
/// Lateral band (m) at each silhouette extreme used to read the symmetry axis depth.
pub const SILHOUETTE_BAND_M: f32 = 0.006;
/// Points within this (m) of the highest one form the seen top.
pub const FLAT_TOP_BAND_M: f32 = 0.005;
/// A seen top at least this fraction of the seen width is a flat top (lid, rim), not a cap.
pub const FLAT_TOP_WIDTH_FRACTION: f32 = 0.8;
/// Fewest points of a flat top.
pub const FLAT_TOP_MIN_POINTS: usize = 10;
/// Below this (m) behind the front, silhouette depths count as "face-on" (no axis cue).
pub const FACE_ON_EPS_M: f32 = 0.01;
/// The camera must be this much (m) above an object's top for its top face to count as seen.
pub const TOP_VIEW_MARGIN_M: f32 = 0.02;
/// Smallest depth (m) a completed proxy is given.
pub const MIN_DEPTH_M: f32 = 0.01;
/// Radius (m) of the local plane fit that removes depth noise before completion.
pub const DENOISE_RADIUS_M: f32 = 0.015;
/// Fewest neighbours for a local plane fit.
pub const DENOISE_MIN_NEIGHBOURS: usize = 8;
/// A neighbourhood is planar when its smallest covariance eigenvalue is below this fraction
/// of the middle one (edges and corners are left as they are).
pub const DENOISE_PLANARITY: f32 = 0.15;
/// Seen points at most this far (m) below the supporting board's top are lifted onto it.
pub const MAX_SUNK_M: f32 = 0.03;
/// The footprint laid on the board is that of the points within this (m) of the lowest.
pub const BOTTOM_BAND_M: f32 = 0.01;
/// Voxel edge (m) for thinning the completed cloud before the hull (bounds hull size).
pub const HULL_VOXEL_M: f32 = 0.005;
/// Most points [`ObjectProxy::proxy_points`] returns.
pub const PROXY_POINTS_MAX: usize = 64;
/// Vertices within this height (m) of the lowest one form the contact (resting) face.
pub const SUPPORT_BAND_M: f32 = 0.005;
/// The centre of mass must project this far (m) inside the contact polygon to be stable
/// (the simulator's usable-pose margin).
pub const STABLE_MARGIN_M: f32 = 0.003;
/// Hull triangles whose normals are within this angle (deg) form one candidate face.
pub const FACE_CLUSTER_DEG: f32 = 10.0;
/// Candidate faces smaller than this fraction of the hull's area are ignored.
pub const MIN_FACE_AREA_FRACTION: f32 = 0.005;
/// A resting side counts as the one the object was observed standing on when its outward
/// normal is within this angle (degrees) of the observed "down".
pub const OBSERVED_FACE_DEG: f32 = 30.0;
/// Largest hidden gap (m) between an object's lowest seen point and its board that the
/// proxy is extended over when nothing is seen in front of its bottom (a board's front edge
/// can hide that much); behind another object the gap is not limited (`SceneModel::build`).
pub const MAX_BOTTOM_EXTENSION_M: f32 = 0.12;
/// Largest RMS hull distance (m) of the seen points at which a known object placed by its
/// fit ([`SizePrior::fit_solid`]) may veto resting faces (`faces_clear_of_model`).
pub const SOLID_MAX_RMS_M: f32 = 0.005;
/// How far (m) a known object placed by its fit may reach beyond a proxy face's plane for
/// the face to stay a resting face (`faces_clear_of_model`): 0, the tolerance that gave the
/// feasible claims on held-out scenes their highest precision (a positive one lets sinking
/// faces through, a negative one vetoes faces the object truly rests on).
pub const MODEL_FACE_TOL_M: f32 = 0.0;

/// The completed cloud and the symmetry estimate behind it.
#[derive(Clone, Debug, PartialEq)]
pub struct Completion {
    /// Observed points followed by their mirrored copies (world frame).
    pub points: Vec<Point>,
    /// Horizontal unit view direction (camera towards the object).
    pub view_dir: Vec3,
    /// A point on the estimated vertical symmetry axis (z at mid height).
    pub axis: Point,
    /// Estimated extent along the view direction (m).
    pub depth_m: f32,
    /// Seen extent across the view direction (m).
    pub width_m: f32,
    /// Whether the depth came from the width prior (face-on, top not seen, no known size).
    pub depth_from_prior: bool,
    /// The depth range (m) the known object's size prior allowed, when it bounded the depth
    /// (no trusted front fit).
    pub depth_range: Option<(f32, f32)>,
    /// The known object's footprint fitted to the seen front, when the fit was trusted.
    pub front_fit: Option<FrontFit>,
    /// World pose of the known object's frame at its best 3-D fit ([`SizePrior::fit_solid`]),
    /// when the fit explains the seen points within [`SOLID_MAX_RMS_M`]; its hull there is
    /// [`SizePrior::hull_at`] of this pose.
    pub model_pose: Option<Iso>,
}

/// Completes a partial single-view cloud by a half-turn about an estimated vertical axis
/// (module docs give the derivation). `camera: None` assumes a view along +x. `prior`, the
/// known object's size prior when the label names one, sets the depth from a fit of its
/// footprint to the seen front ([`SizePrior::front_fits`]) or, failing that, keeps the
/// estimate within the range its stable poses allow ([`SizePrior::depth_range`]). With a
/// prior the whole object is also placed by its best 3-D fit (bottom at `support_z`, the top
/// of its board, when known).
pub fn complete_by_symmetry(points: &[Point], camera: Option<&Point>, prior: Option<&SizePrior>, support_z: Option<f32>) -> Completion {
    let n = points.len().max(1) as f32;
    let c = Point::from(points.iter().fold(Vec3::zeros(), |a, p| a + p.coords) / n);
    let mut v = match camera {
        Some(cam) => Vec3::new(c.x - cam.x, c.y - cam.y, 0.0),
        None => Vec3::x(),
    };
    if v.norm() < 1e-6 {
        v = Vec3::x();
    }
    let v = v.normalize();
    let u = Vec3::new(-v.y, v.x, 0.0);
    let st: Vec<(f32, f32)> = points.iter().map(|p| ((p - c).dot(&v), (p - c).dot(&u))).collect();
    let (mut s_min, mut s_max, mut t_min, mut t_max) = (f32::INFINITY, f32::NEG_INFINITY, f32::INFINITY, f32::NEG_INFINITY);
    let (mut z_min, mut z_max) = (f32::INFINITY, f32::NEG_INFINITY);
    for (p, &(s, t)) in points.iter().zip(&st) {
        s_min = s_min.min(s);
        s_max = s_max.max(s);
        t_min = t_min.min(t);
        t_max = t_max.max(t);
        z_min = z_min.min(p.z);
        z_max = z_max.max(p.z);
    }
    if points.is_empty() {
        return Completion { points: Vec::new(), view_dir: v, axis: c, depth_m: 0.0, width_m: 0.0, depth_from_prior: false, depth_range: None, front_fit: None, model_pose: None };
    }
    let width = t_max - t_min;
    let seen_depth = s_max - s_min;
    let top_seen = camera.is_some_and(|cam| cam.z > z_max + TOP_VIEW_MARGIN_M);
    // A flat top (box lid, can lid, bowl rim) seen from above spans the object's whole width
    // and shows its back edge: the seen depth extent is the depth.
    let (mut top_t_min, mut top_t_max, mut top_n) = (f32::INFINITY, f32::NEG_INFINITY, 0usize);
    for (p, &(_, t)) in points.iter().zip(&st) {
        if p.z >= z_max - FLAT_TOP_BAND_M {
            top_t_min = top_t_min.min(t);
            top_t_max = top_t_max.max(t);
            top_n += 1;
        }
    }
    let flat_top = top_seen && top_n >= FLAT_TOP_MIN_POINTS && top_t_max - top_t_min >= FLAT_TOP_WIDTH_FRACTION * width;
    // The axis depth is read at each lateral extreme: below a flat top, the mid-range of s in
    // the band (the lid's rim spans it symmetrically about the axis); otherwise the deepest s
    // (a round object's tangent point, a yawed box's side corner).
    let band_depth = |pick: &dyn Fn(f32) -> bool| {
        let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
        for &(s, t) in &st {
            if pick(t) {
                lo = lo.min(s);
                hi = hi.max(s);
            }
        }
        if flat_top { 0.5 * (lo + hi) } else { hi }
    };
    let s_right = band_depth(&|t| t <= t_min + SILHOUETTE_BAND_M);
    let s_left = band_depth(&|t| t >= t_max - SILHOUETTE_BAND_M);
    let axis_cue = s_right - s_min >= FACE_ON_EPS_M && s_left - s_min >= FACE_ON_EPS_M;
    let (mut depth, mut from_prior) = if axis_cue {
        // s_c = (s_left + s_right)/2, so depth = 2 (s_c - s_min).
        ((s_left + s_right - 2.0 * s_min).max(seen_depth), false)
    } else if top_seen {
        // Seen from above (a flat lid, or the curved top of a lying object): the seen depth
        // extent reaches the back.
        (seen_depth, false)
    } else {
        (seen_depth.max(width), width > seen_depth)
    };
    let seen_height = z_max - z_min;
    // Candidates for the 3-D fit; the depth trusts only a close front fit.
    let fits = prior.map(|p| p.front_fits(&st, seen_height, SOLID_FRONT_MAX_RMS_M)).unwrap_or_default();
    let front_fit = fits.first().copied().filter(|f| f.rms_m <= FIT_MAX_RMS_M);
    // Only consulted when no fit is trusted.
    let depth_range = if front_fit.is_none() { prior.and_then(|p| p.depth_range(width, seen_height)) } else { None };
    // The seen extent is a hard lower bound: a label that disagrees with it loses.
    if let Some(fit) = front_fit {
        depth = fit.depth_m.max(seen_depth);
        from_prior = false;
    } else if let Some((lo, hi)) = depth_range {
        depth = depth.clamp(lo, hi).max(seen_depth);
        from_prior = false;
    }
    depth = depth.max(MIN_DEPTH_M);
    let model_pose = prior.filter(|_| !fits.is_empty()).and_then(|p| {
        let stz: Vec<(f32, f32, f32)> = st.iter().zip(points).map(|(&(s, t), q)| (s, t, q.z)).collect();
        let solid = p.fit_solid(&fits, &stz, support_z.filter(|z| z.is_finite()), z_max)?;
        (solid.rms_m <= SOLID_MAX_RMS_M).then(|| p.placed_pose(&solid, &c, &v)).flatten()
    });
    let s_c = s_min + 0.5 * depth;
    let t_c = 0.5 * (t_min + t_max);
    let mut out = Vec::with_capacity(points.len() * 2);
    out.extend_from_slice(points);
    for (p, &(s, t)) in points.iter().zip(&st) {
        let ds = 2.0 * s_c - 2.0 * s;
        let dt = 2.0 * t_c - 2.0 * t;
        out.push(Point::new(p.x + ds * v.x + dt * u.x, p.y + ds * v.y + dt * u.y, p.z));
    }
    let axis = c + v * s_c + u * t_c;
    Completion {
        points: out,
        view_dir: v,
        axis: Point::new(axis.x, axis.y, 0.5 * (z_min + z_max)),
        depth_m: depth,
        width_m: width,
        depth_from_prior: from_prior,
        depth_range,
        front_fit,
        model_pose,
    }
}

/// A resting face of a proxy: put the object down on it and it stays.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StableFace {
    /// Outward unit normal in the centred frame (the object rests with this pointing down).
    pub normal: Vec3,
    /// Area of the contact polygon (m²).
    pub area_m2: f32,
    /// How far (m) the centre of mass projects inside the contact polygon.
    pub margin_m: f32,
}

/// A convex collision proxy for one object, built once per scene.
#[derive(Clone, Debug)]
pub struct ObjectProxy {
    /// Segment id of the object.
    pub segment: u32,
    /// Segment label.
    pub label: String,
    /// Observed centroid (world frame); the centred frame's origin.
    pub centroid: Point,
    /// Hull vertices in the centred frame.
    pub hull_points: Vec<Point>,
    /// The hull as a parry shape (centred frame).
    pub hull: ConvexPolyhedron,
    /// Centre of mass estimate (uniform density over the hull), centred frame.
    pub mass_centre: Point,
    /// Resting faces whose contact polygon holds the centre of mass with [`STABLE_MARGIN_M`].
    pub stable_faces: Vec<StableFace>,
    /// Bounds of the hull in the centred frame.
    pub local_bounds: Aabb,
    /// Hull volume (m³).
    pub volume_m3: f32,
    /// The completion estimate the hull was built from.
    pub depth_m: f32,
    /// Whether the depth came from the width prior.
    pub depth_from_prior: bool,
    /// Unit vector from the centroid towards the camera (centred frame; `-x` without one).
    pub toward_camera: Vec3,
    /// World pose of the label's catalogue object where its 3-D fit to the seen points was
    /// trusted ([`Completion::model_pose`]): the known shape, for a second settle opinion.
    pub known_pose: Option<Iso>,
}

impl ObjectProxy {
    /// Builds the proxy of an observed cloud. `camera` is the viewpoint (None: view along +x);
    /// `support_z` is the top of the board the object stands on, if known: the bottom is laid
    /// flat on it — points below it (by at most [`MAX_SUNK_M`], depth noise) are lifted onto it,
    /// and the footprint of the lowest [`BOTTOM_BAND_M`] of points is added at its height, which
    /// also extends a hidden bottom (hidden by the board's front edge or by an object in
    /// front) down to it; the caller decides how far that may be (`SceneModel::build`: up to
    /// [`MAX_BOTTOM_EXTENSION_M`], or any depth behind another object). `interior`, when
    /// known, is the free space of the shelf (inside its back and side walls,
    /// [`EnvModel::interior`]): an object at rest does not reach into a wall, so completed
    /// points beyond it are clamped onto it.
    ///
    /// [`EnvModel::interior`]: super::env::EnvModel::interior
    pub fn from_cloud(
        segment: u32,
        label: &str,
        points: &[Point],
        camera: Option<&Point>,
        support_z: Option<f32>,
        interior: Option<&Aabb>,
    ) -> Result<ObjectProxy, PerceptionError> {
        let finite: Vec<Point> = points.iter().copied().filter(|p| p.coords.iter().all(|x| x.is_finite())).collect();
        if finite.len() < MIN_PROXY_POINTS {
            return Err(PerceptionError::TooFewPoints { label: label.to_string(), count: finite.len(), min: MIN_PROXY_POINTS });
        }
        let n = finite.len() as f32;
        let centroid = Point::from(finite.iter().fold(Vec3::zeros(), |a, p| a + p.coords) / n);
        let denoised = denoise(&finite);
        let prior = super::size_prior::for_label(label);
        let completion = complete_by_symmetry(&denoised, camera, prior, support_z);
        let mut cloud = completion.points;
        if let Some(free) = interior {
            for p in &mut cloud {
                *p = Point::from(p.coords.sup(&free.min.coords).inf(&free.max.coords));
            }
        }
        // Rest the bottom on the board: points sunk into it (depth noise) are lifted onto its
        // top, and the footprint of the lowest seen band is laid on it (a hidden bottom is
        // extruded down; a seen one becomes exactly flat).
        let z_min = cloud.iter().map(|p| p.z).fold(f32::INFINITY, f32::min);
        if let Some(top) = support_z.filter(|t| t.is_finite()) {
            let gap = z_min - top;
            if gap >= -MAX_SUNK_M {
                for p in &mut cloud {
                    p.z = p.z.max(top);
                }
                let low = z_min.max(top) + BOTTOM_BAND_M;
                let foot: Vec<[f32; 2]> = cloud.iter().filter(|p| p.z <= low).map(|p| [p.x, p.y]).collect();
                for q in polygon::convex_hull(&foot) {
                    cloud.push(Point::new(q[0], q[1], top));
                }
            }
        }
        let thinned = voxel_thin(&cloud, HULL_VOXEL_M);
        let local: Vec<parry3d::math::Vector> = thinned.iter().map(|p| to_glam(&Point::from(p - centroid))).collect();
        let degenerate = |reason: String| PerceptionError::DegenerateHull { label: label.to_string(), reason };
        let hull_result = std::panic::catch_unwind(|| parry3d::transformation::try_convex_hull(&local));
        let (verts, tris) = match hull_result {
            Ok(Ok(h)) => h,
            Ok(Err(e)) => return Err(degenerate(e.to_string())),
            Err(_) => return Err(degenerate("convex hull computation failed".into())),
        };
        if verts.len() < 4 || tris.len() < 4 {
            return Err(degenerate("the completed cloud is flat".into()));
        }
        let hull = ConvexPolyhedron::from_convex_mesh(verts.clone(), &tris)
            .ok_or_else(|| degenerate("the completed cloud is flat or has duplicate faces".into()))?;
        let mp = hull.mass_properties(1.0);
        let volume = mp.mass();
        if !(volume.is_finite() && volume > 0.0) {
            return Err(degenerate("zero-volume hull".into()));
        }
        let mass_centre = to_point(mp.local_com);
        let mut hull_points: Vec<Point> = hull.points().iter().map(|v| to_point(*v)).collect();
        // The hull's vertex order follows rounding inside the hull algorithm; the network reads
        // a subsample that depends on it, so the vertices are put in an order of their own.
        hull_points.sort_by_key(|p| p.coords.map(|v| (v / VERTEX_ORDER_GRID_M).round() as i64).data.0[0]);
        let local_bounds = Aabb::from_points(&hull_points).ok_or_else(|| degenerate("empty hull".into()))?;
        let tri_pts: Vec<Point> = verts.iter().map(|v| to_point(*v)).collect();
        let mut stable_faces = stable_faces(&tri_pts, &tris, &hull_points, &mass_centre);
        if let Some(model) = prior.zip(completion.model_pose).map(|(p, pose)| p.hull_at(&pose)) {
            let model_local: Vec<Point> = model.iter().map(|p| Point::from(p - centroid)).collect();
            stable_faces = faces_clear_of_model(stable_faces, &hull_points, &model_local);
        }
        Ok(ObjectProxy {
            segment,
            label: label.to_string(),
            centroid,
            hull_points,
            hull,
            mass_centre,
            stable_faces,
            local_bounds,
            volume_m3: volume,
            depth_m: completion.depth_m,
            depth_from_prior: completion.depth_from_prior,
            toward_camera: camera.map(|c| c - centroid).filter(|d| d.norm() > 1e-6).map(|d| d.normalize()).unwrap_or(-Vec3::x()),
            known_pose: completion.model_pose,
        })
    }

    /// At most [`PROXY_POINTS_MAX`] hull vertices (centred frame), spread by farthest-point
    /// sampling from the vertex farthest from the centroid; for extents in guidance losses.
    pub fn proxy_points(&self) -> Vec<Point> {
        farthest_point_sample(&self.hull_points, PROXY_POINTS_MAX)
    }

    /// [`Self::proxy_points`] relative to the point `origin` (world) instead of the proxy's
    /// centroid: the completed shape the pose network reads, relative to the centroid of the
    /// cloud it was given ([`crate::model::PreparedScene::with_perception`]).
    pub fn proxy_points_relative_to(&self, origin: &Point) -> Vec<Point> {
        let shift = self.centroid - origin;
        self.proxy_points().iter().map(|p| p + shift).collect()
    }

    /// Whether the side with outward normal `normal` (centred frame) was observed: the side the
    /// object stood on (within [`OBSERVED_FACE_DEG`] of down, laid on its board) or one facing
    /// the camera. The other sides come from completion by symmetry, and resting on them is
    /// uncertain: on 60 generated scenes (`rearrange eval --suite agreement --scenes 60`) the
    /// true object sinks more than 5 mm below the proxy's contact plane on 35% of unseen stable
    /// faces, against 1.6% of seen ones.
    pub fn side_seen(&self, normal: &Vec3) -> bool {
        Self::stood_on(normal) || normal.dot(&self.toward_camera) > 0.0
    }

    /// Whether the side with outward normal `normal` (centred frame) is the one the object was
    /// observed standing on (within [`OBSERVED_FACE_DEG`] of down).
    pub fn stood_on(normal: &Vec3) -> bool {
        -normal.z >= OBSERVED_FACE_DEG.to_radians().cos()
    }

    /// Whether, turned by `rot`, the object rests on a side that was observed
    /// ([`Self::side_seen`] of the local direction that then points down).
    pub fn rests_on_seen_side(&self, rot: &Rotation3<f32>) -> bool {
        self.side_seen(&(rot.inverse() * -Vec3::z()))
    }

    /// The stable face best aligned with "down" under rotation `rot`, with the cosine between
    /// its normal (rotated) and -z; `None` when the proxy has no stable face.
    pub fn resting_face(&self, rot: &Rotation3<f32>) -> Option<(usize, f32)> {
        let down_local = rot.inverse() * -Vec3::z();
        self.stable_faces
            .iter()
            .enumerate()
            .map(|(i, f)| (i, f.normal.dot(&down_local)))
            .max_by(|a, b| a.1.total_cmp(&b.1))
    }
}

/// The resting faces a known object placed by its fit does not reach through. Resting the
/// proxy on a face with outward normal `n` puts the plane `p · n = h`, `h = max_hull p · n`,
/// on the support; the object itself reaches to `h_model = max_model p · n`, so it would sink
/// `h_model − h` into the support. Faces with `h_model − h >` [`MODEL_FACE_TOL_M`] are
/// dropped, except the one the object was seen standing on ([`ObjectProxy::stood_on`]):
/// a plan resting a known object on such a face would sink it into its support, so dropping
/// them raises both the truly valid share of feasible claims and joint success
/// (docs/results.md).
fn faces_clear_of_model(faces: Vec<StableFace>, hull_points: &[Point], model: &[Point]) -> Vec<StableFace> {
    faces
        .into_iter()
        .filter(|f| ObjectProxy::stood_on(&f.normal) || support_height(model, &f.normal) - support_height(hull_points, &f.normal) <= MODEL_FACE_TOL_M)
        .collect()
}

/// Removes depth noise: each point with a planar neighbourhood (within [`DENOISE_RADIUS_M`])
/// is projected onto the neighbourhood's least-squares plane (through the neighbours' mean,
/// normal = covariance eigenvector of the smallest eigenvalue). Without this, the hull of a
/// noisy cloud bulges out by about three noise deviations on every side.
pub fn denoise(points: &[Point]) -> Vec<Point> {
    let r = DENOISE_RADIUS_M;
    let key = |p: &Point| ((p.x / r).floor() as i64, (p.y / r).floor() as i64, (p.z / r).floor() as i64);
    let mut grid: std::collections::HashMap<(i64, i64, i64), Vec<usize>> = std::collections::HashMap::new();
    for (i, p) in points.iter().enumerate() {
        grid.entry(key(p)).or_default().push(i);
    }
    let mut nbrs: Vec<usize> = Vec::new();
    points
        .iter()
        .map(|p| {
            let (kx, ky, kz) = key(p);
            nbrs.clear();
            for dx in -1..=1 {
                for dy in -1..=1 {
                    for dz in -1..=1 {
                        if let Some(v) = grid.get(&(kx + dx, ky + dy, kz + dz)) {
                            nbrs.extend(v.iter().copied().filter(|&j| (points[j] - p).norm_squared() <= r * r));
                        }
                    }
                }
            }
            if nbrs.len() < DENOISE_MIN_NEIGHBOURS {
                return *p;
            }
            let m = nbrs.iter().fold(Vec3::zeros(), |a, &j| a + points[j].coords) / nbrs.len() as f32;
            let cov = nbrs.iter().fold(nalgebra::Matrix3::zeros(), |a, &j| {
                let d = points[j].coords - m;
                a + d * d.transpose()
            }) / nbrs.len() as f32;
            let eig = cov.symmetric_eigen();
            let mut idx = [0usize, 1, 2];
            idx.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
            let (l0, l1) = (eig.eigenvalues[idx[0]], eig.eigenvalues[idx[1]]);
            if !(l0.is_finite() && l1.is_finite()) || l0 > DENOISE_PLANARITY * l1 {
                return *p;
            }
            let n: Vec3 = eig.eigenvectors.column(idx[0]).into_owned();
            let q = p - n * (p.coords - m).dot(&n);
            if q.coords.iter().all(|v| v.is_finite()) { q } else { *p }
        })
        .collect()
}

/// Keeps, of every occupied voxel of edge `voxel`, the point farthest from the cloud's mean
/// (voxels in first-seen order). Keeping the outermost point rather than the first one keeps
/// the hull's extent (the first pick can lose up to a voxel edge at every extreme).
fn voxel_thin(points: &[Point], voxel: f32) -> Vec<Point> {
    if points.is_empty() {
        return Vec::new();
    }
    let mean = Point::from(points.iter().fold(Vec3::zeros(), |a, p| a + p.coords) / points.len() as f32);
    let mut slot: HashMap<(i64, i64, i64), usize> = HashMap::with_capacity(points.len());
    let mut kept: Vec<Point> = Vec::new();
    for p in points {
        let key = ((p.x / voxel).floor() as i64, (p.y / voxel).floor() as i64, (p.z / voxel).floor() as i64);
        match slot.get(&key) {
            Some(&i) => {
                if (p - mean).norm_squared() > (kept[i] - mean).norm_squared() {
                    kept[i] = *p;
                }
            }
            None => {
                slot.insert(key, kept.len());
                kept.push(*p);
            }
        }
    }
    kept
}

/// Grid (m) on which hull vertices are ordered (lexicographically by x, y, z cell), so the
/// order does not follow rounding in the hull algorithm.
const VERTEX_ORDER_GRID_M: f32 = 1e-4;

/// Farthest-point sampling of at most `k` points, deterministic; near-ties
/// ([`SHAPE_TIE_REL`]) go to the earliest point.
pub(crate) fn farthest_point_sample(points: &[Point], k: usize) -> Vec<Point> {
    if points.len() <= k {
        return points.to_vec();
    }
    let norms: Vec<f32> = points.iter().map(|p| p.coords.norm_squared()).collect();
    let start = first_near_max(&norms, SHAPE_TIE_REL).0;
    let mut dist: Vec<f32> = points.iter().map(|p| (p - points[start]).norm_squared()).collect();
    let mut out = vec![points[start]];
    while out.len() < k {
        let (idx, d) = first_near_max(&dist, SHAPE_TIE_REL);
        if d <= 0.0 {
            break;
        }
        let p = points[idx];
        out.push(p);
        for (di, q) in dist.iter_mut().zip(points) {
            *di = di.min((q - p).norm_squared());
        }
    }
    out
}

/// Stable resting faces of a hull given its triangles: triangle normals are clustered
/// (within [`FACE_CLUSTER_DEG`] of the cluster's largest triangle, whose normal is the face
/// direction; clusters under [`MIN_FACE_AREA_FRACTION`] of the area are dropped); for each
/// direction `n` the
/// contact polygon is the hull of the vertices within [`SUPPORT_BAND_M`] of the supporting
/// plane `max(v·n)`, and the face is stable when the centre of mass projects at least
/// [`STABLE_MARGIN_M`] inside it.
fn stable_faces(verts: &[Point], tris: &[[u32; 3]], hull_points: &[Point], com: &Point) -> Vec<StableFace> {
    let inside = Point::from(hull_points.iter().fold(Vec3::zeros(), |a, p| a + p.coords) / hull_points.len().max(1) as f32);
    let mut faces: Vec<(Vec3, f32)> = Vec::with_capacity(tris.len());
    for t in tris {
        let (Some(a), Some(b), Some(c)) = (verts.get(t[0] as usize), verts.get(t[1] as usize), verts.get(t[2] as usize)) else {
            continue;
        };
        let cr = (b - a).cross(&(c - a));
        let area = 0.5 * cr.norm();
        if area <= 0.0 {
            continue;
        }
        let mut nrm = cr.normalize();
        let mid = Point::from((a.coords + b.coords + c.coords) / 3.0);
        if nrm.dot(&(mid - inside)) < 0.0 {
            nrm = -nrm;
        }
        faces.push((nrm, area));
    }
    let total: f32 = faces.iter().map(|f| f.1).sum();
    faces.sort_by(|a, b| b.1.total_cmp(&a.1));
    let cos_tol = FACE_CLUSTER_DEG.to_radians().cos();
    let mut used = vec![false; faces.len()];
    let mut out = Vec::new();
    for i in 0..faces.len() {
        if used[i] {
            continue;
        }
        let seed = faces[i].0;
        let mut sum = Vec3::zeros();
        let mut area = 0.0;
        for j in i..faces.len() {
            if !used[j] && faces[j].0.dot(&seed) >= cos_tol {
                used[j] = true;
                sum += faces[j].0 * faces[j].1;
                area += faces[j].1;
            }
        }
        if area < MIN_FACE_AREA_FRACTION * total || sum.norm() <= 0.0 {
            continue;
        }
        // The largest triangle's normal (an exact hull face normal), so that turning it to
        // -z lays that face flat rather than an average of nearby faces.
        let n = seed;
        if let Some(face) = face_support(hull_points, com, &n) {
            if face.margin_m >= STABLE_MARGIN_M {
                out.push(face);
            }
        }
    }
    out
}

/// The support height `max_p p · n` of points along `n`: the plane a body touches when it
/// rests on its side `n`; −∞ for no points.
pub(crate) fn support_height(points: &[Point], n: &Vec3) -> f32 {
    points.iter().map(|p| p.coords.dot(n)).fold(f32::NEG_INFINITY, f32::max)
}

/// Contact polygon of the hull resting on the plane with outward normal `n` (pointing down
/// into the support), and the centre of mass's margin inside it.
pub(crate) fn face_support(hull_points: &[Point], com: &Point, n: &Vec3) -> Option<StableFace> {
    let h = support_height(hull_points, n);
    if !h.is_finite() {
        return None;
    }
    // Orthonormal basis (e1, e2) of the plane ⊥ n.
    let helper = if n.z.abs() < 0.9 { Vec3::z() } else { Vec3::x() };
    let e1 = n.cross(&helper).normalize();
    let e2 = n.cross(&e1);
    let band: Vec<[f32; 2]> = hull_points
        .iter()
        .filter(|p| p.coords.dot(n) >= h - SUPPORT_BAND_M)
        .map(|p| [p.coords.dot(&e1), p.coords.dot(&e2)])
        .collect();
    let poly = polygon::convex_hull(&band);
    let margin = polygon::signed_distance(&poly, [com.coords.dot(&e1), com.coords.dot(&e2)]);
    Some(StableFace { normal: *n, area_m2: polygon::area(&poly).abs(), margin_m: margin })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use parry3d::query::PointQuery;

    /// Points on the camera-visible faces of an axis-aligned box `[min, max]` seen from
    /// `cam` (faces whose outward normal points towards the camera), on a `step` grid.
    pub(crate) fn visible_box_points(min: Point, max: Point, cam: Point, step: f32) -> Vec<Point> {
        let mut out = Vec::new();
        let c = nalgebra::center(&min, &max);
        let grid = |a0: f32, a1: f32| {
            let n = ((a1 - a0) / step).ceil().max(1.0) as usize;
            (0..=n).map(move |i| a0 + (a1 - a0) * i as f32 / n as f32)
        };
        for axis in 0..3 {
            for side in [0, 1] {
                let coord = if side == 0 { min[axis] } else { max[axis] };
                let mut nrm = Vec3::zeros();
                nrm[axis] = if side == 0 { -1.0 } else { 1.0 };
                let mut fc = c;
                fc[axis] = coord;
                if (cam - fc).dot(&nrm) <= 0.0 {
                    continue;
                }
                let (a, b) = ((axis + 1) % 3, (axis + 2) % 3);
                for u in grid(min[a], max[a]) {
                    for v in grid(min[b], max[b]) {
                        let mut p = Point::origin();
                        p[axis] = coord;
                        p[a] = u;
                        p[b] = v;
                        out.push(p);
                    }
                }
            }
        }
        out
    }

    /// Volume IoU of a proxy (placed at its centroid) against an axis-aligned box, on a grid.
    pub(crate) fn iou_with_box(proxy: &ObjectProxy, min: Point, max: Point) -> f32 {
        let lo = min.inf(&(proxy.centroid + proxy.local_bounds.min.coords));
        let hi = max.sup(&(proxy.centroid + proxy.local_bounds.max.coords));
        let n = 40;
        let (mut inter, mut uni) = (0usize, 0usize);
        for i in 0..n {
            for j in 0..n {
                for k in 0..n {
                    let f = |a: f32, b: f32, s: usize| a + (b - a) * (s as f32 + 0.5) / n as f32;
                    let p = Point::new(f(lo.x, hi.x, i), f(lo.y, hi.y, j), f(lo.z, hi.z, k));
                    let in_box = p.x >= min.x && p.x <= max.x && p.y >= min.y && p.y <= max.y && p.z >= min.z && p.z <= max.z;
                    let in_proxy = proxy.hull.contains_local_point(to_glam(&Point::from(p - proxy.centroid)));
                    inter += (in_box && in_proxy) as usize;
                    uni += (in_box || in_proxy) as usize;
                }
            }
        }
        inter as f32 / uni.max(1) as f32
    }

    #[test]
    fn face_on_box_seen_from_above_is_completed() {
        let (min, max) = (Point::new(0.5, -0.05, 0.0), Point::new(0.6, 0.05, 0.2));
        let cam = Point::new(-0.5, 0.0, 0.6);
        let pts = visible_box_points(min, max, cam, 0.005);
        let proxy = ObjectProxy::from_cloud(1, "box", &pts, Some(&cam), Some(0.0), None).unwrap();
        let iou = iou_with_box(&proxy, min, max);
        assert!(iou > 0.85, "iou {iou}");
        // upright box: the bottom (-z) is a stable face
        let up = proxy.resting_face(&Rotation3::identity()).unwrap();
        assert!(up.1 > 0.99);
        assert!(proxy.proxy_points().len() <= PROXY_POINTS_MAX);
        let com = proxy.centroid + proxy.mass_centre.coords;
        assert!((com - nalgebra::center(&min, &max)).norm() < 0.01, "com {com}");
    }

    #[test]
    fn completion_stops_at_the_shelf_walls() {
        // A box 10 cm wide but only 4 cm deep against a back wall at x = 0.54, seen face-on
        // at its own height (top unseen): the depth prior (depth = width) would reach 6 cm
        // into the wall.
        let (min, max) = (Point::new(0.5, -0.05, 0.0), Point::new(0.54, 0.05, 0.2));
        let cam = Point::new(-0.5, 0.0, 0.1);
        let pts = visible_box_points(min, max, cam, 0.005);
        let free = Aabb { min: Point::new(f32::NEG_INFINITY, -0.3, f32::NEG_INFINITY), max: Point::new(0.54, 0.3, f32::INFINITY) };
        let open = ObjectProxy::from_cloud(1, "box", &pts, Some(&cam), Some(0.0), None).unwrap();
        let walled = ObjectProxy::from_cloud(1, "box", &pts, Some(&cam), Some(0.0), Some(&free)).unwrap();
        let back = |p: &ObjectProxy| p.centroid.x + p.local_bounds.max.x;
        assert!(back(&open) > 0.56, "the unclamped proxy reaches into the wall: {}", back(&open));
        assert!(back(&walled) <= 0.54 + 1e-4, "clamped at the wall: {}", back(&walled));
        assert!(iou_with_box(&walled, min, max) > iou_with_box(&open, min, max));
    }

    #[test]
    fn yawed_box_and_cylinder_are_completed_without_top() {
        // Box rotated 30° about z, camera level with its middle (top unseen).
        let cam = Point::new(-0.5, 0.1, 0.1);
        let rot = Rotation3::from_axis_angle(&Vec3::z_axis(), 0.5);
        let (hx, hy, hz) = (0.08, 0.03, 0.1);
        let centre = Point::new(0.6, 0.0, 0.1);
        let mut pts = Vec::new();
        let corners: Vec<Vec3> = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)].iter().map(|&(a, b)| rot * Vec3::new(a * hx, b * hy, 0.0)).collect();
        for i in 0..4 {
            let (a, b) = (corners[i], corners[(i + 1) % 4]);
            let nrm = Vec3::new((b - a).y, -(b - a).x, 0.0); // outward for CCW
            let mid = centre + (a + b) * 0.5;
            if nrm.dot(&(cam - mid)) <= 0.0 {
                continue;
            }
            for s in 0..=30 {
                for zk in 0..=40 {
                    let p = centre + a + (b - a) * (s as f32 / 30.0);
                    pts.push(Point::new(p.x, p.y, -hz + 0.1 + 2.0 * hz * zk as f32 / 40.0));
                }
            }
        }
        let proxy = ObjectProxy::from_cloud(2, "yawed", &pts, Some(&cam), None, None).unwrap();
        assert!(!proxy.depth_from_prior);
        // true volume 0.16*0.06*0.2
        let true_vol = 8.0 * hx * hy * hz;
        assert!((proxy.volume_m3 / true_vol - 1.0).abs() < 0.2, "vol {} vs {}", proxy.volume_m3, true_vol);

        // Cylinder r = 4 cm, front half visible.
        let cam = Point::new(-0.4, 0.0, 0.05);
        let mut pts = Vec::new();
        for a in 0..40 {
            let th = std::f32::consts::PI * (0.5 + a as f32 / 39.0);
            for zk in 0..30 {
                pts.push(Point::new(0.5 + 0.04 * th.cos(), 0.04 * th.sin(), 0.12 * zk as f32 / 29.0));
            }
        }
        let proxy = ObjectProxy::from_cloud(3, "can", &pts, Some(&cam), None, None).unwrap();
        let true_vol = std::f32::consts::PI * 0.04 * 0.04 * 0.12;
        assert!((proxy.volume_m3 / true_vol - 1.0).abs() < 0.15, "vol {} vs {}", proxy.volume_m3, true_vol);
        let com = proxy.centroid + proxy.mass_centre.coords;
        assert!((com.x - 0.5).abs() < 0.006, "com {com}");
    }

    #[test]
    fn faces_the_known_object_reaches_through_are_dropped() {
        // The proxy is 10 cm deep along x; the known object, 15 cm deep, reaches 5 cm past
        // its back face: resting on that face would sink it. The other faces stay.
        let corners = |dx: f32| -> Vec<Point> { (0..8).map(|k| Point::new(if k & 1 == 0 { -0.05 } else { dx - 0.05 }, if k & 2 == 0 { -0.04 } else { 0.04 }, if k & 4 == 0 { -0.05 } else { 0.05 })).collect() };
        let hull = corners(0.10);
        let com = Point::origin();
        let normals = [Vec3::x(), -Vec3::x(), Vec3::y(), -Vec3::y(), Vec3::z(), -Vec3::z()];
        let faces: Vec<StableFace> = normals.iter().filter_map(|n| face_support(&hull, &com, n)).collect();
        assert_eq!(faces.len(), 6);
        let kept = faces_clear_of_model(faces.clone(), &hull, &corners(0.15));
        assert_eq!(kept.len(), 5);
        assert!(kept.iter().all(|f| f.normal != Vec3::x()));
        // The same object placed inside the proxy vetoes nothing.
        assert_eq!(faces_clear_of_model(faces, &hull, &corners(0.10)).len(), 6);
    }

    #[test]
    fn too_few_points_is_an_error() {
        let err = ObjectProxy::from_cloud(1, "tiny", &[Point::origin(); 3], None, None, None).unwrap_err();
        assert!(matches!(err, PerceptionError::TooFewPoints { .. }));
        let flat: Vec<Point> = (0..10).map(|i| Point::new(0.0, i as f32 * 0.01, 0.0)).collect();
        assert!(ObjectProxy::from_cloud(1, "line", &flat, None, None, None).is_err());
    }
}
