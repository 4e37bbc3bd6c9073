//! A pinhole depth camera in front of the shelf, ray-cast with parry3d into a single-view,
//! segmented cloud with occlusion and depth noise.
//!
//! Camera frame (optical convention): z forward, x right, y down; `rotation` maps camera to
//! world. A pixel `(u, v)` looks along `R · ((u - cx)/fx, (v - cy)/fy, 1)`.
//!
//! Sampling: the shelf is sampled on the image grid (`width` x `height` rays). Each object is
//! sampled on its own finer grid over the image rectangle its bounding sphere covers (spacing
//! `object_spacing` at the object's distance, coarsened so that at most `max_object_rays` rays
//! are cast), keeping only rays whose first hit is that object. So every visible object gets
//! a useful number of points whatever its size or distance, while occlusion stays exact.

use crate::catalog::library;
use super::place::Placed;
use super::sensor::SensorNoise;
use super::shelf::{Shelf, SHELF_FRONT_X};
use crate::geometry::convert::{to_glam, to_pose, vec_to_glam};
use crate::geometry::{Point, Vec3};
use nalgebra::{Matrix3, Rotation3};
use parry3d::math::{Pose, Vector};
use parry3d::query::{Ray, RayCast};
use parry3d::shape::Cuboid;
use rand::Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

/// Camera distance in front of the shelf's front edge (m), before the height allowance.
pub const DISTANCE_RANGE: (f32, f32) = (0.7, 1.1);
/// Extra distance per metre of shelf height, so tall shelves fit in view.
pub const DISTANCE_PER_HEIGHT: f32 = 0.35;
/// Lateral camera offset range (m).
pub const LATERAL_RANGE: (f32, f32) = (-0.2, 0.2);
/// Camera height offset from the shelf's mid-height (m).
pub const HEIGHT_OFFSET_RANGE: (f32, f32) = (-0.15, 0.25);
/// Look-at point jitter (m, each axis).
pub const LOOK_JITTER: f32 = 0.05;
/// Fraction of the image the shelf may fill (the rest is margin).
pub const FILL: f32 = 0.92;
/// Rays beyond this range (m) see nothing.
pub const MAX_RANGE: f32 = 6.0;
/// Depth noise standard deviation (m).
pub const DEPTH_NOISE: f32 = 0.002;

/// A pinhole camera.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Camera {
    /// Optical centre in the world frame.
    pub position: [f32; 3],
    /// World-from-camera rotation as a quaternion `[x, y, z, w]` (camera z forward, y down).
    pub rotation_xyzw: [f32; 4],
    /// Image width (pixels of the environment grid).
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// Focal length in pixels (x).
    pub fx: f32,
    /// Focal length in pixels (y).
    pub fy: f32,
    /// Principal point x.
    pub cx: f32,
    /// Principal point y.
    pub cy: f32,
}

/// Sampling and noise settings of a render.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraConfig {
    /// Environment grid width (rays).
    pub width: u32,
    /// Environment grid height (rays).
    pub height: u32,
    /// Finest object sampling spacing at the object's distance (m).
    pub object_spacing: f32,
    /// Most rays cast per object (the spacing is coarsened to stay within it).
    pub max_object_rays: u32,
    /// Depth noise standard deviation (m), the same at every range.
    pub noise_sigma: f32,
    /// A real sensor's errors ([`SensorNoise`]); when set it replaces `noise_sigma`.
    pub sensor: Option<SensorNoise>,
}

impl CameraConfig {
    /// Dense settings for example scenes (`gen-scene`).
    pub fn scene() -> CameraConfig {
        CameraConfig { width: 200, height: 150, object_spacing: 0.003, max_object_rays: 6000, noise_sigma: DEPTH_NOISE, sensor: None }
    }

    /// Cheap settings for training data (clouds are subsampled to 512/2048 points anyway).
    pub fn dataset() -> CameraConfig {
        CameraConfig { width: 96, height: 72, object_spacing: 0.004, max_object_rays: 2500, noise_sigma: DEPTH_NOISE, sensor: None }
    }
}

/// The observed cloud: environment points and each object's points (input order).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Observation {
    /// Points of the shelf.
    pub env: Vec<Point>,
    /// Points of each object, in the order the objects were given.
    pub objects: Vec<Vec<Point>>,
}

impl Camera {
    /// Camera at `position` looking at `target` (world up = +z), with intrinsics fitted so the
    /// shelf fills `FILL` of a `width` x `height` image.
    pub fn look_at(position: Point, target: Point, shelf: &Shelf, width: u32, height: u32) -> Camera {
        let fwd = (target - position).try_normalize(1e-9).unwrap_or(Vec3::x());
        let right = fwd.cross(&Vec3::z()).try_normalize(1e-9).unwrap_or(-Vec3::y());
        let down = fwd.cross(&right);
        let rot = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[right, down, fwd]));
        let q = nalgebra::UnitQuaternion::from_rotation_matrix(&rot);
        let (cx, cy) = (width as f32 / 2.0, height as f32 / 2.0);
        // Largest focal length keeping every shelf corner inside the image.
        let (lo, hi) = shelf.bounds();
        let mut f = f32::INFINITY;
        for i in 0..8 {
            let c = Point::new(
                if i & 1 == 0 { lo.x } else { hi.x },
                if i & 2 == 0 { lo.y } else { hi.y },
                if i & 4 == 0 { lo.z } else { hi.z },
            );
            let pc = rot.inverse() * (c - position);
            if pc.z <= 1e-3 {
                continue;
            }
            let (ax, ay) = ((pc.x / pc.z).abs(), (pc.y / pc.z).abs());
            if ax > 1e-6 {
                f = f.min(FILL * cx / ax);
            }
            if ay > 1e-6 {
                f = f.min(FILL * cy / ay);
            }
        }
        if !f.is_finite() {
            f = width as f32;
        }
        let c = q.quaternion().coords;
        Camera { position: [position.x, position.y, position.z], rotation_xyzw: [c.x, c.y, c.z, c.w], width, height, fx: f, fy: f, cx, cy }
    }

    /// A camera in front of `shelf`, pose jittered by `rng`.
    pub fn random<R: Rng + ?Sized>(rng: &mut R, shelf: &Shelf, width: u32, height: u32) -> Camera {
        let (lo, hi) = shelf.bounds();
        let mid_z = (lo.z + hi.z) / 2.0;
        let d = rng.random_range(DISTANCE_RANGE.0..=DISTANCE_RANGE.1) + DISTANCE_PER_HEIGHT * (hi.z - lo.z);
        let pos = Point::new(
            SHELF_FRONT_X - d,
            rng.random_range(LATERAL_RANGE.0..=LATERAL_RANGE.1),
            mid_z + rng.random_range(HEIGHT_OFFSET_RANGE.0..=HEIGHT_OFFSET_RANGE.1),
        );
        let mut j = || rng.random_range(-LOOK_JITTER..=LOOK_JITTER);
        let target = Point::new(SHELF_FRONT_X + shelf.depth * 0.5 + j(), pos.y * 0.3 + j(), mid_z + j());
        Camera::look_at(pos, target, shelf, width, height)
    }

    /// Optical centre.
    pub fn origin(&self) -> Point {
        Point::from(self.position)
    }

    /// World-from-camera rotation.
    pub fn rotation(&self) -> Rotation3<f32> {
        let [x, y, z, w] = self.rotation_xyzw;
        nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z)).to_rotation_matrix()
    }

    /// Unit world direction of the ray through continuous pixel coordinates `(u, v)`.
    pub fn ray_dir(&self, u: f32, v: f32) -> Vec3 {
        (self.rotation() * Vec3::new((u - self.cx) / self.fx, (v - self.cy) / self.fy, 1.0)).normalize()
    }

    /// Pixel coordinates and depth (camera z) of a world point.
    pub fn project(&self, p: &Point) -> (f32, f32, f32) {
        let pc = self.rotation().inverse() * (p - self.origin());
        (self.fx * pc.x / pc.z + self.cx, self.fy * pc.y / pc.z + self.cy, pc.z)
    }
}

struct Target<'a> {
    pose: Pose,
    shape: &'a dyn parry3d::shape::Shape,
    center: Vector,
    radius: f32,
}

/// Entry distance of a ray into a sphere, `None` if it misses.
fn sphere_entry(ray: &Ray, c: Vector, r: f32) -> Option<f32> {
    let oc = c - ray.origin;
    let t = oc.dot(ray.dir);
    let d2 = oc.length_squared() - t * t;
    if d2 > r * r {
        return None;
    }
    let entry = t - (r * r - d2).sqrt();
    if t + r < 0.0 {
        None
    } else {
        Some(entry.max(0.0))
    }
}

struct World<'a> {
    shelf: Vec<(Pose, Cuboid)>,
    objects: Vec<Target<'a>>,
}

impl World<'_> {
    /// |cos| of the angle between `ray` and the normal of the surface it hits at `t`: object
    /// `object`, or the shelf when `None` (1 when the normal cannot be found).
    fn incidence(&self, ray: &Ray, t: f32, object: Option<usize>) -> f32 {
        let hit = match object {
            Some(k) => self.objects[k].shape.cast_ray_and_get_normal(&self.objects[k].pose, ray, t + 1e-3, true),
            None => self.shelf.iter().filter_map(|(pose, cub)| cub.cast_ray_and_get_normal(pose, ray, t + 1e-3, true)).min_by(|a, b| a.time_of_impact.total_cmp(&b.time_of_impact)),
        };
        hit.map(|h| h.normal.dot(ray.dir).abs()).unwrap_or(1.0)
    }

    /// Nearest hit `(toi, Some(object) | None for shelf)` before `max`, skipping object `skip`.
    fn nearest(&self, ray: &Ray, max: f32, skip: Option<usize>) -> Option<(f32, Option<usize>)> {
        let mut best: Option<(f32, Option<usize>)> = None;
        let mut limit = max;
        for (pose, cub) in &self.shelf {
            if let Some(t) = cub.cast_ray(pose, ray, limit, true) {
                limit = t;
                best = Some((t, None));
            }
        }
        for (i, o) in self.objects.iter().enumerate() {
            if Some(i) == skip {
                continue;
            }
            match sphere_entry(ray, o.center, o.radius) {
                Some(e) if e < limit => {}
                _ => continue,
            }
            if let Some(t) = o.shape.cast_ray(&o.pose, ray, limit, true) {
                limit = t;
                best = Some((t, Some(i)));
            }
        }
        best
    }
}

/// Renders the shelf and the placed objects from `camera`.
pub fn render<R: Rng + ?Sized>(rng: &mut R, camera: &Camera, shelf: &Shelf, objects: &[Placed], cfg: &CameraConfig) -> Observation {
    let cat = library();
    let world = World {
        shelf: shelf.boxes.iter().map(|b| b.collider()).collect(),
        objects: objects
            .iter()
            .map(|p| {
                let o = cat[p.object];
                Target { pose: to_pose(&p.pose), shape: o.trimesh.as_ref(), center: vec_to_glam(&p.pose.translation.vector), radius: o.bounding_radius }
            })
            .collect(),
    };
    // Internal invariant: the standard deviation is a finite non-negative constant.
    let noise = Normal::new(0.0f32, cfg.noise_sigma.max(0.0)).expect("valid noise sigma"); // invariant: sigma clamped to >= 0
    let origin = to_glam(&camera.origin());
    let rot = camera.rotation();
    // The environment grid may differ from the camera's nominal size: scale the intrinsics.
    let (sx, sy) = (camera.width as f32 / cfg.width as f32, camera.height as f32 / cfg.height as f32);
    let mut out = Observation { env: Vec::new(), objects: vec![Vec::new(); objects.len()] };
    let point_at = |ray: &Ray, t: f32, n: f32| Point::new(ray.origin.x + ray.dir.x * (t + n), ray.origin.y + ray.dir.y * (t + n), ray.origin.z + ray.dir.z * (t + n));
    let dir_of = |u: f32, v: f32| -> Vector {
        let d = rot * Vec3::new((u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy, 1.0);
        vec_to_glam(&d.normalize())
    };

    for j in 0..cfg.height {
        for i in 0..cfg.width {
            let (u, v) = ((i as f32 + 0.5) * sx, (j as f32 + 0.5) * sy);
            let ray = Ray::new(origin, dir_of(u, v));
            if let Some((t, None)) = world.nearest(&ray, MAX_RANGE, None) {
                match &cfg.sensor {
                    None => out.env.push(point_at(&ray, t, noise.sample(rng))),
                    Some(s) => {
                        if let Some(r) = s.range(rng, t, world.incidence(&ray, t, None)) {
                            out.env.push(point_at(&ray, r, 0.0));
                        }
                    }
                }
            }
        }
    }

    for (k, target) in world.objects.iter().enumerate() {
        let c = crate::geometry::convert::to_point(target.center);
        let (uc, vc, z) = camera.project(&c);
        if z <= target.radius {
            continue; // Behind or around the camera: not observable.
        }
        let half_px = camera.fx * target.radius / (z - target.radius);
        let spacing_px = (camera.fx * cfg.object_spacing / z).max(2.0 * half_px / (cfg.max_object_rays.max(1) as f32).sqrt());
        let (u0, u1) = ((uc - half_px).max(0.0), (uc + half_px).min(camera.width as f32));
        let (v0, v1) = ((vc - half_px).max(0.0), (vc + half_px).min(camera.height as f32));
        if u1 <= u0 || v1 <= v0 || spacing_px <= 0.0 {
            continue;
        }
        let mut v = v0 + spacing_px / 2.0;
        while v < v1 {
            let mut u = u0 + spacing_px / 2.0;
            while u < u1 {
                let ray = Ray::new(origin, dir_of(u, v));
                if sphere_entry(&ray, target.center, target.radius).is_some() {
                    if let Some(t) = target.shape.cast_ray(&target.pose, &ray, MAX_RANGE, true) {
                        if world.nearest(&ray, t, Some(k)).is_none() {
                            match &cfg.sensor {
                                None => out.objects[k].push(point_at(&ray, t, noise.sample(rng))),
                                Some(s) => {
                                    let next = Ray::new(origin, dir_of(u + spacing_px, v));
                                    let t_next = world.nearest(&next, MAX_RANGE, None).map(|(t, _)| t);
                                    let r = s.flying(rng, t, t_next).or_else(|| s.range(rng, t, world.incidence(&ray, t, Some(k))));
                                    if let Some(r) = r {
                                        out.objects[k].push(point_at(&ray, r, 0.0));
                                    }
                                }
                            }
                        }
                    }
                }
                u += spacing_px;
            }
            v += spacing_px;
        }
    }
    if let Some(s) = &cfg.sensor {
        s.bleed(rng, &mut out);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::catalog::index_of;
    use crate::sim::place::arrange;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn camera_sees_shelf_and_visible_objects() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let shelf = Shelf::random(&mut rng);
        let objs: Vec<usize> = ["mustard_bottle", "tomato_soup_can", "cracker_box"].iter().map(|n| index_of(n).unwrap()).collect();
        let placed = arrange(&mut rng, &shelf, &objs, &[], 5).unwrap();
        let cam = Camera::random(&mut rng, &shelf, 200, 150);
        let obs = render(&mut rng, &cam, &shelf, &placed, &CameraConfig::scene());
        assert!(obs.env.len() > 5000, "{}", obs.env.len());
        // Every object point lies near that object's true surface (within noise), in front of the camera.
        for (k, pts) in obs.objects.iter().enumerate() {
            let o = placed[k].catalog();
            let pose = to_pose(&placed[k].pose);
            for p in pts.iter().step_by(7) {
                let d = o.trimesh.distance_to_point(&pose, to_glam(p), true);
                assert!(d < 0.012, "{} point {} m off", o.name, d);
                assert!(cam.project(p).2 > 0.0);
            }
        }
        let total: usize = obs.objects.iter().map(|v| v.len()).sum();
        assert!(total > 300, "{total}");
        // Camera in front of the shelf, looking into it.
        assert!(cam.position[0] < SHELF_FRONT_X);
        assert!(cam.ray_dir(cam.cx, cam.cy).x > 0.5);
    }

    #[test]
    fn occluded_object_gets_no_points() {
        // A small can directly behind a large box, as seen from a camera on the same line.
        let shelf = Shelf::build(0.8, 0.4, &[0.1, 0.5], 0.02, 0.02, true, None);
        let mk = |name: &str, x: f32| {
            let o = index_of(name).unwrap();
            let sp = &library()[o].stable_poses.iter().find(|p| p.normal.z < -0.99).unwrap().clone();
            let pose = crate::geometry::Iso::from_parts(
                nalgebra::Translation3::new(x, 0.0, 0.1 + sp.height),
                nalgebra::UnitQuaternion::from_rotation_matrix(&sp.rotation),
            );
            Placed { object: o, pose, board: 0 }
        };
        let placed = vec![mk("cracker_box", 0.56), mk("tuna_fish_can", 0.8)];
        let cam = Camera::look_at(Point::new(-0.3, 0.0, 0.15), Point::new(0.7, 0.0, 0.15), &shelf, 200, 150);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let obs = render(&mut rng, &cam, &shelf, &placed, &CameraConfig::scene());
        assert!(obs.objects[0].len() > 200);
        assert_eq!(obs.objects[1].len(), 0);
    }
}
