//! Truth-based evaluation for generated scenes: how well proxies cover the true meshes, and
//! (with the simulator's true geometry) what the true verdict of an arrangement is.
//!
//! Volume IoU is estimated on a regular grid of [`IOU_GRID`]³ cell centres over the union of
//! the two shapes' bounds; surface coverage is the share of area-uniform samples of the true
//! mesh that lie inside the proxy or within [`SURFACE_TOL_M`] of it.

use super::convert::to_glam;
use super::proxy::ObjectProxy;
use crate::geometry::{Aabb, Iso, Point};
use crate::sim::Mesh;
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
    let tb = truth.compute_aabb(&super::convert::to_pose(truth_pose));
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

/// World bounds of a mesh at a pose.
pub fn mesh_bounds(mesh: &Mesh, pose: &Iso) -> Option<Aabb> {
    let pts: Vec<Point> = mesh.vertices.iter().map(|v| pose.transform_point(v)).collect();
    Aabb::from_points(&pts)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::physics::check::SceneModel;
    use crate::scene::{Scene, Segment};
    use crate::sim::catalog::catalog;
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
                let tb = mesh_bounds(&p.catalog().mesh, &p.pose).unwrap();
                let seg = scene.by_id(k as u32 + 1).unwrap();
                let ob = seg.bounds().unwrap();
                eprintln!(
                    "seed {seed} {:>16}: iou {iou:.2} cover {cov:.2} prior {} n {} true {:?}..{:?} proxy {:?}..{:?} seen {:?}..{:?}",
                    p.catalog().name,
                    proxy.depth_from_prior,
                    seg.points.len(),
                    tb.min.coords.as_slice().iter().map(|v| (v * 1000.0).round()).collect::<Vec<_>>(),
                    tb.max.coords.as_slice().iter().map(|v| (v * 1000.0).round()).collect::<Vec<_>>(),
                    (proxy.centroid + proxy.local_bounds.min.coords).coords.as_slice().iter().map(|v| (v * 1000.0).round()).collect::<Vec<_>>(),
                    (proxy.centroid + proxy.local_bounds.max.coords).coords.as_slice().iter().map(|v| (v * 1000.0).round()).collect::<Vec<_>>(),
                    ob.min.coords.as_slice().iter().map(|v| (v * 1000.0).round()).collect::<Vec<_>>(),
                    ob.max.coords.as_slice().iter().map(|v| (v * 1000.0).round()).collect::<Vec<_>>(),
                );
                ious.push(iou);
                cover.push(cov);
            }
        }
        ious.sort_by(|a, b| a.total_cmp(b));
        cover.sort_by(|a, b| a.total_cmp(b));
        let med = |v: &[f32]| v.get(v.len() / 2).copied().unwrap_or(0.0);
        eprintln!("median IoU {:.3} over {} objects; median surface cover {:.3}", med(&ious), ious.len(), med(&cover));
        eprintln!("board height errors: {board_err:?}");
        assert!(!ious.is_empty());
    }
}

#[cfg(test)]
mod debug_tests {
    use super::tests::random_scene_with;
    use crate::physics::env::EnvModel;

    #[test]
    fn debug_boards() {
        for seed in 0..16u64 {
            let Some((shelf, _placed, scene)) = random_scene_with(seed / 2, 4, seed % 2 == 0) else { continue };
            let env = EnvModel::from_points_seen_from(&scene.env_points(), scene.camera.as_ref()).unwrap();
            let truth: Vec<(f32, f32)> = shelf.boards.iter().map(|b| (b.top_z, b.clearance)).collect();
            let thick: Vec<String> = shelf.boxes.iter().map(|b| format!("{}:{:.3}", b.name, 2.0 * b.half_extents[2])).collect();
            eprintln!("seed {seed} cam {:?}\n truth {truth:?}\n boxes {thick:?}", scene.camera.map(|c| c.z));
            for (b, bot) in env.boards.iter().zip(&env.board_bottoms) {
                eprintln!("  found top {:.4} bottom {:.4} x {:.3}..{:.3} y {:.3}..{:.3} clear {:.3}", b.top_z, bot, b.min_xy[0], b.max_xy[0], b.min_xy[1], b.max_xy[1], b.clearance);
            }
            for w in &env.walls {
                eprintln!("  wall {:?} inner {:.3}", w.side, w.inner);
            }
        }
    }
}

#[cfg(test)]
mod realistic_tests {
    use super::tests::random_scene;
    use crate::physics::check::{check_candidate, check_candidates, SceneModel};
    use crate::physics::settle::settle;
    use nalgebra::Matrix4;

    #[test]
    fn observed_arrangements_pass_checks_and_settle() {
        let (mut passed, mut total, mut settled) = (0, 0, 0);
        for seed in 0..8u64 {
            let Some((_shelf, _placed, scene)) = random_scene(seed, 4) else { continue };
            let ids: Vec<u32> = scene.objects().map(|s| s.id).collect();
            let model = SceneModel::build(&scene, &ids).unwrap();
            let r = check_candidate(&model, &vec![Matrix4::identity(); ids.len()]);
            total += 1;
            passed += r.passed as usize;
            if !r.passed {
                for o in &r.objects {
                    if !o.failures.is_empty() {
                        eprintln!("seed {seed} {}: {:?} snap {:.3}", o.label, o.failures, o.snap_dz_m);
                    }
                }
            }
            let s = settle(&model, &r.transforms).unwrap();
            settled += s.passed as usize;
            if !s.passed {
                eprintln!("seed {seed} settle: {:?}", s.objects.iter().map(|o| (o.label.clone(), o.displacement_m, o.rotation_deg)).collect::<Vec<_>>());
            }
        }
        eprintln!("observed arrangements: {passed}/{total} pass checks, {settled}/{total} settle");
    }

    #[test]
    fn cost_of_32_candidates_of_6_rendered_objects() {
        let (_shelf, _placed, scene) = (0..20u64).filter_map(|s| random_scene(s, 6)).find(|(_, _, sc)| sc.objects().count() == 6).unwrap();
        let ids: Vec<u32> = scene.objects().map(|s| s.id).collect();
        let model = SceneModel::build(&scene, &ids).unwrap();
        let cands: Vec<Vec<Matrix4<f32>>> = (0..32)
            .map(|c| {
                (0..6)
                    .map(|k| nalgebra::Isometry3::translation(0.003 * ((c + k) % 4) as f32, 0.004 * ((c * 3 + k) % 5) as f32 - 0.008, 0.005 * (c % 3) as f32).to_homogeneous())
                    .collect()
            })
            .collect();
        let _ = check_candidates(&model, &cands);
        let reps = 10;
        let t0 = std::time::Instant::now();
        for _ in 0..reps {
            let _ = check_candidates(&model, &cands);
        }
        let par = t0.elapsed().as_secs_f64() * 1e3 / reps as f64;
        let t0 = std::time::Instant::now();
        for _ in 0..reps {
            for c in &cands {
                let _ = check_candidate(&model, c);
            }
        }
        let seq = t0.elapsed().as_secs_f64() * 1e3 / reps as f64;
        let verts: Vec<usize> = model.objects.iter().map(|o| o.hull_points.len()).collect();
        eprintln!("rendered 6-object scene, 32 candidates: {par:.2} ms parallel, {seq:.2} ms sequential; hull vertices {verts:?}");
        assert!(par < 50.0);
    }
}
