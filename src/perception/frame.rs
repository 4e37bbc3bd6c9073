//! The shelf frame from the points: which way is up, into the shelf and to the viewer's left.
//!
//! The planner works in the *shelf frame* (docs/architecture.md, conventions): z up, x into the
//! shelf, y to the viewer's left, the boards' front edges at `x = 0.5`, the shelf centred on
//! `y = 0` and its lowest seen point at `z = 0`. A cloud may come in any rigid frame: a camera's
//! optical frame, a robot's base frame, the shelf frame itself. [`ShelfFrame::estimate`] finds
//! the rigid transform `F` from the input frame to the shelf frame from the points alone (plus
//! the camera position and an optional gravity hint); the planner plans on `F·scene` and emits
//! `F⁻¹·T·F` for each planned transform `T`, so a plan does not depend on the input's frame.
//!
//! Every step below is a function of the point set that commutes with rigid motions (index-
//! based choices, ball neighbourhoods, distances), so for a rigid `R`, the frame of `R·scene`
//! is `F·R⁻¹` up to rounding:
//!
//! 1. **Normals.** Each environment point's normal is the least-variance direction of its
//!    neighbours within [`NORMAL_RADIUS_M`]; it is kept where the neighbourhood is flat (the
//!    least eigenvalue under [`PLANARITY_MAX`] times the middle one).
//! 2. **Right angles.** A shelf is boards and walls at right angles. The first axis is the
//!    normal direction most points share (within [`AXIS_TOL_DEG`]); the second is the most
//!    shared one perpendicular to it; the third is their cross product.
//! 3. **Planes.** Along each axis `a`, the points whose normals lie within [`PLANE_NORMAL_TOL_DEG`]
//!    of `a` are sorted by offset `a·p` and split where consecutive offsets are more than
//!    [`PLANE_GAP_M`] apart; runs of at least [`MIN_PLANE_POINTS`] are planes.
//! 4. **Refinement.** The rotation with axes `r_k` minimising the planes' squared residuals
//!    `f = Σ_k r_kᵀ S_k r_k`, `S_k = Σ_{planes ⊥ r_k} Σ_p (p − μ)(p − μ)ᵀ`, by Gauss-Newton
//!    on SO(3): with `r_k ← r_k + w × r_k = r_k − [r_k]ₓ w`, the step solves
//!    `(Σ_k [r_k]ₓᵀ S_k [r_k]ₓ) w = Σ_k [r_k]ₓᵀ S_k r_k`.
//! 5. **Roles.** Up is the gravity hint's nearest axis when one is given; else the input's z
//!    when it lies within [`Z_UP_MAX_DEG`] of an axis that is not along the camera's line of
//!    sight and no other axis has two more objects resting along it (a z-up frame, REP-103);
//!    otherwise the signed axis on which most objects rest: an object rests on a plane perpendicular to `u` whose
//!    offset lies at most [`REST_GAP_M`] below the object's lowest points along `u` (a board's
//!    thickness more for an underside the camera sees from below) and whose extent, widened by
//!    [`REST_COVER_MARGIN_M`], covers the object's centre; an axis within 37° of the camera's
//!    line of sight is not up ([`SIGHT_AXIS_COS`]), and ties go to the axis with more
//!    distinct parallel planes. Into-the-shelf is the horizontal axis nearest the camera's line
//!    of sight, pointing away from the camera; without a camera, the normal of a
//!    back wall (a plane behind every object that spans them), pointing towards it. Left is
//!    `up × into` (the viewer's left: REP-103's y = z × x).
//! 6. **Origin.** In the rotated frame, x is shifted so the environment's front (its robust
//!    lowest x) is at [`SHELF_FRONT_X_M`], y so its robust extent is centred on 0, z so its
//!    robust lowest point is at 0.

use crate::geometry::{Iso, Point};
use crate::scene::Scene;
use nalgebra::{Matrix3, Matrix4, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use thiserror::Error;

/// Radius (m) of the ball whose points give a point's normal: a few pixel pitches of a
/// 96x72-ray environment grid at 1.5 m, and well above the depth noise.
pub const NORMAL_RADIUS_M: f64 = 0.08;
/// Most environment points the frame is estimated from: denser clouds are thinned to every
/// k-th point (by index, so the choice does not depend on the frame).
pub const MAX_FRAME_POINTS: usize = 20_000;
/// Fewest neighbours (the point included) a normal is estimated from.
pub const MIN_NORMAL_NEIGHBOURS: usize = 8;
/// Largest ratio of the least to the middle eigenvalue of a flat neighbourhood.
pub const PLANARITY_MAX: f64 = 0.1;
/// Angle (degrees) within which normals count as sharing an axis.
pub const AXIS_TOL_DEG: f64 = 10.0;
/// Fewest normals an axis of the shelf must gather.
pub const MIN_AXIS_NORMALS: usize = 40;
/// Angle (degrees) within which a point's normal lies along a plane's axis.
pub const PLANE_NORMAL_TOL_DEG: f64 = 15.0;
/// Largest gap (m) between consecutive offsets within one plane.
pub const PLANE_GAP_M: f64 = 0.004;
/// Fewest points of a plane.
pub const MIN_PLANE_POINTS: usize = 30;
/// Refinement steps (Gauss-Newton on SO(3)).
pub const REFINE_STEPS: usize = 4;
/// Largest refinement step (rad, about 11°): the axes from the normals are within a few degrees
/// (a shelf seen at grazing angles gives normals a few degrees off), so a larger step comes from
/// a turn the planes leave unconstrained.
const MAX_REFINE_STEP_RAD: f64 = 0.2;
/// How far (m) below an object's lowest points the plane it rests on may lie (depth noise and
/// the lowest points hidden behind the object's front).
pub const REST_GAP_M: f64 = 0.03;
/// How far (m) above an object's lowest points the plane it rests on may lie (a lowest point
/// that is noise or segmentation bleed).
pub const REST_OVERLAP_M: f64 = 0.008;
/// Half-width (m) of the band about a plane that holds its points (about twice the depth
/// noise at 1 m).
pub const PLANE_BAND_M: f64 = 0.005;
/// Thickest board (m): an object stands at most this far above a board's underside.
pub const MAX_BOARD_THICKNESS_M: f64 = 0.035;
/// Least distance (m) between two planes that count as separate boards or walls.
const DISTINCT_PLANES_M: f64 = 0.05;
/// How far (m) beyond a plane's seen points an object resting on it may stand: a board seen
/// at a grazing angle, or mostly hidden by the objects on it, shows only a strip of its top.
pub const REST_COVER_MARGIN_M: f64 = 0.3;
/// Largest angle (degrees) between the input's z and a board or wall normal for the input to
/// be taken as z-up.
pub const Z_UP_MAX_DEG: f64 = 5.0;
/// How many more objects must rest along another axis than along the input's z to overrule
/// it as up, less one.
pub const Z_UP_DEFICIT: usize = 1;
/// Cosine (37°) within which a shelf axis lies along the camera's line of sight, so that it is
/// into the shelf and not up: a camera looks into a shelf, at most a little down on it.
pub const SIGHT_AXIS_COS: f64 = 0.8;
/// Largest angle (degrees) between a gravity hint and the shelf axis it picks.
pub const UP_HINT_MAX_DEG: f64 = 20.0;
/// Where the shelf frame puts the environment's front (m along x): where the scene generator
/// puts the boards' front edges, so a scene already in the generator's frame maps to itself
/// within the estimate's error.
pub const SHELF_FRONT_X_M: f64 = 0.5;
/// Points within [`ROBUST_WINDOW_M`] of a robust extreme.
const ROBUST_COUNT: usize = 8;
/// Window (m) of a robust extreme: the lowest value with [`ROBUST_COUNT`] points this close
/// above it.
const ROBUST_WINDOW_M: f64 = 0.004;

type V3 = Vector3<f64>;

/// What the caller knows of the input frame (docs/formats.md, "Frames").
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrameHint {
    /// The up direction (against gravity) in the input frame.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub up: Option<[f32; 3]>,
    /// Row-major 4x4 rigid transform from the input frame, taken to be the camera's own, to a
    /// world frame whose z is up; the camera then stands at the input's origin.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera_to_world: Option<[[f32; 4]; 4]>,
}

/// Where the shelf's up direction came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum UpSource {
    /// The input's z axis, within [`Z_UP_MAX_DEG`] of a board or wall normal: a z-up frame
    /// (REP-103: a robot's base frame, a world frame).
    InputZ,
    /// The signed axis the objects rest on.
    ObjectsResting,
    /// The shelf axis nearest the given up direction.
    UpHint,
    /// The shelf axis nearest the camera-to-world transform's up.
    CameraToWorld,
}

/// Where the into-the-shelf direction came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum IntoSource {
    /// The horizontal shelf axis nearest the camera's line of sight, away from the camera.
    Camera,
    /// The normal of a wall behind every object.
    BackWall,
}

/// Why the shelf frame could not be found.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum FrameError {
    /// Too few finite environment points to look for planes in.
    #[error("the environment segments hold {points} finite points; at least {min} are needed to find the shelf's boards and walls")]
    TooFewPoints { points: usize, min: usize },
    /// No flat patch direction is shared by enough points.
    #[error("no flat surfaces found among {points} environment points (looked for boards and walls: flat patches of {radius_mm:.0} mm radius sharing a normal)")]
    NoPlanes { points: usize, radius_mm: f64 },
    /// Only one plane direction: boards without walls or edges at right angles to them.
    #[error("the environment's flat surfaces share one direction only (looked for boards and walls at right angles); give the up direction")]
    OneDirection,
    /// No object rests on a plane along any axis.
    #[error("no object rests on a flat surface along any of the shelf's axes, so up is unknown; give the up direction")]
    NoSupport,
    /// Two opposite or different axes are equally well supported.
    #[error("up is ambiguous: {count} objects rest on surfaces along {first} and as many along {second}; give the up direction")]
    UpAmbiguous { count: usize, first: String, second: String },
    /// The gravity hint is far from every axis of the shelf.
    #[error("the up direction given is {angle_deg:.0}° from the nearest board or wall normal (at most {max_deg:.0}°)")]
    HintFarFromAxes { angle_deg: f64, max_deg: f64 },
    /// The gravity hint is not a usable vector.
    #[error("the given up direction {0:?} is not a non-zero finite vector")]
    BadUp([f32; 3]),
    /// The camera-to-world matrix is not a rigid transform.
    #[error("the camera-to-world matrix is not a rigid transform (rotation with det 1, last row 0 0 0 1)")]
    BadCameraToWorld,
    /// A camera-frame cloud whose header puts the camera elsewhere than its origin.
    #[error("the scene's camera ({x:.3}, {y:.3}, {z:.3}) is not at the origin, as it is in a camera-frame cloud")]
    CameraNotAtOrigin { x: f32, y: f32, z: f32 },
    /// No camera position and no back wall to tell which way the shelf faces.
    #[error("cannot tell which way is into the shelf: the scene has no camera position and no back wall behind the objects; give the camera position or the camera-to-world transform")]
    NoInto,
}

/// The rigid transform from a scene's input frame to the shelf frame, and how it was found.
#[derive(Clone, Debug, PartialEq)]
pub struct ShelfFrame {
    /// Input frame → shelf frame: a point `p` of the input is `to_shelf · p` in the shelf frame.
    pub to_shelf: Iso,
    /// Where up came from.
    pub up_source: UpSource,
    /// Where into-the-shelf came from.
    pub into_source: IntoSource,
}

/// The report of [`ShelfFrame`] in a plan (docs/formats.md, plan JSON `frame`).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct FrameOutcome {
    /// Row-major 4x4 rigid transform from the input frame to the shelf frame.
    pub input_to_shelf: [[f32; 4]; 4],
    /// The shelf's up direction in the input frame.
    pub up: [f32; 3],
    /// The shelf's into-the-shelf direction in the input frame.
    pub into: [f32; 3],
    /// The shelf's left (the viewer's) in the input frame.
    pub left: [f32; 3],
    /// Where up came from.
    pub up_from: UpSource,
    /// Where into-the-shelf came from.
    pub into_from: IntoSource,
    /// Angle (degrees) between the input's axes and the shelf's: 0 when the input already is
    /// in a shelf-aligned frame.
    pub rotation_deg: f32,
}

impl ShelfFrame {
    /// The frame of a scene already in the shelf frame (for tests and tools).
    pub fn identity() -> ShelfFrame {
        ShelfFrame { to_shelf: Iso::identity(), up_source: UpSource::InputZ, into_source: IntoSource::Camera }
    }

    /// Estimates the shelf frame of `scene` (module docs: the steps).
    pub fn estimate(scene: &Scene, hint: &FrameHint) -> Result<ShelfFrame, FrameError> {
        let all = scene.env_points();
        let env: Vec<V3> = finite(all.iter().step_by(all.len().div_ceil(MAX_FRAME_POINTS).max(1)));
        let min = MIN_PLANE_POINTS * 2;
        if env.len() < min {
            return Err(FrameError::TooFewPoints { points: env.len(), min });
        }
        let (camera, up_hint) = hinted(scene, hint)?;
        let normals = flat_normals(&env);
        let axes = refine(&env, &normals, right_angle_axes(&normals, env.len())?);
        let families: Vec<Vec<Plane>> = axes.iter().map(|a| planes_along(&env, &normals, a)).collect();
        // The camera's line of sight: from the camera to the environment's centre (unit).
        let sight = camera.map(|c| (mean(&env) - c).normalize());
        let objects: Vec<Vec<V3>> = scene.objects().map(|s| finite(s.points.iter())).filter(|p| !p.is_empty()).collect();
        let (up_axis, up_sign, up_source) = match up_hint {
            Some((h, source)) => {
                let (i, cos) = nearest_axis(&axes, &h);
                let angle_deg = cos.abs().min(1.0).acos().to_degrees();
                if angle_deg > UP_HINT_MAX_DEG {
                    return Err(FrameError::HintFarFromAxes { angle_deg, max_deg: UP_HINT_MAX_DEG });
                }
                (i, cos.signum(), source)
            }
            None => {
                let scores = resting_scores(&axes, &families, &env, &objects, camera.as_ref(), sight.as_ref());
                let z_up = z_up_axis(&axes, sight.as_ref()).map(|i| (i, axes[i].z.signum()));
                let resting = |i: usize, s: f64| scores.iter().find(|r| (r.0, r.1) == (i, s)).map_or(0, |r| r.2);
                let most = scores.iter().map(|r| r.2).max().unwrap_or(0);
                match z_up.filter(|&(i, s)| resting(i, s) + Z_UP_DEFICIT >= most) {
                    Some((i, s)) => (i, s, UpSource::InputZ),
                    None => {
                        let (i, s) = most_resting(&axes, &scores)?;
                        (i, s, UpSource::ObjectsResting)
                    }
                }
            }
        };
        let up = axes[up_axis] * up_sign;
        let (into, into_source) = into_axis(&axes, &families, up_axis, &env, &objects, sight.as_ref())?;
        let left = up.cross(&into);
        let rotation = Rotation3::from_matrix_unchecked(Matrix3::from_rows(&[into.transpose(), left.transpose(), up.transpose()]));
        let rotated: Vec<V3> = env.iter().map(|p| rotation * p).collect();
        let along = |k: usize| -> Vec<f64> { rotated.iter().map(|p| p[k]).collect() };
        let (xs, ys, zs) = (along(0), along(1), along(2));
        let t = V3::new(SHELF_FRONT_X_M - robust_low(&xs), -0.5 * (robust_low(&ys) - robust_low(&neg(&ys))), -robust_low(&zs));
        let q = UnitQuaternion::from_rotation_matrix(&rotation).cast::<f32>();
        Ok(ShelfFrame { to_shelf: Iso::from_parts(Translation3::from(t.cast::<f32>()), q), up_source, into_source })
    }

    /// `scene` in the shelf frame: every point and the camera moved by [`ShelfFrame::to_shelf`].
    pub fn scene(&self, scene: &Scene) -> Scene {
        scene.transformed(&self.to_shelf)
    }

    /// A shelf-frame transform `T` in the input frame: `F⁻¹·T·F`; the identity (an object that
    /// stays) stays exactly the identity.
    pub fn to_input(&self, t: &Matrix4<f32>) -> Matrix4<f32> {
        if *t == Matrix4::identity() {
            return *t;
        }
        let f = self.to_shelf.to_homogeneous();
        self.to_shelf.inverse().to_homogeneous() * t * f
    }

    /// Angle (degrees) between the input's axes and the shelf's.
    pub fn rotation_deg(&self) -> f32 {
        self.to_shelf.rotation.angle().to_degrees()
    }

    /// The frame's report for the plan JSON.
    pub fn outcome(&self) -> FrameOutcome {
        let back = self.to_shelf.rotation.inverse();
        let axis = |v: Vector3<f32>| {
            let a = back * v;
            [a.x, a.y, a.z]
        };
        let m = self.to_shelf.to_homogeneous();
        FrameOutcome {
            input_to_shelf: std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)])),
            up: axis(Vector3::z()),
            into: axis(Vector3::x()),
            left: axis(Vector3::y()),
            up_from: self.up_source,
            into_from: self.into_source,
            rotation_deg: self.rotation_deg(),
        }
    }
}

impl FrameOutcome {
    /// One line for a person: how the frame was found and how far it is from the input's.
    pub fn summary(&self) -> String {
        let up = match self.up_from {
            UpSource::InputZ => "the input's z axis (a z-up frame)",
            UpSource::ObjectsResting => "the surfaces the objects rest on",
            UpSource::UpHint => "the given up direction",
            UpSource::CameraToWorld => "the camera-to-world transform",
        };
        let into = match self.into_from {
            IntoSource::Camera => "away from the camera",
            IntoSource::BackWall => "towards the back wall",
        };
        let v = |a: [f32; 3]| format!("({:+.3}, {:+.3}, {:+.3})", a[0], a[1], a[2]);
        format!("shelf frame: up {} from {up}, into the shelf {} {into}, left {}; {:.1}° from the input's axes", v(self.up), v(self.into), v(self.left), self.rotation_deg)
    }
}

/// The optical frame (OpenCV: x right, y down, z forward) of an upright camera at `camera`
/// looking at `target`, as the rigid transform from the scene's frame (z up) to the camera's:
/// the frame a depth camera's own cloud comes in.
pub fn optical_frame(camera: &Point, target: &Point) -> Iso {
    let f = (target - camera).normalize();
    let right = f.cross(&Vector3::z()).normalize();
    let down = f.cross(&right);
    let r = Rotation3::from_matrix_unchecked(Matrix3::from_rows(&[right.transpose(), down.transpose(), f.transpose()]));
    let q = UnitQuaternion::from_rotation_matrix(&r);
    Iso::from_parts(Translation3::from(-(q * camera.coords)), q)
}

/// The camera position, and the up direction with where it came from, in the input frame.
type Hints = (Option<V3>, Option<(V3, UpSource)>);

/// The camera position and the gravity hint in the input frame.
fn hinted(scene: &Scene, hint: &FrameHint) -> Result<Hints, FrameError> {
    let camera = scene.camera.map(|c| c.coords.cast::<f64>());
    if let Some(m) = hint.camera_to_world {
        let m = Matrix4::from_fn(|r, c| m[r][c] as f64);
        let r = m.fixed_view::<3, 3>(0, 0).into_owned();
        let rigid = (r.transpose() * r - Matrix3::identity()).norm() < 1e-3 && (r.determinant() - 1.0).abs() < 1e-3 && (m.fixed_view::<1, 4>(3, 0) - nalgebra::RowVector4::new(0.0, 0.0, 0.0, 1.0)).norm() < 1e-6;
        if !rigid || !m.iter().all(|v| v.is_finite()) {
            return Err(FrameError::BadCameraToWorld);
        }
        if let Some(c) = scene.camera.filter(|c| c.coords.norm() > 0.01) {
            return Err(FrameError::CameraNotAtOrigin { x: c.x, y: c.y, z: c.z });
        }
        return Ok((Some(V3::zeros()), Some((r.transpose() * V3::z(), UpSource::CameraToWorld))));
    }
    if let Some(u) = hint.up {
        let v = V3::new(u[0] as f64, u[1] as f64, u[2] as f64);
        if !v.iter().all(|x| x.is_finite()) || v.norm() < 1e-9 {
            return Err(FrameError::BadUp(u));
        }
        return Ok((camera, Some((v.normalize(), UpSource::UpHint))));
    }
    Ok((camera, None))
}

fn finite<'a>(points: impl Iterator<Item = &'a Point>) -> Vec<V3> {
    points.filter(|p| p.coords.iter().all(|v| v.is_finite())).map(|p| p.coords.cast::<f64>()).collect()
}

fn neg(v: &[f64]) -> Vec<f64> {
    v.iter().map(|x| -x).collect()
}

/// The lowest value with [`ROBUST_COUNT`] values within [`ROBUST_WINDOW_M`] above it (the
/// lowest value when none has).
fn robust_low(values: &[f64]) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let k = ROBUST_COUNT.min(v.len());
    (0..=v.len() - k).find(|&i| v[i + k - 1] - v[i] <= ROBUST_WINDOW_M).map_or(v[0], |i| v[i])
}

/// Each flat neighbourhood's normal, as `(point index, unit normal)` (sign arbitrary).
fn flat_normals(points: &[V3]) -> Vec<(usize, V3)> {
    let r = NORMAL_RADIUS_M;
    let cell = |p: &V3| ((p.x / r).floor() as i64, (p.y / r).floor() as i64, (p.z / r).floor() as i64);
    let mut grid: HashMap<(i64, i64, i64), Vec<usize>> = HashMap::new();
    for (i, p) in points.iter().enumerate() {
        grid.entry(cell(p)).or_default().push(i);
    }
    let mut out = Vec::new();
    let mut near: Vec<usize> = Vec::new();
    for (i, p) in points.iter().enumerate() {
        near.clear();
        let (cx, cy, cz) = cell(p);
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    if let Some(ids) = grid.get(&(cx + dx, cy + dy, cz + dz)) {
                        near.extend(ids.iter().filter(|&&j| (points[j] - p).norm_squared() <= r * r));
                    }
                }
            }
        }
        if near.len() < MIN_NORMAL_NEIGHBOURS {
            continue;
        }
        let mean = near.iter().fold(V3::zeros(), |a, &j| a + points[j]) / near.len() as f64;
        let cov = near.iter().fold(Matrix3::<f64>::zeros(), |a, &j| {
            let d = points[j] - mean;
            a + d * d.transpose()
        });
        let (values, vectors) = sorted_eigen(&cov);
        if values[0] <= PLANARITY_MAX * values[1] {
            out.push((i, vectors[0]));
        }
    }
    out
}

/// Eigenvalues of a symmetric matrix in ascending order, with their unit eigenvectors.
fn sorted_eigen(m: &Matrix3<f64>) -> ([f64; 3], [V3; 3]) {
    let e = m.symmetric_eigen();
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| e.eigenvalues[a].total_cmp(&e.eigenvalues[b]));
    (order.map(|k| e.eigenvalues[k]), order.map(|k| e.eigenvectors.column(k).into_owned()))
}

/// The direction most of `dirs` lie along (sign-free, within [`AXIS_TOL_DEG`]), tried from
/// every `step`-th of them and refined to the principal direction of its inliers; `None` when
/// fewer than [`MIN_AXIS_NORMALS`] agree.
fn dominant(dirs: &[V3]) -> Option<V3> {
    let cos = AXIS_TOL_DEG.to_radians().cos();
    let step = (dirs.len() / 300).max(1);
    let inliers = |c: &V3| dirs.iter().filter(|n| n.dot(c).abs() > cos).count();
    let (mut best, mut count) = (None, 0);
    for c in dirs.iter().step_by(step) {
        let k = inliers(c);
        if k > count {
            (best, count) = (Some(*c), k);
        }
    }
    let c = best.filter(|_| count >= MIN_AXIS_NORMALS)?;
    let scatter = dirs.iter().filter(|n| n.dot(&c).abs() > cos).fold(Matrix3::<f64>::zeros(), |a, n| a + n * n.transpose());
    Some(sorted_eigen(&scatter).1[2])
}

/// Three orthonormal axes of the shelf's right angles (module docs, step 2).
fn right_angle_axes(normals: &[(usize, V3)], points: usize) -> Result<[V3; 3], FrameError> {
    let dirs: Vec<V3> = normals.iter().map(|(_, n)| *n).collect();
    let first = dominant(&dirs).ok_or(FrameError::NoPlanes { points, radius_mm: NORMAL_RADIUS_M * 1e3 })?;
    let sin = AXIS_TOL_DEG.to_radians().sin();
    let across: Vec<V3> = dirs.iter().filter(|n| n.dot(&first).abs() < sin).map(|n| (n - first * n.dot(&first)).normalize()).collect();
    let second = dominant(&across).ok_or(FrameError::OneDirection)?;
    let second = (second - first * second.dot(&first)).normalize();
    Ok([first, second, first.cross(&second)])
}

/// A plane perpendicular to one of the axes: its points' indices and offset along the axis.
struct Plane {
    points: Vec<usize>,
    offset: f64,
}

/// The planes perpendicular to `axis` (module docs, step 3).
fn planes_along(points: &[V3], normals: &[(usize, V3)], axis: &V3) -> Vec<Plane> {
    let cos = PLANE_NORMAL_TOL_DEG.to_radians().cos();
    let mut along: Vec<(f64, usize)> = normals.iter().filter(|(_, n)| n.dot(axis).abs() > cos).map(|&(i, _)| (axis.dot(&points[i]), i)).collect();
    along.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut planes = Vec::new();
    let mut start = 0;
    for k in 1..=along.len() {
        if k == along.len() || along[k].0 - along[k - 1].0 > PLANE_GAP_M {
            if k - start >= MIN_PLANE_POINTS {
                let kept = on_plane(points, &along[start..k]);
                if kept.len() >= MIN_PLANE_POINTS {
                    let offset = kept.iter().map(|&i| axis.dot(&points[i])).sum::<f64>() / kept.len() as f64;
                    planes.push(Plane { points: kept, offset });
                }
            }
            start = k;
        }
    }
    planes
}

/// The axes refined on their planes (module docs, step 4).
fn refine(points: &[V3], normals: &[(usize, V3)], mut axes: [V3; 3]) -> [V3; 3] {
    let skew = |v: &V3| Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0);
    for _ in 0..REFINE_STEPS {
        let (mut h, mut g) = (Matrix3::zeros(), V3::zeros());
        for r in &axes {
            let mut s = Matrix3::zeros();
            for plane in planes_along(points, normals, r) {
                s += scatter(points, &plane.points).1;
            }
            let k = skew(r);
            h += k.transpose() * s * k;
            g += k.transpose() * s * r;
        }
        // A step larger than a refinement's (the planes leave a turn unconstrained) is not taken.
        let Some(w) = h.try_inverse().map(|hi| hi * g).filter(|w| w.norm() < MAX_REFINE_STEP_RAD) else { break };

        let step = Rotation3::new(w);
        axes = axes.map(|a| step * a);
        // Keep the axes exactly orthonormal.
        let z = axes[0].cross(&axes[1]).normalize();
        let y = z.cross(&axes[0]).normalize();
        axes = [axes[0].normalize(), y, z];
    }
    axes
}

/// `Σ (p − μ)(p − μ)ᵀ` of the points `ids`, with their mean `μ`.
fn scatter(points: &[V3], ids: &[usize]) -> (V3, Matrix3<f64>) {
    let m = ids.iter().fold(V3::zeros(), |a, &i| a + points[i]) / ids.len().max(1) as f64;
    (m, ids.iter().fold(Matrix3::<f64>::zeros(), |a, &i| a + (points[i] - m) * (points[i] - m).transpose()))
}

/// The points of a run of offsets `(a·p, index)` that lie on one plane: those within
/// [`PLANE_BAND_M`] of the run's densest offset, then, twice, those within it of their own
/// best-fit plane. (A run also gathers points whose normals came from a face beside theirs,
/// e.g. a wall's front face next to its inner face.)
fn on_plane(points: &[V3], run: &[(f64, usize)]) -> Vec<usize> {
    let mut best = (0, 0);
    let mut hi = 0;
    for lo in 0..run.len() {
        while hi < run.len() && run[hi].0 - run[lo].0 <= PLANE_BAND_M {
            hi += 1;
        }
        if hi - lo > best.1 - best.0 {
            best = (lo, hi);
        }
    }
    let mode = 0.5 * (run[best.0].0 + run[best.1 - 1].0);
    let mut kept: Vec<usize> = run.iter().filter(|(o, _)| (o - mode).abs() <= PLANE_BAND_M).map(|&(_, i)| i).collect();
    for _ in 0..2 {
        let (m, s) = scatter(points, &kept);
        let n = sorted_eigen(&s).1[0];
        let next: Vec<usize> = run.iter().map(|&(_, i)| i).filter(|&i| n.dot(&(points[i] - m)).abs() <= PLANE_BAND_M).collect();
        if next.len() < MIN_PLANE_POINTS {
            break;
        }
        kept = next;
    }
    kept
}

/// The axis most nearly along `v`, and the cosine (signed) between them.
fn nearest_axis(axes: &[V3; 3], v: &V3) -> (usize, f64) {
    let cosines = axes.map(|a| a.dot(v) / v.norm());
    let i = (0..3).max_by(|&a, &b| cosines[a].abs().total_cmp(&cosines[b].abs())).unwrap_or(0);
    (i, cosines[i])
}

/// Whether `p` lies within the extent of `plane`'s points, widened by `margin` (m), along
/// both in-plane axes `across`.
fn covers(points: &[V3], plane: &Plane, across: [&V3; 2], p: &V3, margin: f64) -> bool {
    across.iter().all(|a| {
        let (lo, hi) = plane.points.iter().map(|&i| a.dot(&points[i])).fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)));
        (lo - margin..=hi + margin).contains(&a.dot(p))
    })
}

/// A direction in the input frame, for messages.
fn describe(v: &V3) -> String {
    format!("({:+.2}, {:+.2}, {:+.2})", v.x, v.y, v.z)
}

fn mean(points: &[V3]) -> V3 {
    points.iter().fold(V3::zeros(), |a, p| a + p) / points.len().max(1) as f64
}

/// The axis within [`Z_UP_MAX_DEG`] of the input's z, when one is and it does not lie along
/// the camera's line of sight ([`SIGHT_AXIS_COS`]; a camera's optical z looks into the shelf).
/// It is taken as up unless [`Z_UP_DEFICIT`] or more objects rest along another axis than
/// along it (on real sensor clouds, few objects are found resting at all).
fn z_up_axis(axes: &[V3; 3], sight: Option<&V3>) -> Option<usize> {
    let (i, cos) = nearest_axis(axes, &V3::z());
    let along_sight = sight.is_some_and(|v| axes[i].dot(v).abs() > SIGHT_AXIS_COS);
    (cos.abs() >= Z_UP_MAX_DEG.to_radians().cos() && !along_sight).then_some(i)
}

/// For each signed axis `(index, ±1, objects resting, distinct planes)`, other than an axis
/// within [`SIGHT_AXIS_COS`] of the camera's line of sight (module docs, step 5).
fn resting_scores(axes: &[V3; 3], families: &[Vec<Plane>], env: &[V3], objects: &[Vec<V3>], camera: Option<&V3>, sight: Option<&V3>) -> Vec<(usize, f64, usize, usize)> {
    // The axis along the camera's line of sight is into the shelf, not up: objects standing at
    // a board's front edge or against the back wall "rest" on those planes along it.
    let along_sight = sight.and_then(|v| (0..3).find(|&i| axes[i].dot(v).abs() > SIGHT_AXIS_COS));
    let mut scores = Vec::new();
    for i in (0..3).filter(|&i| Some(i) != along_sight) {
        let across = [&axes[(i + 1) % 3], &axes[(i + 2) % 3]];
        let mut offsets: Vec<f64> = families[i].iter().map(|p| p.offset).collect();
        offsets.sort_by(f64::total_cmp);
        let distinct = 1 + offsets.windows(2).filter(|w| w[1] - w[0] > DISTINCT_PLANES_M).count();
        for s in [1.0, -1.0] {
            let u = axes[i] * s;
            let resting = objects
                .iter()
                .filter(|obj| {
                    let bottom = robust_low(&obj.iter().map(|p| u.dot(p)).collect::<Vec<_>>());
                    let centre = mean(obj);
                    families[i].iter().any(|plane| {
                        let d = s * plane.offset;
                        // A plane the camera sees from below is a board's underside: its top is up to
                        // a board's thickness higher.
                        let underside = camera.is_none_or(|c| u.dot(c) < d);
                        let top = if underside { d + MAX_BOARD_THICKNESS_M } else { d };
                        bottom >= d - REST_OVERLAP_M && bottom <= top + REST_GAP_M && covers(env, plane, across, &centre, REST_COVER_MARGIN_M)
                    })
                })
                .count();
            scores.push((i, s, resting, if families[i].is_empty() { 0 } else { distinct }));
        }
    }
    scores
}

/// The signed axis `(index, ±1)` on which most objects rest; ties go to the axis with more
/// distinct parallel planes (a shelf has more boards than side walls).
fn most_resting(axes: &[V3; 3], scores: &[(usize, f64, usize, usize)]) -> Result<(usize, f64), FrameError> {
    let best = scores.iter().map(|&(_, _, k, n)| (k, n)).max().unwrap_or((0, 0));
    let tied: Vec<&(usize, f64, usize, usize)> = scores.iter().filter(|&&(_, _, k, n)| (k, n) == best).collect();
    match tied.as_slice() {
        _ if best.0 == 0 => Err(FrameError::NoSupport),
        [one] => Ok((one.0, one.1)),
        [a, b, ..] => Err(FrameError::UpAmbiguous { count: best.0, first: describe(&(axes[a.0] * a.1)), second: describe(&(axes[b.0] * b.1)) }),
        [] => Err(FrameError::NoSupport),
    }
}

/// Into-the-shelf among the axes other than `up_axis` (module docs, step 5).
fn into_axis(axes: &[V3; 3], families: &[Vec<Plane>], up_axis: usize, env: &[V3], objects: &[Vec<V3>], sight: Option<&V3>) -> Result<(V3, IntoSource), FrameError> {
    let horizontal = [(up_axis + 1) % 3, (up_axis + 2) % 3];
    if let Some(sight) = sight {
        let j = if axes[horizontal[0]].dot(sight).abs() >= axes[horizontal[1]].dot(sight).abs() { horizontal[0] } else { horizontal[1] };
        return Ok((axes[j] * axes[j].dot(sight).signum(), IntoSource::Camera));
    }
    let centres: Vec<V3> = objects.iter().map(|o| mean(o)).collect();
    let mut best: Option<(V3, usize)> = None;
    for (n, &j) in horizontal.iter().enumerate() {
        let across = [&axes[horizontal[1 - n]], &axes[up_axis]];
        for s in [1.0, -1.0] {
            let a = axes[j] * s;
            let front = objects.iter().flatten().map(|p| a.dot(p)).fold(f64::NEG_INFINITY, f64::max);
            for plane in &families[j] {
                let behind = s * plane.offset > front - REST_OVERLAP_M;
                if behind && centres.iter().all(|c| covers(env, plane, across, c, 0.0)) && best.as_ref().is_none_or(|(_, k)| plane.points.len() > *k) {
                    best = Some((a, plane.points.len()));
                }
            }
        }
    }
    best.map(|(a, _)| (a, IntoSource::BackWall)).ok_or(FrameError::NoInto)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn shipped(name: &str) -> Scene {
        crate::scene::read_ply(format!("{}/scenes/{name}.ply", env!("CARGO_MANIFEST_DIR"))).unwrap()
    }

    /// The largest distance between corresponding points of two scenes.
    fn worst_gap(a: &Scene, b: &Scene) -> f32 {
        a.segments.iter().zip(&b.segments).flat_map(|(s, t)| s.points.iter().zip(&t.points).map(|(p, q)| (p - q).norm())).fold(0.0, f32::max)
    }

    #[test]
    fn a_scene_in_the_shelf_frame_maps_nearly_to_itself() {
        for name in ["shelf", "kitchen", "five_objects", "three_objects"] {
            let f = ShelfFrame::estimate(&shipped(name), &FrameHint::default()).unwrap();
            assert!(f.rotation_deg() < 0.1, "{name}: {}°", f.rotation_deg());
            let t = f.to_shelf.translation.vector;
            assert!(t.x.abs() < 0.01 && t.y.abs() < 0.01, "{name}: {t:?}");
            assert_eq!((f.up_source, f.into_source), (UpSource::InputZ, IntoSource::Camera));
        }
    }

    #[test]
    fn any_rigid_motion_of_a_scene_gives_the_same_shelf_frame_scene() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(43);
        for name in ["shelf", "kitchen", "five_objects"] {
            let scene = shipped(name);
            let reference = ShelfFrame::estimate(&scene, &FrameHint::default()).unwrap().scene(&scene);
            let camera = scene.camera.unwrap();
            let target = Point::new(0.7, 0.0, camera.z);
            let optical = optical_frame(&camera, &target);
            // ROS's optical frame is the OpenCV one; its body frame (x forward, y left, z up) is
            // the optical one turned by x_opt = −y_body, y_opt = −z_body, z_opt = x_body.
            let optical_to_body = UnitQuaternion::from_euler_angles(-std::f32::consts::FRAC_PI_2, 0.0, -std::f32::consts::FRAC_PI_2);
            let body = Iso::from_parts(Translation3::identity(), optical_to_body) * optical;
            let mut motions = vec![optical, body];
            for _ in 0..4 {
                let axis = nalgebra::Unit::new_normalize(Vector3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)));
                let t = Vector3::new(rng.random_range(-3.0..3.0), rng.random_range(-3.0..3.0), rng.random_range(-3.0..3.0));
                motions.push(Iso::from_parts(Translation3::from(t), UnitQuaternion::from_axis_angle(&axis, rng.random_range(-3.1..3.1))));
            }
            for m in motions {
                let moved = scene.transformed(&m);
                let frame = ShelfFrame::estimate(&moved, &FrameHint::default()).unwrap();
                let gap = worst_gap(&frame.scene(&moved), &reference);
                assert!(gap < 1e-4, "{name} moved by {m}: shelf-frame points {gap} m apart");
                // A transform planned in the shelf frame comes back conjugated: F⁻¹·T·F.
                let t = Iso::translation(0.0, 0.1, 0.0).to_homogeneous();
                let back = frame.to_input(&t);
                let p = moved.segments[1].points[0];
                let expected = frame.to_shelf.inverse() * (Iso::translation(0.0, 0.1, 0.0) * (frame.to_shelf * p));
                assert!((back.transform_point(&p) - expected).norm() < 1e-5);
            }
        }
    }

    #[test]
    fn without_a_camera_the_back_wall_says_which_way_is_in() {
        let mut scene = shipped("shelf");
        let with = ShelfFrame::estimate(&scene, &FrameHint::default()).unwrap();
        scene.camera = None;
        let without = ShelfFrame::estimate(&scene, &FrameHint::default()).unwrap();
        assert_eq!(without.into_source, IntoSource::BackWall);
        assert!(with.to_shelf.rotation.angle_to(&without.to_shelf.rotation) < 1e-4);
    }

    #[test]
    fn an_up_hint_picks_the_nearest_axis_and_a_far_one_is_refused() {
        let scene = shipped("kitchen");
        let plain = ShelfFrame::estimate(&scene, &FrameHint::default()).unwrap();
        let hinted = ShelfFrame::estimate(&scene, &FrameHint { up: Some([0.05, 0.0, 1.0]), ..FrameHint::default() }).unwrap();
        assert_eq!(hinted.up_source, UpSource::UpHint);
        assert!(plain.to_shelf.rotation.angle_to(&hinted.to_shelf.rotation) < 1e-6);
        let err = ShelfFrame::estimate(&scene, &FrameHint { up: Some([1.0, 0.0, 1.0]), ..FrameHint::default() }).unwrap_err();
        assert!(matches!(err, FrameError::HintFarFromAxes { .. }), "{err}");
        assert!(matches!(ShelfFrame::estimate(&scene, &FrameHint { up: Some([0.0; 3]), ..FrameHint::default() }), Err(FrameError::BadUp(_))));
    }

    #[test]
    fn a_camera_frame_cloud_with_its_camera_to_world_plans_in_the_same_frame() {
        let scene = shipped("shelf");
        let reference = ShelfFrame::estimate(&scene, &FrameHint::default()).unwrap().scene(&scene);
        let optical = optical_frame(&scene.camera.unwrap(), &Point::new(0.7, 0.0, 0.9));
        let mut in_camera = scene.transformed(&optical);
        let c2w = optical.inverse().to_homogeneous();
        let hint = FrameHint { camera_to_world: Some(std::array::from_fn(|r| std::array::from_fn(|c| c2w[(r, c)]))), ..FrameHint::default() };
        // The header's camera is at the origin of a camera-frame cloud, or absent.
        for camera in [in_camera.camera, None] {
            in_camera.camera = camera;
            let frame = ShelfFrame::estimate(&in_camera, &hint).unwrap();
            assert_eq!((frame.up_source, frame.into_source), (UpSource::CameraToWorld, IntoSource::Camera));
            assert!(worst_gap(&frame.scene(&in_camera), &reference) < 1e-4);
        }
        in_camera.camera = Some(Point::new(0.5, 0.0, 0.0));
        assert!(matches!(ShelfFrame::estimate(&in_camera, &hint), Err(FrameError::CameraNotAtOrigin { .. })));
        let mut bad = hint.clone();
        bad.camera_to_world.as_mut().unwrap()[0][0] = 2.0;
        assert_eq!(ShelfFrame::estimate(&scene, &bad), Err(FrameError::BadCameraToWorld));
    }

    #[test]
    fn too_few_environment_points_are_an_error() {
        let mut scene = shipped("shelf");
        for s in scene.segments.iter_mut().filter(|s| s.is_env) {
            s.points.truncate(10);
        }
        assert!(matches!(ShelfFrame::estimate(&scene, &FrameHint::default()), Err(FrameError::TooFewPoints { .. })));
    }

    #[test]
    fn robust_low_skips_lone_outliers() {
        let mut v: Vec<f64> = (0..50).map(|i| 1.0 + i as f64 * 1e-4).collect();
        v.push(0.2);
        assert!((robust_low(&v) - 1.0).abs() < 1e-9);
    }
}
