//! Closed triangle meshes built in code: lofts of elliptical rings (cans, bottles, fruit),
//! hollow revolves (bowl, mug body), swept tubes (banana, mug handle) and boxes.
//!
//! Every builder returns an outward-oriented mesh in which each undirected edge is shared by
//! exactly two triangles (closed / watertight). Volume and centre of mass use the divergence
//! theorem: each triangle `(a, b, c)` with the origin spans a signed tetrahedron of volume
//! `a · (b × c) / 6` whose centroid is `(a + b + c) / 4`.

use crate::geometry::{Point, Vec3};
use std::collections::HashMap;
use std::f32::consts::TAU;

/// A triangle mesh (object frame, metres); triangles are counter-clockwise seen from outside.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Mesh {
    /// Vertex positions.
    pub vertices: Vec<Point>,
    /// Vertex indices of each triangle.
    pub triangles: Vec<[u32; 3]>,
}

impl Mesh {
    /// Enclosed volume (m³), positive for an outward-oriented closed mesh.
    pub fn volume(&self) -> f32 {
        let mut v = 0.0f64;
        for t in &self.triangles {
            let [a, b, c] = self.corners(t);
            v += a.dot(&b.cross(&c)) / 6.0;
        }
        v as f32
    }

    /// Centre of mass of the enclosed solid (uniform density); bbox centre if the volume is ~0.
    pub fn center_of_mass(&self) -> Point {
        let mut v = 0.0f64;
        let mut m = nalgebra::Vector3::<f64>::zeros();
        for t in &self.triangles {
            let [a, b, c] = self.corners(t);
            let dv = a.dot(&b.cross(&c)) / 6.0;
            v += dv;
            m += (a + b + c) * (dv / 4.0);
        }
        if v.abs() < 1e-15 {
            return self.bbox_center();
        }
        let c = m / v;
        Point::new(c.x as f32, c.y as f32, c.z as f32)
    }

    /// Inertia tensor (kg·m²) about the centre of mass for a uniform `density` (kg/m³).
    /// A tetrahedron (origin, a, b, c) contributes the second moment
    /// `∫ x xᵀ dV = det[a b c]/120 · (a aᵀ + b bᵀ + c cᵀ + s sᵀ)`, `s = a + b + c`;
    /// the tensor is `I = tr(C) 𝟙 - C` after shifting `C` to the centre of mass.
    pub fn inertia(&self, density: f32) -> nalgebra::Matrix3<f32> {
        let mut c = nalgebra::Matrix3::<f64>::zeros();
        let mut v = 0.0f64;
        let mut m1 = nalgebra::Vector3::<f64>::zeros();
        for t in &self.triangles {
            let [a, b, cc] = self.corners(t);
            let det = a.dot(&b.cross(&cc));
            let s = a + b + cc;
            c += (a * a.transpose() + b * b.transpose() + cc * cc.transpose() + s * s.transpose()) * (det / 120.0);
            v += det / 6.0;
            m1 += s * (det / 24.0);
        }
        let rho = density as f64;
        if v.abs() < 1e-15 {
            return nalgebra::Matrix3::zeros();
        }
        let com = m1 / v;
        let c_com = (c - com * com.transpose() * v) * rho;
        let inertia = nalgebra::Matrix3::identity() * c_com.trace() - c_com;
        inertia.cast::<f32>()
    }

    /// Centre of the axis-aligned bounding box (origin for an empty mesh).
    pub fn bbox_center(&self) -> Point {
        match crate::geometry::Aabb::from_points(&self.vertices) {
            Some(b) => b.center(),
            None => Point::origin(),
        }
    }

    /// Axis-aligned bounds `(min, max)`; both the origin for an empty mesh.
    pub fn bounds(&self) -> (Point, Point) {
        match crate::geometry::Aabb::from_points(&self.vertices) {
            Some(b) => (b.min, b.max),
            None => (Point::origin(), Point::origin()),
        }
    }

    /// Whether every undirected edge is used exactly twice, once in each direction.
    pub fn is_closed(&self) -> bool {
        let mut directed: HashMap<(u32, u32), u32> = HashMap::new();
        for t in &self.triangles {
            for k in 0..3 {
                let e = (t[k], t[(k + 1) % 3]);
                *directed.entry(e).or_insert(0) += 1;
            }
        }
        directed.iter().all(|(&(a, b), &n)| n == 1 && directed.get(&(b, a)) == Some(&1))
    }

    /// Moves every vertex by `offset`.
    pub fn translate(&mut self, offset: Vec3) {
        for v in &mut self.vertices {
            *v += offset;
        }
    }

    /// Appends another mesh (as a separate closed component).
    pub fn append(&mut self, other: &Mesh) {
        let base = self.vertices.len() as u32;
        self.vertices.extend_from_slice(&other.vertices);
        self.triangles.extend(other.triangles.iter().map(|t| [t[0] + base, t[1] + base, t[2] + base]));
    }

    /// Reverses every triangle's winding.
    fn flip(&mut self) {
        for t in &mut self.triangles {
            t.swap(1, 2);
        }
    }

    /// Flips the mesh if it is inward-oriented (negative volume).
    fn orient_outward(mut self) -> Mesh {
        if self.volume() < 0.0 {
            self.flip();
        }
        self
    }

    fn corners(&self, t: &[u32; 3]) -> [nalgebra::Vector3<f64>; 3] {
        t.map(|i| self.vertices[i as usize].coords.cast::<f64>())
    }
}

/// One ring of a loft: height `z` and ellipse semi-axes `ax` (along x), `ay` (along y).
/// A ring with both semi-axes zero is a pole (a single vertex); only the first and last may be.
#[derive(Clone, Copy, Debug)]
pub struct Ring {
    /// Height of the ring.
    pub z: f32,
    /// Semi-axis along x.
    pub ax: f32,
    /// Semi-axis along y.
    pub ay: f32,
}

/// Shorthand for a circular ring of radius `r` at height `z`.
pub fn ring(z: f32, r: f32) -> Ring {
    Ring { z, ax: r, ay: r }
}

/// Shorthand for an elliptical ring.
pub fn ering(z: f32, ax: f32, ay: f32) -> Ring {
    Ring { z, ax, ay }
}

/// Vertex layout of a loft, so callers can pick vertices for convex collider pieces.
#[derive(Clone, Debug)]
pub struct LoftLayout {
    /// For each ring: `None` for a pole at that index, else the first vertex index of the ring.
    pub ring_start: Vec<Option<u32>>,
    /// Index of the pole vertex of each ring that is a pole.
    pub pole: Vec<Option<u32>>,
    /// Vertices per (non-pole) ring.
    pub segments: u32,
}

impl LoftLayout {
    /// Vertex indices of ring `r` at angular indices `k0..=k1` (wrapping), or its pole.
    pub fn ring_vertices(&self, r: usize, k0: u32, k1: u32) -> Vec<u32> {
        if let Some(p) = self.pole[r] {
            return vec![p];
        }
        let start = self.ring_start[r].unwrap_or(0);
        (k0..=k1).map(|k| start + k % self.segments).collect()
    }
}

/// Loft through rings from bottom to top (the profile is walked with the solid on its inner
/// side, so a hollow profile that goes up the outside and back down the inside also works).
/// The first and last rings must be poles (zero radius) so the surface closes.
pub fn loft(rings: &[Ring], segments: u32) -> (Mesh, LoftLayout) {
    let mut mesh = Mesh::default();
    let mut ring_start = Vec::with_capacity(rings.len());
    let mut pole = Vec::with_capacity(rings.len());
    for r in rings {
        if r.ax <= 0.0 && r.ay <= 0.0 {
            pole.push(Some(mesh.vertices.len() as u32));
            ring_start.push(None);
            mesh.vertices.push(Point::new(0.0, 0.0, r.z));
        } else {
            pole.push(None);
            ring_start.push(Some(mesh.vertices.len() as u32));
            for k in 0..segments {
                // Half-segment offset: hull facets (not edges) face ±x and ±y, so an object
                // lying on its side rests centred on a facet.
                let th = TAU * (k as f32 + 0.5) / segments as f32;
                mesh.vertices.push(Point::new(r.ax * th.cos(), r.ay * th.sin(), r.z));
            }
        }
    }
    let n = segments;
    for i in 0..rings.len().saturating_sub(1) {
        match (pole[i], pole[i + 1], ring_start[i], ring_start[i + 1]) {
            (Some(p), None, _, Some(s)) => {
                for k in 0..n {
                    mesh.triangles.push([p, s + (k + 1) % n, s + k]);
                }
            }
            (None, Some(p), Some(s), _) => {
                for k in 0..n {
                    mesh.triangles.push([p, s + k, s + (k + 1) % n]);
                }
            }
            (None, None, Some(a), Some(b)) => {
                for k in 0..n {
                    let k1 = (k + 1) % n;
                    mesh.triangles.push([a + k, a + k1, b + k1]);
                    mesh.triangles.push([a + k, b + k1, b + k]);
                }
            }
            // Two consecutive poles enclose nothing.
            _ => {}
        }
    }
    (mesh.orient_outward(), LoftLayout { ring_start, pole, segments })
}

/// A closed tube swept along a centreline with per-sample radii, capped by pole vertices at
/// `start_cap` and `end_cap`. `binormal` is a fixed unit vector orthogonal to the centreline's
/// plane. Returns the mesh and, per centreline sample, the first vertex of its ring.
pub fn swept_tube(
    centre: &[Point],
    radii: &[f32],
    binormal: Vec3,
    start_cap: Point,
    end_cap: Point,
    segments: u32,
) -> (Mesh, Vec<u32>) {
    let mut mesh = Mesh::default();
    let n = segments;
    mesh.vertices.push(start_cap);
    let mut starts = Vec::with_capacity(centre.len());
    for (j, (c, r)) in centre.iter().zip(radii).enumerate() {
        let prev = centre[j.saturating_sub(1)];
        let next = centre[(j + 1).min(centre.len() - 1)];
        let tangent = (next - prev).try_normalize(1e-9).unwrap_or(Vec3::x());
        let normal = binormal.cross(&tangent).normalize();
        starts.push(mesh.vertices.len() as u32);
        for k in 0..n {
            // Half-segment offset, as in `loft`: a facet, not a ridge, faces ±binormal.
            let th = TAU * (k as f32 + 0.5) / n as f32;
            mesh.vertices.push(c + (normal * th.cos() + binormal * th.sin()) * *r);
        }
    }
    let end = mesh.vertices.len() as u32;
    mesh.vertices.push(end_cap);
    if let (Some(&first), Some(&last)) = (starts.first(), starts.last()) {
        for k in 0..n {
            mesh.triangles.push([0, first + (k + 1) % n, first + k]);
            mesh.triangles.push([end, last + k, last + (k + 1) % n]);
        }
    }
    for w in starts.windows(2) {
        let (a, b) = (w[0], w[1]);
        for k in 0..n {
            let k1 = (k + 1) % n;
            mesh.triangles.push([a + k, a + k1, b + k1]);
            mesh.triangles.push([a + k, b + k1, b + k]);
        }
    }
    (mesh.orient_outward(), starts)
}

/// Axis-aligned box centred at the origin with the given full edge lengths.
pub fn cuboid(sx: f32, sy: f32, sz: f32) -> Mesh {
    let (hx, hy, hz) = (sx / 2.0, sy / 2.0, sz / 2.0);
    let mut vertices = Vec::with_capacity(8);
    for i in 0..8u32 {
        let x = if i & 1 == 0 { -hx } else { hx };
        let y = if i & 2 == 0 { -hy } else { hy };
        let z = if i & 4 == 0 { -hz } else { hz };
        vertices.push(Point::new(x, y, z));
    }
    // Faces as quads (counter-clockwise from outside), split into two triangles each.
    let quads: [[u32; 4]; 6] = [
        [0, 2, 3, 1], // -z
        [4, 5, 7, 6], // +z
        [0, 1, 5, 4], // -y
        [2, 6, 7, 3], // +y
        [0, 4, 6, 2], // -x
        [1, 3, 7, 5], // +x
    ];
    let mut triangles = Vec::with_capacity(12);
    for q in quads {
        triangles.push([q[0], q[1], q[2]]);
        triangles.push([q[0], q[2], q[3]]);
    }
    Mesh { vertices, triangles }.orient_outward()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f32::consts::PI;

    #[test]
    fn cuboid_is_closed_with_exact_volume() {
        let m = cuboid(0.1, 0.2, 0.3);
        assert!(m.is_closed());
        assert!((m.volume() - 0.006).abs() < 1e-7);
        assert!(m.center_of_mass().coords.norm() < 1e-6);
    }

    #[test]
    fn cylinder_loft_volume_near_analytic() {
        let (r, h) = (0.05, 0.1);
        let (m, _) = loft(&[ring(0.0, 0.0), ring(0.0, r), ring(h, r), ring(h, 0.0)], 64);
        assert!(m.is_closed());
        let analytic = PI * r * r * h;
        // A 64-gon holds (64/2π)·sin(2π/64) ≈ 99.84% of the circle's area.
        assert!((m.volume() / analytic - 1.0).abs() < 0.005, "{}", m.volume() / analytic);
        assert!((m.center_of_mass().z - h / 2.0).abs() < 1e-5);
    }

    #[test]
    fn hollow_loft_is_closed_and_smaller() {
        let rings = [ring(0.0, 0.0), ring(0.0, 0.05), ring(0.1, 0.05), ring(0.1, 0.045), ring(0.01, 0.045), ring(0.01, 0.0)];
        let (m, _) = loft(&rings, 48);
        assert!(m.is_closed());
        let full = PI * 0.05f32.powi(2) * 0.1;
        let cavity = PI * 0.045f32.powi(2) * 0.09;
        assert!((m.volume() / (full - cavity) - 1.0).abs() < 0.01);
    }

    #[test]
    fn cuboid_inertia_matches_formula() {
        let m = cuboid(0.1, 0.2, 0.3);
        let i = m.inertia(1000.0);
        let mass = 6.0;
        assert!((i[(0, 0)] - mass * (0.04 + 0.09) / 12.0).abs() < 1e-5);
        assert!((i[(2, 2)] - mass * (0.01 + 0.04) / 12.0).abs() < 1e-5);
        assert!(i[(0, 1)].abs() < 1e-6);
    }

    #[test]
    fn swept_tube_is_closed() {
        let centre: Vec<Point> = (0..10).map(|i| Point::new(i as f32 * 0.01, 0.0, 0.0)).collect();
        let radii = vec![0.01; 10];
        let (m, _) = swept_tube(&centre, &radii, Vec3::z(), Point::new(-0.001, 0.0, 0.0), Point::new(0.091, 0.0, 0.0), 24);
        assert!(m.is_closed());
        let analytic = PI * 0.01f32.powi(2) * 0.09;
        assert!(m.volume() > 0.95 * analytic && m.volume() < 1.1 * analytic);
    }
}
