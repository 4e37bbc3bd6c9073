//! How well a collision proxy, built from one view of an object, fits the object's true
//! shape: volume IoU, surface coverage and resting sink against the true mesh.
//!
//! Volume IoU is estimated on a regular grid of [`IOU_GRID`]³ cell centres over the union of
//! the two shapes' bounds; surface coverage is the share of area-uniform samples of the true
//! mesh that lie inside the proxy or within [`SURFACE_TOL_M`] of it.

use crate::geometry::{Iso, Point, Vec3};
use crate::geometry::convert::{to_glam, to_pose};
use crate::perception::ObjectProxy;
use crate::sim::Mesh;
use nalgebra::Rotation3;
use parry3d::query::PointQuery;
use parry3d::shape::Shape;

/// Grid cells per axis for volume IoU.
pub const IOU_GRID: usize = 32;
/// A true-surface sample within this (m) of the proxy counts as covered.
pub const SURFACE_TOL_M: f32 = 0.003;
/// Spacing (m) of the true-surface samples.
pub const SURFACE_SPACING_M: f32 = 0.005;

/// Volume IoU between a proxy at its observed pose and a true shape at `truth_pose`.
pub fn volume_iou(proxy: &ObjectProxy, truth: &dyn Shape, truth_pose: &Iso) -> f32 {
    let tb = truth.compute_aabb(&to_pose(truth_pose));
    let lo = Point::new(tb.mins.x, tb.mins.y, tb.mins.z).inf(&(proxy.centroid + proxy.local_bounds.min.coords));
    let hi = Point::new(tb.maxs.x, tb.maxs.y, tb.maxs.z).sup(&(proxy.centroid + proxy.local_bounds.max.coords));
    let inv = truth_pose.inverse();
    let n = IOU_GRID;
    let (mut inter, mut uni) = (0usize, 0usize);
    let at = |a: f32, b: f32, s: usize| a + (b - a) * (s as f32 + 0.5) / n as f32;
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                let p = Point::new(at(lo.x, hi.x, i), at(lo.y, hi.y, j), at(lo.z, hi.z, k));
                let in_truth = truth.contains_local_point(to_glam(&inv.transform_point(&p)));
                let in_proxy = proxy.hull.contains_local_point(to_glam(&Point::from(p - proxy.centroid)));
                inter += (in_truth && in_proxy) as usize;
                uni += (in_truth || in_proxy) as usize;
            }
        }
    }
    inter as f32 / uni.max(1) as f32
}

/// Area-uniform samples of a mesh's surface (world frame under `pose`), about
/// [`SURFACE_SPACING_M`] apart.
pub fn surface_samples(mesh: &Mesh, pose: &Iso) -> Vec<Point> {
    let mut out = Vec::new();
    for t in &mesh.triangles {
        let (Some(a), Some(b), Some(c)) = (mesh.vertices.get(t[0] as usize), mesh.vertices.get(t[1] as usize), mesh.vertices.get(t[2] as usize)) else {
            continue;
        };
        let longest = (b - a).norm().max((c - b).norm()).max((a - c).norm());
        let m = ((longest / SURFACE_SPACING_M).ceil() as usize).clamp(1, 200);
        for i in 0..=m {
            for j in 0..=(m - i) {
                let (u, v) = (i as f32 / m as f32, j as f32 / m as f32);
                let p = a + (b - a) * u + (c - a) * v;
                out.push(pose.transform_point(&p));
            }
        }
    }
    out
}

/// Share of the true surface (mesh at `pose`) inside the proxy or within [`SURFACE_TOL_M`].
pub fn surface_inside_share(proxy: &ObjectProxy, mesh: &Mesh, pose: &Iso) -> f32 {
    let samples = surface_samples(mesh, pose);
    if samples.is_empty() {
        return 0.0;
    }
    let inside = samples
        .iter()
        .filter(|p| {
            let q = to_glam(&Point::from(*p - proxy.centroid));
            let proj = proxy.hull.project_local_point(q, true);
            proj.is_inside || (proj.point - q).length() <= SURFACE_TOL_M
        })
        .count();
    inside as f32 / samples.len() as f32
}

/// How far (m) the true object would sink below the proxy's contact plane if the proxy were
/// put down on its resting face with outward normal `normal` (centred frame):
/// `min_p (Q p)_z − min_v (Q (pose·v − c))_z` over hull vertices `p` and mesh vertices `v`,
/// with `Q` the smallest rotation taking `normal` to `−z` and `c` the proxy's centroid.
/// Positive: the true bottom lies below the proxy's (the object sinks into its support after a
/// drop computed on the proxy); negative: it floats.
pub fn resting_sink_m(proxy: &ObjectProxy, mesh: &Mesh, pose: &Iso, normal: &Vec3) -> Option<f32> {
    let down = -Vec3::z();
    let q = Rotation3::rotation_between(normal, &down)
        .or_else(|| (normal.dot(&down) < 0.0).then(|| Rotation3::from_axis_angle(&Vec3::x_axis(), std::f32::consts::PI)))?;
    let proxy_low = proxy.hull_points.iter().map(|p| (q * p).z).fold(f32::INFINITY, f32::min);
    let true_low = mesh.vertices.iter().map(|v| (q * (pose.transform_point(v) - proxy.centroid)).z).fold(f32::INFINITY, f32::min);
    (proxy_low.is_finite() && true_low.is_finite()).then_some(proxy_low - true_low)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::physics::check::SceneModel;
    use crate::scene::{Scene, Segment};
    use crate::catalog::catalog;
    use crate::sim::place::{arrange, Placed};
    use crate::sim::shelf::Shelf;
    use crate::sim::camera::{render, Camera, CameraConfig};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// A random shelf with objects, seen by the simulator's camera (`dense`: the example-scene
    /// settings, else the sparser dataset settings). Segment 0 is the shelf, segment k+1 object
    /// k (objects seen with too few points are left out).
    pub(crate) fn random_scene_with(seed: u64, n_objects: usize, dense: bool) -> Option<(Shelf, Vec<Placed>, Scene)> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let shelf = Shelf::random(&mut rng);
        let n = catalog().len();
        let objs: Vec<usize> = (0..n_objects).map(|k| ((seed as usize) * 7 + k * 5) % n).collect();
        let placed = arrange(&mut rng, &shelf, &objs, &[], seed).ok()?;
        let (w, h, cfg) = if dense { (200, 150, CameraConfig::scene()) } else { (96, 72, CameraConfig::dataset()) };
        let cam = Camera::random(&mut rng, &shelf, w, h);
        let obs = render(&mut rng, &cam, &shelf, &placed, &cfg);
        let mut segments = vec![Segment { id: 0, label: "shelf".into(), is_env: true, points: obs.env, colors: None }];
        for (k, pts) in obs.objects.into_iter().enumerate() {
            if pts.len() >= crate::scene::MIN_OBJECT_POINTS {
                segments.push(Segment { id: k as u32 + 1, label: format!("{}_{}", placed[k].catalog().name, k), is_env: false, points: pts, colors: None });
            }
        }
        Some((shelf, placed, Scene { segments, camera: Some(cam.origin()), warnings: Vec::new() }))
    }

    /// [`random_scene_with`], dense settings.
    pub(crate) fn random_scene(seed: u64, n_objects: usize) -> Option<(Shelf, Vec<Placed>, Scene)> {
        random_scene_with(seed, n_objects, true)
    }

    #[test]
    fn proxies_and_boards_on_rendered_scenes() {
        let mut ious = Vec::new();
        let mut cover = Vec::new();
        let mut board_err = Vec::new();
        for seed in 0..8u64 {
            let Some((shelf, placed, scene)) = random_scene(seed, 4) else { continue };
            let model = match SceneModel::build(&scene, &[]) {
                Ok(m) => m,
                Err(e) => {
                    eprintln!("seed {seed}: {e}");
                    continue;
                }
            };
            for b in &shelf.boards {
                let err = model.env.boards.iter().map(|m| (m.top_z - b.top_z).abs()).fold(f32::INFINITY, f32::min);
                board_err.push(err);
            }
            for (k, p) in placed.iter().enumerate() {
                let Some(proxy) = model.objects.iter().find(|o| o.segment == k as u32 + 1) else { continue };
                let iou = volume_iou(proxy, p.catalog().collider.as_ref(), &p.pose);
                let cov = surface_inside_share(proxy, &p.catalog().mesh, &p.pose);
                eprintln!("seed {seed} {:>16}: iou {iou:.2} cover {cov:.2} depth prior {}", p.catalog().name, proxy.depth_from_prior);
                ious.push(iou);
                cover.push(cov);
            }
        }
        ious.sort_by(|a, b| a.total_cmp(b));
        cover.sort_by(|a, b| a.total_cmp(b));
        let med = |v: &[f32]| v.get(v.len() / 2).copied().unwrap_or(0.0);
        eprintln!("median IoU {:.3} over {} objects; median surface cover {:.3}", med(&ious), ious.len(), med(&cover));
        eprintln!("board height errors: {board_err:?}");
        assert!(med(&ious) >= 0.7, "median IoU {}", med(&ious));
        assert!(med(&cover) >= 0.75, "median cover {}", med(&cover));
    }
}

#[cfg(test)]
mod sink_tests {
    use super::*;
    use crate::perception::proxy::tests::visible_box_points;

    #[test]
    fn resting_sink_is_zero_for_an_exact_proxy_and_the_missing_height_for_a_short_one() {
        // A 6 x 4 x 10 cm box standing at z = 0 (its centre at 5 cm), seen from in front and above.
        let (min, max) = (Point::new(0.97, -0.02, 0.0), Point::new(1.03, 0.02, 0.10));
        let cam = Point::new(0.0, 0.0, 0.6);
        let mesh = crate::catalog::mesh::cuboid(0.06, 0.04, 0.10);
        let pose = Iso::translation(1.0, 0.0, 0.05);
        let seen = visible_box_points(min, max, cam, 0.004);
        let proxy = ObjectProxy::from_cloud(1, "box", &seen, Some(&cam), Some(0.0), None).unwrap();
        let down = -Vec3::z();
        let up = Vec3::z();
        let on_bottom = resting_sink_m(&proxy, &mesh, &pose, &down).unwrap();
        let on_top = resting_sink_m(&proxy, &mesh, &pose, &up).unwrap();
        assert!(on_bottom.abs() < 0.002, "laid on its board: {on_bottom}");
        assert!(on_top.abs() < 0.003, "top seen from above: {on_top}");
        // The same box with its top 2 cm cut off the cloud: turned over, it sinks 2 cm.
        let short: Vec<Point> = seen.iter().copied().filter(|p| p.z <= 0.08).collect();
        let proxy = ObjectProxy::from_cloud(1, "box", &short, Some(&cam), Some(0.0), None).unwrap();
        let on_top = resting_sink_m(&proxy, &mesh, &pose, &up).unwrap();
        assert!((on_top - 0.02).abs() < 0.003, "short proxy: {on_top}");
        // Sides: the bottom and the camera-facing sides are seen, the back is not.
        assert!(proxy.side_seen(&down) && proxy.side_seen(&-Vec3::x()) && !proxy.side_seen(&Vec3::x()));
    }
}
