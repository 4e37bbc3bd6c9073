//! Known-object size prior: the depth a single view cannot see, from the object's known
//! shape.
//!
//! A segment's label names an object of the catalogue (the planner's object database, the
//! same one the goal's nouns resolve against). Such an object rests on one of its stable
//! poses, turned by some yaw θ about z, so its footprint is one of a few known convex polygons
//! `F_k` (one per stable pose `k`, of height `h_k`). Seen from a horizontal view direction `v`
//! (lateral direction `u`), the footprint spans
//!
//! `w_k(θ) = extent of R(θ) F_k along u` (the width the camera sees) and
//! `d_k(θ) = extent of R(θ) F_k along v` (the depth it cannot see).
//!
//! Occlusion only hides parts, so the true height is at least the seen one (less a noise
//! tolerance), and the bottom may be hidden by up to a board edge's or a neighbour's height:
//! the rests that fit the seen height `h` are those with
//! `h − HEIGHT_BELOW_TOL ≤ h_k ≤ h + HEIGHT_ABOVE_TOL` (`Rest::fits_height`).
//!
//! * [`SizePrior::front_fits`] finds the rest, yaw and shift whose footprint's front edge best
//!   matches the seen front contour; its depth `d_k(θ)` is the object's depth. This is what
//!   completion uses first (a lying bottle, whose mirror image under-reaches its back; a box
//!   seen face-on, which gives the mirror no axis cue).
//! * When no fit is close enough, [`SizePrior::depth_range`] bounds the depth: every rest and
//!   yaw consistent with the seen width, `w_k(θ) ≥ w − WIDTH_TOL`, gives a possible depth, and
//!   the mirror estimate is clamped between the smallest and the largest.
//!
//! * [`SizePrior::fit_solid`] scores the best front fits in 3-D: each seen point's distance
//!   to the object's hull in the fitted pose, bottom on its board. [`SizePrior::placed_pose`]
//!   then places the whole object, which vetoes the proxy's resting faces it reaches through
//!   (`proxy::faces_clear_of_model`) and joins the settle as a known shape (`physics::settle_candidate`).
//!
//! Labels outside the catalogue get no prior and keep the plain completion.

use crate::geometry::convert::{to_glam, to_point};
use crate::geometry::{Iso, Point, Vec3};
use crate::catalog::catalog;
use nalgebra::{Rotation3, UnitQuaternion};
use parry3d::shape::ConvexPolyhedron;
use std::sync::OnceLock;

/// Seen width may exceed the true width by this much (depth noise at the silhouette, m).
pub const PRIOR_WIDTH_TOL_M: f32 = 0.01;
/// Seen height may exceed the true resting height by this much (m).
pub const PRIOR_HEIGHT_BELOW_TOL_M: f32 = 0.01;
/// The true resting height may exceed the seen height by this much (a bottom hidden behind a
/// board's front edge or a neighbour, a top cut by the board above; m).
pub const PRIOR_HEIGHT_ABOVE_TOL_M: f32 = 0.06;

/// One stable rest of a known object: its height, its footprint (convex, about the object's
/// origin), and the rotation and lowest point that place the object's hull in it.
#[derive(Clone, Debug, PartialEq)]
struct Rest {
    height_m: f32,
    footprint: Vec<[f32; 2]>,
    /// Object frame to rest frame (the stable pose's rotation).
    rotation: Rotation3<f32>,
    /// Lowest z of the rotated hull (m).
    z_lo: f32,
    /// Whether an object comes to rest on it robustly ([`crate::sim::place::usable_pose`]:
    /// tipping it takes at least 8°); only such rests are fitted.
    robust: bool,
}

impl Rest {
    /// Whether this rest's height is consistent with a seen height (module docs).
    fn fits_height(&self, seen_height_m: f32) -> bool {
        self.height_m >= seen_height_m - PRIOR_HEIGHT_BELOW_TOL_M && self.height_m <= seen_height_m + PRIOR_HEIGHT_ABOVE_TOL_M
    }

    /// The footprint turned by each of the [`FIT_YAW_STEPS`] yaws of the front-contour fit.
    fn turned(&self) -> Vec<TurnedFootprint> {
        (0..FIT_YAW_STEPS).map(|k| TurnedFootprint::new(&self.footprint, fit_yaw(k))).collect()
    }
}

/// A footprint turned by a yaw, as `(s, t)` points, with its extents and the edges of its
/// front (the side facing the camera, smallest `s`) sorted by `t`, for [`Self::front_at`].
#[derive(Clone, Debug, PartialEq)]
struct TurnedFootprint {
    /// Extent along the view direction `s` (lowest, highest).
    s_range: (f32, f32),
    /// Extent along the lateral direction `t` (lowest, highest).
    t_range: (f32, f32),
    /// Front edges as (end with the smaller `t`, end with the larger `t`), by ascending `t`.
    front: Vec<([f32; 2], [f32; 2])>,
}

impl TurnedFootprint {
    fn new(footprint: &[[f32; 2]], theta: f32) -> TurnedFootprint {
        let poly = turn(footprint, theta);
        let (s_range, t_range) = extents(&poly);
        let edges: Vec<([f32; 2], [f32; 2])> = (0..poly.len())
            .map(|k| {
                let (a, b) = (poly[k], poly[(k + 1) % poly.len()]);
                if a[1] <= b[1] { (a, b) } else { (b, a) }
            })
            .collect();
        // An edge is on the front when no other edge is nearer the camera at its middle
        // (edges along the view, of one `t`, are kept: they are the front at that `t`).
        let mut front: Vec<([f32; 2], [f32; 2])> = edges
            .iter()
            .copied()
            .filter(|&(lo, hi)| {
                if hi[1] - lo[1] < EDGE_ALONG_VIEW_M {
                    return true;
                }
                let t = 0.5 * (lo[1] + hi[1]);
                let own = edge_s(lo, hi, t);
                edges.iter().all(|&(l, h)| t < l[1] || t > h[1] || edge_s(l, h, t) >= own - FRONT_EDGE_EPS_M)
            })
            .collect();
        front.sort_by(|a, b| a.0[1].total_cmp(&b.0[1]));
        TurnedFootprint { s_range, t_range, front }
    }

    /// The front edge `s` at lateral offset `t`: the smallest `s` of the footprint on the line
    /// `t = const`, `None` outside it. Front edges overlap only at shared ends, so those that
    /// hold `t` are found by a binary search and a short walk back.
    fn front_at(&self, t: f32) -> Option<f32> {
        let end = self.front.partition_point(|e| e.0[1] <= t);
        let mut best: Option<f32> = None;
        for &(lo, hi) in self.front[..end].iter().rev() {
            if hi[1] < t {
                break;
            }
            let s = edge_s(lo, hi, t);
            best = Some(best.map_or(s, |x: f32| x.min(s)));
        }
        best
    }
}

/// `footprint` turned by `theta` about z, as `(s, t)` = (along the view, lateral) points.
fn turn(footprint: &[[f32; 2]], theta: f32) -> Vec<[f32; 2]> {
    let (sn, cs) = theta.sin_cos();
    footprint.iter().map(|p| [cs * p[0] - sn * p[1], sn * p[0] + cs * p[1]]).collect()
}

/// The `(lowest, highest)` extents of `(s, t)` points along `s` and along `t`.
fn extents(points: &[[f32; 2]]) -> ((f32, f32), (f32, f32)) {
    let range = |k: usize| points.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), p| (a.min(p[k]), b.max(p[k])));
    (range(0), range(1))
}

/// `s` of the edge from `lo` to `hi` (`lo[1] ≤ t ≤ hi[1]`) at lateral offset `t`; the
/// nearer end for an edge along the view.
fn edge_s(lo: [f32; 2], hi: [f32; 2], t: f32) -> f32 {
    if hi[1] - lo[1] < 1e-9 { lo[0].min(hi[0]) } else { lo[0] + (hi[0] - lo[0]) * (t - lo[1]) / (hi[1] - lo[1]) }
}

/// Lateral span (m) below which a footprint edge counts as running along the view.
const EDGE_ALONG_VIEW_M: f32 = 1e-6;
/// Slack (m) when deciding whether an edge is on a footprint's front.
const FRONT_EDGE_EPS_M: f32 = 1e-6;

/// The stable rests of one known object.
#[derive(Debug)]
pub struct SizePrior {
    rests: Vec<Rest>,
    /// Hull vertices of the object (object frame).
    hull: Vec<Point>,
    /// Outward planes `(n, b)` of the hull, `n · p ≤ b` inside (object frame).
    planes: Vec<(Vec3, f32)>,
    /// Per robust rest, its footprint at every fit yaw (empty for the others); built on the
    /// first fit.
    turned: OnceLock<Vec<Vec<TurnedFootprint>>>,
}

impl SizePrior {
    /// The prior of an object with hull vertices `vertices` (object frame) resting in each
    /// of `rotations`; `None` when the vertices span no volume.
    fn from_solid(vertices: &[Point], rotations: impl Iterator<Item = (Rotation3<f32>, bool)>) -> Option<SizePrior> {
        let pts: Vec<_> = vertices.iter().map(to_glam).collect();
        // parry merges coplanar hull triangles into polygonal faces: one plane each.
        let poly = ConvexPolyhedron::from_convex_hull(&pts)?;
        let hull: Vec<Point> = poly.points().iter().map(|v| to_point(*v)).collect();
        let adjacent = poly.vertices_adj_to_face();
        let planes: Vec<(Vec3, f32)> = poly
            .faces()
            .iter()
            .filter_map(|f| {
                let n = Vec3::new(f.normal.x, f.normal.y, f.normal.z);
                let on_face = hull.get(*adjacent.get(f.first_vertex_or_edge as usize)? as usize)?;
                Some((n, n.dot(&on_face.coords)))
            })
            .collect();
        if hull.len() < 4 || planes.len() < 4 {
            return None;
        }
        let rests = rotations
            .map(|(rotation, robust)| {
                let verts: Vec<Point> = hull.iter().map(|v| rotation * v).collect();
                let (lo, hi) = verts.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), v| (lo.min(v.z), hi.max(v.z)));
                let xy: Vec<[f32; 2]> = verts.iter().map(|v| [v.x, v.y]).collect();
                Rest { height_m: hi - lo, footprint: crate::geometry::polygon::convex_hull(&xy), rotation, z_lo: lo, robust }
            })
            .collect();
        Some(SizePrior { rests, hull, planes, turned: OnceLock::new() })
    }

    /// The turned footprints ([`FIT_YAW_STEPS`] yaws) of each robust rest consistent with a
    /// seen height. With each, the rest's index.
    fn turned_rests_of_height(&self, seen_height_m: f32) -> impl Iterator<Item = (usize, &Vec<TurnedFootprint>)> {
        let turned = self.turned.get_or_init(|| self.rests.iter().map(|r| if r.robust { r.turned() } else { Vec::new() }).collect());
        self.rests.iter().zip(turned).enumerate().filter(move |(_, (r, _))| r.robust && r.fits_height(seen_height_m)).map(|(i, (_, t))| (i, t))
    }

    /// World pose of the object frame at a 3-D fit. The fit's `(s, t)` frame has its origin
    /// at `centre` (x, y) and `s` along the horizontal unit `view_dir`. A rest-frame point
    /// `(x, y)` lies at `(s, t) = R(yaw) (x, y) + (Δs, Δt)`, and `(s, t)` at
    /// `centre + s v + t u` with `u = ẑ × v`, so the object turns by
    /// `R = R_z(atan2(v_y, v_x) + yaw) R_rest` and its origin lands at
    /// `centre + Δs v + Δt u`, lifted so that its bottom is at the fit's `bottom_z`.
    pub fn placed_pose(&self, fit: &SolidFit, centre: &Point, view_dir: &Vec3) -> Option<Iso> {
        let rest = self.rests.get(fit.front.rest)?;
        let heading = view_dir.y.atan2(view_dir.x) + fit.front.yaw_rad;
        let rotation = Rotation3::from_axis_angle(&Vec3::z_axis(), heading) * rest.rotation;
        let u = Vec3::new(-view_dir.y, view_dir.x, 0.0);
        let (ds, dt) = fit.front.shift;
        let xy = centre.coords + view_dir * ds + u * dt;
        let origin = Vec3::new(xy.x, xy.y, fit.bottom_z - rest.z_lo);
        Some(Iso::from_parts(origin.into(), UnitQuaternion::from_rotation_matrix(&rotation)))
    }

    /// The object's hull vertices placed in the world by `pose` (e.g. [`Self::placed_pose`]).
    pub fn hull_at(&self, pose: &Iso) -> Vec<Point> {
        self.hull.iter().map(|v| pose * v).collect()
    }
}

/// The prior of the catalogue object named `label` (its snake_case name, or a numbered repeat
/// of it such as `mug_2`: [`crate::catalog::label_lookups`]), if there is one.
pub fn for_label(label: &str) -> Option<&'static SizePrior> {
    static PRIORS: OnceLock<Vec<(&'static str, SizePrior)>> = OnceLock::new();
    let priors = PRIORS.get_or_init(|| {
        catalog()
            .iter()
            .filter_map(|o| Some((o.name, SizePrior::from_solid(&o.mesh.vertices, o.stable_poses.iter().map(|sp| (sp.rotation, crate::sim::place::usable_pose(sp))))?)))
            .collect()
    });
    let find = |label: &str| priors.iter().find(|(name, _)| *name == label).map(|(_, p)| p);
    crate::catalog::label_lookups(label).find_map(find)
}

impl SizePrior {
    /// The prior of a box-shaped object `x × y × z` standing on each of its faces (tests).
    #[cfg(test)]
    pub(crate) fn cuboid(x: f32, y: f32, z: f32) -> SizePrior {
        let corners: Vec<Point> = (0..8).map(|k| Point::new(if k & 1 == 0 { -x } else { x } / 2.0, if k & 2 == 0 { -y } else { y } / 2.0, if k & 4 == 0 { -z } else { z } / 2.0)).collect();
        let quarter = std::f32::consts::FRAC_PI_2;
        let rotations = [Rotation3::identity(), Rotation3::from_axis_angle(&Vec3::x_axis(), quarter), Rotation3::from_axis_angle(&Vec3::y_axis(), quarter)];
        SizePrior::from_solid(&corners, rotations.into_iter().map(|r| (r, true))).expect("a box has volume")
    }

    /// The smallest and largest depth along the view (m) of any stable pose and yaw whose
    /// width and height are consistent with the seen `width_m` and `height_m` (module docs);
    /// `None` when none is (the label does not describe what was seen).
    /// The yaws are the fit's over the first half-turn: extents repeat every 180°.
    pub fn depth_range(&self, width_m: f32, height_m: f32) -> Option<(f32, f32)> {
        let mut range: Option<(f32, f32)> = None;
        for rest in self.rests.iter().filter(|r| r.fits_height(height_m)) {
            for k in 0..FIT_YAW_STEPS / 2 {
                let ((v_lo, v_hi), (u_lo, u_hi)) = extents(&turn(&rest.footprint, fit_yaw(k)));
                if u_hi - u_lo < width_m - PRIOR_WIDTH_TOL_M {
                    continue;
                }
                let depth = v_hi - v_lo;
                range = Some(range.map_or((depth, depth), |(lo, hi)| (lo.min(depth), hi.max(depth))));
            }
        }
        range
    }
}

/// Width (m) of the lateral bins of the front-contour fit.
pub const FIT_BIN_M: f32 = 0.005;
/// Largest RMS misfit (m) of a front-contour fit that is trusted.
pub const FIT_MAX_RMS_M: f32 = 0.004;
/// How far (m) the seen front may reach beyond a fitted footprint's sides: depth noise at
/// the silhouette, where the view grazes the surface, widens a standing can by 1-2 mm, and
/// without it 75% of the tomato soup and master chef cans of 200 held-out scenes got no fit.
pub const FIT_SILHOUETTE_TOL_M: f32 = 0.003;
/// Largest RMS misfit (m) of the seen front at which a rest and yaw is still tried in 3-D by
/// [`SizePrior::fit_solid`], whose own misfit decides whether the object is placed. A lying
/// bottle's front is noisier than its whole shape: with only the fits within
/// [`FIT_MAX_RMS_M`] as candidates, nearly half of the bleach bottles would get no 3-D fit.
pub const SOLID_FRONT_MAX_RMS_M: f32 = 0.012;
/// Fewest lateral bins with points for a front-contour fit.
pub const FIT_MIN_BINS: usize = 6;
/// Yaw steps over the full turn for the front-contour fit (a footprint's front is not
/// symmetric under a half-turn).
pub const FIT_YAW_STEPS: usize = 180;

/// The `k`-th yaw (rad) of the front-contour fit, `2π k / FIT_YAW_STEPS`.
fn fit_yaw(k: usize) -> f32 {
    std::f32::consts::TAU * k as f32 / FIT_YAW_STEPS as f32
}

/// A known object's footprint fitted to the seen front of its cloud.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrontFit {
    /// Extent of the fitted footprint along the view direction (m).
    pub depth_m: f32,
    /// RMS misfit of the front contour (m).
    pub rms_m: f32,
    /// Index of the fitted rest (the catalogue object's stable pose).
    pub rest: usize,
    /// Yaw of the footprint in the `(s, t)` frame (rad).
    pub yaw_rad: f32,
    /// Shift `(Δs, Δt)` of the footprint's origin from the cloud's centroid (m).
    pub shift: (f32, f32),
}

impl SizePrior {
    /// Fits the stable rests and yaws of the object to the front of a cloud seen along `v`:
    /// `points` are `(s, t)` = (depth along `v`, lateral offset along `u`), `height_m` the seen
    /// height. The seen front contour `s_obs(t)` (the nearest point per [`FIT_BIN_M`] bin of
    /// `t`) is compared with each rotated footprint's front edge `f(t)` shifted by `(Δs, Δt)`:
    /// for a given `Δt` the best `Δs` is the mean of `s_obs(t) − f(t − Δt)`, and the misfit is
    /// the RMS of what remains. `Δt` ranges over the shifts that keep every seen bin inside
    /// the footprint (the object may reach beyond what was seen, hidden by a neighbour), or
    /// at most [`FIT_SILHOUETTE_TOL_M`] past its sides (such bins are left out of the misfit).
    /// Returns, for every rest and yaw, its best shift when that fits within `max_rms_m`,
    /// best first: [`FIT_MAX_RMS_M`] for the fit that sets a depth, the looser
    /// [`SOLID_FRONT_MAX_RMS_M`] for the candidates of [`Self::fit_solid`].
    pub fn front_fits(&self, points: &[(f32, f32)], height_m: f32, max_rms_m: f32) -> Vec<FrontFit> {
        let (t_min, t_max) = points.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), p| (a.min(p.1), b.max(p.1)));
        if !(t_max > t_min) {
            return Vec::new();
        }
        let bins = ((t_max - t_min) / FIT_BIN_M).floor() as usize + 1;
        let mut front = vec![f32::INFINITY; bins];
        for &(s, t) in points {
            let k = (((t - t_min) / FIT_BIN_M) as usize).min(bins - 1);
            front[k] = front[k].min(s);
        }
        let seen: Vec<(f32, f32)> = front.iter().enumerate().filter(|(_, s)| s.is_finite()).map(|(k, &s)| (t_min + (k as f32 + 0.5) * FIT_BIN_M, s)).collect();
        if seen.len() < FIT_MIN_BINS {
            return Vec::new();
        }
        let mut fits: Vec<FrontFit> = Vec::new();
        let mut diffs: Vec<f32> = Vec::with_capacity(seen.len());
        for (rest, turned_rest) in self.turned_rests_of_height(height_m) {
            for (k, turned) in turned_rest.iter().enumerate() {
                let (p_lo, p_hi) = turned.t_range;
                let (s_lo, s_hi) = turned.s_range;
                // Shifts Δt with [t_min, t_max] inside [p_lo + Δt, p_hi + Δt], up to the
                // silhouette tolerance on either side.
                let (dt_lo, dt_hi) = (t_max - p_hi - FIT_SILHOUETTE_TOL_M, t_min - p_lo + FIT_SILHOUETTE_TOL_M);
                if dt_lo > dt_hi + 1e-6 {
                    continue;
                }
                let steps = ((dt_hi - dt_lo) / FIT_BIN_M).ceil() as usize;
                let mut best: Option<FrontFit> = None;
                for j in 0..=steps {
                    let dt = if steps == 0 { 0.5 * (dt_lo + dt_hi) } else { dt_lo + (dt_hi - dt_lo) * j as f32 / steps as f32 };
                    // s_obs(t) − f(t − Δt) per seen bin. A bin beyond the footprint's side by
                    // at most the silhouette tolerance is left out (grazing-angle noise); one
                    // farther out rules the shift out.
                    diffs.clear();
                    let inside = seen.iter().all(|&(t, s)| match turned.front_at(t - dt) {
                        Some(f) => {
                            diffs.push(s - f);
                            true
                        }
                        None => t - dt >= p_lo - FIT_SILHOUETTE_TOL_M && t - dt <= p_hi + FIT_SILHOUETTE_TOL_M,
                    });
                    if !inside || diffs.len() < FIT_MIN_BINS {
                        continue;
                    }
                    let mean = diffs.iter().sum::<f32>() / diffs.len() as f32;
                    let rms = (diffs.iter().map(|d| (d - mean).powi(2)).sum::<f32>() / diffs.len() as f32).sqrt();
                    if rms <= max_rms_m && best.is_none_or(|b| rms < b.rms_m) {
                        let yaw_rad = fit_yaw(k);
                        best = Some(FrontFit { depth_m: s_hi - s_lo, rms_m: rms, rest, yaw_rad, shift: (mean, dt) });
                    }
                }
                fits.extend(best);
            }
        }
        // Stable: among equal misfits the first found stays first.
        fits.sort_by(|a, b| a.rms_m.total_cmp(&b.rms_m));
        fits
    }

    /// The front fit (of `fits`) whose whole object best explains the seen cloud in 3-D:
    /// `points` are `(s, t, z)`, `bottom_z` the height of the object's bottom when known
    /// (its board), else it hangs from the seen top `top_z`. Each seen point `p`, taken into
    /// the object frame, has the hull distance `d(p) = max_i (n_i · p − b_i)` (positive
    /// outside, minus the depth to the nearest face inside); the misfit is the RMS of `d`,
    /// each term clipped at [`SOLID_CLIP_M`] (a concave object's inner wall). Only the
    /// [`SOLID_CANDIDATES`] best front fits are tried.
    pub fn fit_solid(&self, fits: &[FrontFit], points: &[(f32, f32, f32)], bottom_z: Option<f32>, top_z: f32) -> Option<SolidFit> {
        let stride = (points.len() / SOLID_POINTS).max(1);
        let sample: Vec<(f32, f32, f32)> = points.iter().step_by(stride).copied().collect();
        if sample.is_empty() {
            return None;
        }
        let mut best: Option<SolidFit> = None;
        for fit in fits.iter().take(SOLID_CANDIDATES) {
            let Some(rest) = self.rests.get(fit.rest) else { continue };
            let bottom = bottom_z.unwrap_or(top_z - rest.height_m);
            let (sn, cs) = fit.yaw_rad.sin_cos();
            let back = rest.rotation.inverse();
            let mut sum = 0.0f32;
            for &(s, t, z) in &sample {
                // (s, t) = R(yaw) (x, y) + shift, so (x, y) = R(−yaw) ((s, t) − shift).
                let (ds, dt) = (s - fit.shift.0, t - fit.shift.1);
                let p = back * Point::new(cs * ds + sn * dt, -sn * ds + cs * dt, z - bottom + rest.z_lo);
                let d = self.planes.iter().map(|(n, b)| n.dot(&p.coords) - b).fold(f32::NEG_INFINITY, f32::max);
                sum += d.clamp(-SOLID_CLIP_M, SOLID_CLIP_M).powi(2);
            }
            let rms = (sum / sample.len() as f32).sqrt();
            // A symmetric object fits as well turned by its symmetry (a box by 180°): such ties,
            // decided by rounding alone, go to the yaw nearest the line of sight, so the choice
            // does not depend on the frame the points came in.
            let better = |b: &SolidFit| rms < b.rms_m - SOLID_TIE_M || (rms <= b.rms_m + SOLID_TIE_M && yaw_from_sight(fit.yaw_rad) < yaw_from_sight(b.front.yaw_rad));
            if best.is_none_or(|b| better(&b)) {
                best = Some(SolidFit { front: *fit, bottom_z: bottom, rms_m: rms });
            }
        }
        best
    }
}

/// Front fits tried in 3-D by [`SizePrior::fit_solid`].
pub const SOLID_CANDIDATES: usize = 64;
/// 3-D misfits (m) closer than this are a tie in [`SizePrior::fit_solid`].
pub const SOLID_TIE_M: f32 = 1e-4;

/// `|yaw|` wrapped to `[0, π]`: how far a fit's yaw turns from the line of sight.
fn yaw_from_sight(yaw: f32) -> f32 {
    let w = yaw.rem_euclid(std::f32::consts::TAU);
    w.min(std::f32::consts::TAU - w)
}

/// Seen points (at most, by stride) scored by [`SizePrior::fit_solid`].
pub const SOLID_POINTS: usize = 256;
/// Largest hull distance (m) one point adds to the 3-D misfit.
pub const SOLID_CLIP_M: f32 = 0.02;

/// A known object placed by its front fit and checked against the whole seen cloud.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolidFit {
    /// The front fit (rest, yaw, shift).
    pub front: FrontFit,
    /// Height of the object's bottom (m).
    pub bottom_z: f32,
    /// RMS hull distance of the seen points (m).
    pub rms_m: f32,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_standing_box_ranges_from_its_thin_side_to_its_diagonal() {
        // 38 × 89 × 175 mm (the sugar box), standing, 89 mm of width seen: any yaw that
        // shows at least 79 mm, from face-on (38 mm deep) to the diagonal (96.8 mm).
        let p = SizePrior::cuboid(0.038, 0.089, 0.175);
        let (lo, hi) = p.depth_range(0.089, 0.175).unwrap();
        assert!((lo - 0.038).abs() < 2e-3, "{lo}");
        assert!(hi > 0.09 && hi < 0.0969, "{hi}");
    }

    #[test]
    fn a_narrow_seen_width_allows_any_yaw_and_the_full_range() {
        let p = SizePrior::cuboid(0.038, 0.089, 0.175);
        let (lo, hi) = p.depth_range(0.03, 0.175).unwrap();
        assert!((lo - 0.038).abs() < 2e-3, "{lo}");
        assert!(hi > 0.095, "the diagonal {hi}");
    }

    #[test]
    fn an_inconsistent_view_gets_no_prior() {
        let p = SizePrior::cuboid(0.038, 0.089, 0.175);
        assert!(p.depth_range(0.30, 0.175).is_none());
        assert!(p.depth_range(0.05, 0.40).is_none());
    }

    /// The front (camera-facing) points of a `w × d` rectangle turned by `yaw`, as `(s, t)`.
    fn seen_front(w: f32, d: f32, yaw: f32) -> Vec<(f32, f32)> {
        let (sn, cs) = yaw.sin_cos();
        let mut out = Vec::new();
        for k in 0..=200 {
            let f = k as f32 / 200.0;
            // The two sides facing the camera (smallest s) of the turned rectangle.
            for (a, b) in [((-d / 2.0, -w / 2.0), (-d / 2.0, w / 2.0)), ((-d / 2.0, -w / 2.0), (d / 2.0, -w / 2.0)), ((-d / 2.0, w / 2.0), (d / 2.0, w / 2.0))] {
                let p = (a.0 + (b.0 - a.0) * f, a.1 + (b.1 - a.1) * f);
                out.push((cs * p.0 - sn * p.1, sn * p.0 + cs * p.1));
            }
        }
        // Keep what the camera sees: per lateral bin, the nearest point.
        let mut front: std::collections::BTreeMap<i32, (f32, f32)> = Default::default();
        for p in out {
            let k = (p.1 / 0.002).round() as i32;
            let e = front.entry(k).or_insert(p);
            if p.0 < e.0 {
                *e = p;
            }
        }
        front.into_values().collect()
    }

    #[test]
    fn the_front_of_a_turned_box_fixes_its_depth() {
        let p = SizePrior::cuboid(0.038, 0.089, 0.175);
        for yaw in [0.0f32, 0.3, 0.7, 1.2] {
            let pts = seen_front(0.089, 0.038, yaw);
            let fit = *p.front_fits(&pts, 0.175, FIT_MAX_RMS_M).first().unwrap();
            let (sn, cs) = yaw.sin_cos();
            let truth = 0.038 * cs.abs() + 0.089 * sn.abs();
            assert!((fit.depth_m - truth).abs() < 6e-3, "yaw {yaw}: fit {fit:?}, true depth {truth}");
        }
    }

    #[test]
    fn a_front_no_rest_explains_is_not_fitted() {
        // A 30 cm wide flat front cannot be the sugar box.
        let pts: Vec<(f32, f32)> = (0..60).map(|k| (0.0, k as f32 * 0.005)).collect();
        assert!(SizePrior::cuboid(0.038, 0.089, 0.175).front_fits(&pts, 0.175, FIT_MAX_RMS_M).is_empty());
    }

    #[test]
    fn catalogue_labels_have_priors_and_others_do_not() {
        let can = for_label("tomato_soup_can").unwrap();
        // A standing can (66 mm across, 101 mm tall) is 66 mm deep at every yaw.
        let (lo, hi) = can.depth_range(0.06, 0.10).unwrap();
        assert!((lo - 0.066).abs() < 3e-3 && (hi - 0.066).abs() < 3e-3, "{lo} {hi}");
        assert!(for_label("box").is_none());
        // A second can is the same object.
        assert!(std::ptr::eq(for_label("tomato_soup_can_2").unwrap(), can));
        assert!(for_label("box_2").is_none() && for_label("tomato_soup_can_").is_none());
    }

    #[test]
    fn a_box_seen_from_the_front_is_placed_whole() {
        // The sugar box standing, turned by 0.4 rad, its front and lid seen from a camera
        // along +s; the 3-D fit must place the whole box, back included.
        let (d, w, h, yaw) = (0.038f32, 0.089f32, 0.175f32, 0.4f32);
        let p = SizePrior::cuboid(d, w, h);
        let front = seen_front(w, d, yaw);
        let mut pts: Vec<(f32, f32, f32)> = Vec::new();
        for &(s, t) in &front {
            for k in 0..=20 {
                pts.push((s, t, h * k as f32 / 20.0));
            }
        }
        let st: Vec<(f32, f32)> = pts.iter().map(|&(s, t, _)| (s, t)).collect();
        let fits = p.front_fits(&st, h, FIT_MAX_RMS_M);
        let solid = p.fit_solid(&fits, &pts, Some(0.0), h).unwrap();
        assert!(solid.rms_m < 2e-3, "{solid:?}");
        let hull = p.hull_at(&p.placed_pose(&solid, &Point::origin(), &Vec3::x()).unwrap());
        let (sn, cs) = yaw.sin_cos();
        // The true corners, turned by the yaw.
        let truth: Vec<[f32; 2]> = [(-d, -w), (d, -w), (d, w), (-d, w)].iter().map(|&(x, y)| [cs * x / 2.0 - sn * y / 2.0, sn * x / 2.0 + cs * y / 2.0]).collect();
        for axis in 0..2 {
            let lo = truth.iter().map(|c| c[axis]).fold(f32::INFINITY, f32::min);
            let hi = truth.iter().map(|c| c[axis]).fold(f32::NEG_INFINITY, f32::max);
            let plo = hull.iter().map(|q| q[axis]).fold(f32::INFINITY, f32::min);
            let phi = hull.iter().map(|q| q[axis]).fold(f32::NEG_INFINITY, f32::max);
            assert!((plo - lo).abs() < 5e-3 && (phi - hi).abs() < 5e-3, "axis {axis}: placed {plo}..{phi}, true {lo}..{hi}");
        }
        let (zlo, zhi) = hull.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), q| (a.min(q.z), b.max(q.z)));
        assert!(zlo.abs() < 1e-4 && (zhi - h).abs() < 1e-4, "{zlo} {zhi}");
    }

    #[test]
    fn a_can_seen_a_little_wider_than_it_is_still_fits() {
        // A standing tomato soup can (66 mm across): its front arc, plus grazing-angle points
        // 1.5 mm beyond either side, as depth noise at the silhouette puts them.
        let can = for_label("tomato_soup_can").unwrap();
        let r = 0.033f32;
        let mut pts: Vec<(f32, f32)> = (0..=60).map(|k| std::f32::consts::PI * (k as f32 / 60.0 - 0.5)).map(|a| (-r * a.cos(), r * a.sin())).collect();
        pts.extend([(0.0, -r - 0.0015), (0.0, r + 0.0015)]);
        let fit = can.front_fits(&pts, 0.10, FIT_MAX_RMS_M).first().copied().expect("the can fits");
        assert!((fit.depth_m - 0.066).abs() < 3e-3, "{fit:?}");
        // Points 1 cm beyond a side are not the can's.
        pts.push((0.0, r + 0.01));
        assert!(can.front_fits(&pts, 0.10, FIT_MAX_RMS_M).is_empty());
    }

    #[test]
    fn a_cloud_the_object_cannot_explain_fits_badly() {
        // A 20 cm cube of points is far from any pose of the sugar box.
        let p = SizePrior::cuboid(0.038, 0.089, 0.175);
        let fits = p.front_fits(&seen_front(0.089, 0.038, 0.0), 0.175, FIT_MAX_RMS_M);
        let cube: Vec<(f32, f32, f32)> = (0..1000).map(|k| ((k % 10) as f32 * 0.02, ((k / 10) % 10) as f32 * 0.02 - 0.1, (k / 100) as f32 * 0.02)).collect();
        let solid = p.fit_solid(&fits, &cube, Some(0.0), 0.175).unwrap();
        assert!(solid.rms_m > 0.01, "{solid:?}");
    }
}
