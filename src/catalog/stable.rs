//! Stable resting poses of a rigid object on a horizontal plane, by the quasi-static method
//! on its convex hull (the method of trimesh's `compute_stable_poses` without COM sampling).
//!
//! 1. Merge coplanar hull triangles into facets (polygons).
//! 2. A facet's prior probability is the solid angle it subtends from the centre of mass,
//!    divided by 4π (the object is dropped in a uniformly random orientation). The solid angle
//!    of a triangle `a, b, c` (relative to the COM) is, after Van Oosterom & Strackee,
//!    `Ω = 2 atan2(a·(b×c), |a||b||c| + (a·b)|c| + (a·c)|b| + (b·c)|a|)`; over a closed hull
//!    around the COM the facets' angles sum to 4π.
//! 3. A facet is stable when the COM, projected along the facet normal, falls strictly inside
//!    it. Otherwise the object tips over the boundary edge nearest the projected COM onto the
//!    neighbouring facet; its probability flows along these edges until it reaches a stable
//!    facet.

use super::mesh::Mesh;
use crate::geometry::convert::to_glam;
use crate::geometry::{Point, Vec3};
use nalgebra::{Rotation3, Vector3};
use std::collections::HashMap;

/// Two hull triangles are one facet when their normals differ by less than this (cosine).
pub const COPLANAR_COS: f64 = 0.999_999;
/// The projected COM must lie this far (m) inside every facet edge for the facet to be stable.
pub const STABLE_EPS: f64 = 1e-7;

/// One stable resting orientation of an object on a horizontal plane.
#[derive(Clone, Debug, PartialEq)]
pub struct StablePose {
    /// Rotation (object frame -> world) that puts the facet down (its normal to -z).
    pub rotation: Rotation3<f32>,
    /// Height of the object frame's origin above the support plane when resting.
    pub height: f32,
    /// Probability of coming to rest on this facet.
    pub probability: f32,
    /// Outward facet normal in the object frame.
    pub normal: Vec3,
    /// Distance (m) from the projected COM to the nearest facet edge (stability margin).
    pub margin: f32,
}

struct Facet {
    normal: Vector3<f64>,
    /// A point of the facet's plane.
    origin: Vector3<f64>,
    /// Directed boundary edges (counter-clockwise seen from outside), with the neighbouring facet.
    boundary: Vec<(Vector3<f64>, Vector3<f64>, usize)>,
    solid_angle: f64,
}

/// Hull triangles of a scanned surface within this angle (cosine of 3°) of a facet's first
/// triangle join it: a scan's flat faces carry about a millimetre of noise, which would split
/// one face of a box into dozens of slightly tilted facets, none with the real face's margin.
pub const SCAN_COPLANAR_COS: f64 = 0.998_63;

/// Stable poses of `mesh` (object frame) with centre of mass `com`, most probable first.
/// The frame origin need not be the COM; heights are of the frame origin. Returns an empty
/// list for degenerate (flat) meshes.
pub fn stable_poses(mesh: &Mesh, com: &Point) -> Vec<StablePose> {
    stable_poses_within(mesh, com, COPLANAR_COS)
}

/// [`stable_poses`] with hull triangles merged into one facet when their normals' cosine to
/// the facet's first triangle exceeds `coplanar_cos` ([`SCAN_COPLANAR_COS`] for scans). A
/// facet's normal is the area-weighted mean of its triangles'; its resting height is the hull's
/// support function along it, `h(n) = max_v n·v`, exact for planar facets.
pub fn stable_poses_within(mesh: &Mesh, com: &Point, coplanar_cos: f64) -> Vec<StablePose> {
    let pts: Vec<_> = mesh.vertices.iter().map(to_glam).collect();
    let Ok((hv, ht)) = parry3d::transformation::try_convex_hull(&pts) else {
        return Vec::new();
    };
    if ht.len() < 4 {
        return Vec::new();
    }
    let c = com.coords.cast::<f64>();
    let v: Vec<Vector3<f64>> = hv.iter().map(|p| Vector3::new(p.x as f64, p.y as f64, p.z as f64)).collect();
    let facets = merge_facets(&v, &ht, &c, coplanar_cos);
    if facets.is_empty() {
        return Vec::new();
    }

    // Stability test and toppling successor of each facet.
    let mut successor: Vec<Option<usize>> = vec![None; facets.len()];
    let mut margins = vec![0.0f64; facets.len()];
    for (i, f) in facets.iter().enumerate() {
        let dist = f.normal.dot(&(c - f.origin));
        let p = c - f.normal * dist;
        let mut min_inside = f64::INFINITY;
        let mut best_out: Option<(f64, usize)> = None;
        for (a, b, nb) in &f.boundary {
            let e = b - a;
            let len = e.norm().max(1e-12);
            // Signed distance of p from the edge line, positive inside the facet.
            let sd = f.normal.dot(&e.cross(&(p - a))) / len;
            min_inside = min_inside.min(sd);
            if sd < STABLE_EPS {
                let d = point_segment_distance(&p, a, b);
                if best_out.is_none_or(|(bd, _)| d < bd) {
                    best_out = Some((d, *nb));
                }
            }
        }
        margins[i] = min_inside;
        successor[i] = if min_inside >= STABLE_EPS { None } else { best_out.map(|(_, nb)| nb) };
    }

    // Flow each facet's probability to the stable facet it ends on.
    let mut prob = vec![0.0f64; facets.len()];
    let total: f64 = facets.iter().map(|f| f.solid_angle).sum();
    for (i, f) in facets.iter().enumerate() {
        let mut cur = i;
        let mut steps = 0;
        while let Some(next) = successor[cur] {
            cur = next;
            steps += 1;
            if steps > facets.len() {
                // A toppling cycle (only from numerical ties): settle on the facet of the
                // cycle nearest the COM, which is the lowest resting height.
                cur = lowest_in_cycle(&facets, &successor, cur, &c);
                break;
            }
        }
        prob[cur] += f.solid_angle / total;
    }

    let mut out = Vec::new();
    for (i, f) in facets.iter().enumerate() {
        if prob[i] <= 0.0 {
            continue;
        }
        let n = Vec3::new(f.normal.x as f32, f.normal.y as f32, f.normal.z as f32);
        let rotation = rotation_to_down(&n);
        // Height of the frame origin: the plane is at distance n·(origin_pt) from the origin
        // along n, so after putting n down the origin sits that far above the plane.
        let height = v.iter().map(|p| f.normal.dot(p)).fold(f64::NEG_INFINITY, f64::max) as f32;
        out.push(StablePose { rotation, height, probability: prob[i] as f32, normal: n, margin: margins[i].max(0.0) as f32 });
    }
    out.sort_by(|a, b| b.probability.total_cmp(&a.probability));
    out
}

/// The rotation taking unit vector `n` to -z (a half turn about x when `n` is +z).
pub fn rotation_to_down(n: &Vec3) -> Rotation3<f32> {
    let down = -Vec3::z();
    Rotation3::rotation_between(n, &down)
        .unwrap_or_else(|| Rotation3::from_axis_angle(&Vec3::x_axis(), std::f32::consts::PI))
}

fn lowest_in_cycle(facets: &[Facet], successor: &[Option<usize>], start: usize, c: &Vector3<f64>) -> usize {
    let mut best = start;
    let mut cur = start;
    for _ in 0..facets.len() {
        let d = |k: usize| facets[k].normal.dot(&(facets[k].origin - c));
        if d(cur) < d(best) {
            best = cur;
        }
        match successor[cur] {
            Some(n) if n != start => cur = n,
            _ => break,
        }
    }
    best
}

fn point_segment_distance(p: &Vector3<f64>, a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    let e = b - a;
    let t = ((p - a).dot(&e) / e.norm_squared().max(1e-24)).clamp(0.0, 1.0);
    (p - (a + e * t)).norm()
}

/// Groups coplanar, edge-adjacent hull triangles into facets with boundary edges and solid angles.
fn merge_facets(v: &[Vector3<f64>], tris: &[[u32; 3]], c: &Vector3<f64>, coplanar_cos: f64) -> Vec<Facet> {
    let normals: Vec<Vector3<f64>> = tris
        .iter()
        .map(|t| {
            let (a, b, cc) = (v[t[0] as usize], v[t[1] as usize], v[t[2] as usize]);
            (b - a).cross(&(cc - a)).try_normalize(1e-18).unwrap_or(Vector3::z())
        })
        .collect();
    let mut edge_owner: HashMap<(u32, u32), usize> = HashMap::new();
    for (i, t) in tris.iter().enumerate() {
        for k in 0..3 {
            edge_owner.insert((t[k], t[(k + 1) % 3]), i);
        }
    }
    // Flood fill from each unassigned triangle, comparing with the seed's normal.
    let mut group = vec![usize::MAX; tris.len()];
    let mut ngroups = 0;
    for seed in 0..tris.len() {
        if group[seed] != usize::MAX {
            continue;
        }
        group[seed] = ngroups;
        // Compared with the region's running mean normal, so that a noisy flat face joins
        // whole whichever of its triangles seeds it.
        let area_normal = |t: usize| {
            let (a, b, cc) = (v[tris[t][0] as usize], v[tris[t][1] as usize], v[tris[t][2] as usize]);
            (b - a).cross(&(cc - a))
        };
        let mut sum = area_normal(seed);
        let mut stack = vec![seed];
        while let Some(t) = stack.pop() {
            let tri = tris[t];
            for k in 0..3 {
                if let Some(&nb) = edge_owner.get(&(tri[(k + 1) % 3], tri[k])) {
                    let mean = sum.try_normalize(1e-24).unwrap_or(normals[seed]);
                    if group[nb] == usize::MAX && normals[nb].dot(&mean) > coplanar_cos {
                        group[nb] = ngroups;
                        sum += area_normal(nb);
                        stack.push(nb);
                    }
                }
            }
        }
        ngroups += 1;
    }
    let mut facets: Vec<Facet> = (0..ngroups)
        .map(|_| Facet { normal: Vector3::zeros(), origin: Vector3::zeros(), boundary: Vec::new(), solid_angle: 0.0 })
        .collect();
    for (i, t) in tris.iter().enumerate() {
        let g = group[i];
        let (a, b, cc) = (v[t[0] as usize], v[t[1] as usize], v[t[2] as usize]);
        let area2 = (b - a).cross(&(cc - a));
        facets[g].normal += area2;
        facets[g].origin = a;
        facets[g].solid_angle += solid_angle(&(a - c), &(b - c), &(cc - c));
        for k in 0..3 {
            let (ia, ib) = (t[k], t[(k + 1) % 3]);
            if let Some(&nb) = edge_owner.get(&(ib, ia)) {
                if group[nb] != g {
                    facets[g].boundary.push((v[ia as usize], v[ib as usize], group[nb]));
                }
            }
        }
    }
    for f in &mut facets {
        f.normal = f.normal.try_normalize(1e-24).unwrap_or(Vector3::z());
    }
    facets
}

/// Signed solid angle of triangle `a, b, c` seen from the origin (Van Oosterom & Strackee).
fn solid_angle(a: &Vector3<f64>, b: &Vector3<f64>, c: &Vector3<f64>) -> f64 {
    let (la, lb, lc) = (a.norm(), b.norm(), c.norm());
    let num = a.dot(&b.cross(c));
    let den = la * lb * lc + a.dot(b) * lc + a.dot(c) * lb + b.dot(c) * la;
    2.0 * num.atan2(den)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::catalog::mesh::{cuboid, loft, ring};

    #[test]
    fn cube_has_six_equal_poses() {
        let m = cuboid(0.1, 0.1, 0.1);
        let poses = stable_poses(&m, &m.center_of_mass());
        assert_eq!(poses.len(), 6);
        for p in &poses {
            assert!((p.probability - 1.0 / 6.0).abs() < 1e-4);
            assert!((p.height - 0.05).abs() < 1e-6);
            assert!((p.rotation * p.normal + Vec3::z()).norm() < 1e-5);
        }
    }

    #[test]
    fn box_prefers_its_large_faces() {
        let m = cuboid(0.2, 0.1, 0.02);
        let poses = stable_poses(&m, &m.center_of_mass());
        assert_eq!(poses.len(), 6);
        let sum: f32 = poses.iter().map(|p| p.probability).sum();
        assert!((sum - 1.0).abs() < 1e-5);
        // The two large faces come first and each take far more than the small ones.
        assert!(poses[0].normal.z.abs() > 0.99 && poses[1].normal.z.abs() > 0.99);
        assert!(poses[0].probability > 0.3);
    }

    #[test]
    fn cylinder_caps_match_solid_angle() {
        let (r, h) = (0.05f32, 0.1f32);
        let (m, _) = loft(&[ring(0.0, 0.0), ring(0.0, r), ring(h, r), ring(h, 0.0)], 64);
        let poses = stable_poses(&m, &m.center_of_mass());
        let sum: f32 = poses.iter().map(|p| p.probability).sum();
        assert!((sum - 1.0).abs() < 1e-5);
        // A disc of radius r seen from distance h/2 subtends 2π(1 - cos α), α = atan(2r/h).
        let alpha = (2.0 * r / h).atan();
        let cap = (1.0 - alpha.cos()) / 2.0;
        let caps: Vec<_> = poses.iter().filter(|p| p.normal.z.abs() > 0.99).collect();
        assert_eq!(caps.len(), 2);
        for p in caps {
            assert!((p.probability - cap).abs() < 0.01, "{} vs {}", p.probability, cap);
        }
        assert_eq!(poses.len(), 66);
    }

    #[test]
    fn unstable_facets_pass_their_probability_on() {
        // A lopsided tetrahedron: some faces cannot hold the COM above them.
        let m = Mesh {
            vertices: vec![
                Point::new(0.0, 0.0, 0.0),
                Point::new(1.0, 0.0, 0.0),
                Point::new(0.0, 0.2, 0.0),
                Point::new(1.5, 0.1, 0.15),
            ],
            triangles: vec![[0, 2, 1], [0, 1, 3], [1, 2, 3], [2, 0, 3]],
        };
        assert!(m.volume() > 0.0 && m.is_closed());
        let poses = stable_poses(&m, &m.center_of_mass());
        assert!(poses.len() < 4, "{}", poses.len());
        let sum: f32 = poses.iter().map(|p| p.probability).sum();
        assert!((sum - 1.0).abs() < 1e-5);
        assert!(poses.iter().all(|p| p.margin > 0.0));
    }

    /// Agreement with trimesh's `compute_stable_poses` (fixture made by
    /// scripts/trimesh_stable_poses.py): per resting normal, probabilities within 0.05.
    #[test]
    fn matches_trimesh_fixture() {
        #[derive(serde::Deserialize)]
        struct Pose {
            normal: [f32; 3],
            probability: f32,
        }
        #[derive(serde::Deserialize)]
        struct FixtureShape {
            name: String,
            vertices: Vec<[f32; 3]>,
            triangles: Vec<[u32; 3]>,
            poses: Vec<Pose>,
        }
        #[derive(serde::Deserialize)]
        struct Fixture {
            shapes: Vec<FixtureShape>,
        }
        const TOLERANCE: f32 = 0.05;
        let fx: Fixture = serde_json::from_str(include_str!("../../tests/fixtures/trimesh_stable_poses.json")).unwrap();
        assert_eq!(fx.shapes.len(), 3);
        for s in &fx.shapes {
            let mesh = Mesh { vertices: s.vertices.iter().map(|v| Point::from(*v)).collect(), triangles: s.triangles.clone() };
            let ours = stable_poses(&mesh, &mesh.center_of_mass());
            let prob_of = |n: &Vec3, poses: &mut dyn Iterator<Item = (Vec3, f32)>| -> f32 {
                poses.filter(|(m, _)| m.dot(n) > 0.999).map(|(_, p)| p).sum()
            };
            for p in &s.poses {
                let n = Vec3::from(p.normal);
                let mine = prob_of(&n, &mut ours.iter().map(|q| (q.normal, q.probability)));
                assert!((mine - p.probability).abs() < TOLERANCE, "{}: normal {:?} trimesh {} ours {}", s.name, p.normal, p.probability, mine);
            }
            for q in &ours {
                let theirs = prob_of(&q.normal, &mut s.poses.iter().map(|p| (Vec3::from(p.normal), p.probability)));
                assert!((theirs - q.probability).abs() < TOLERANCE, "{}: normal {:?} ours {} trimesh {}", s.name, q.normal, q.probability, theirs);
            }
        }
        // The fixture's mustard bottle is the catalog's.
        let fm = fx.shapes.iter().find(|s| s.name == "mustard_bottle").unwrap();
        let cat = crate::sim::lookup("mustard_bottle").unwrap();
        assert_eq!(fm.vertices.len(), cat.mesh.vertices.len());
        for (a, b) in fm.vertices.iter().zip(&cat.mesh.vertices) {
            assert!((Point::from(*a) - b).norm() < 1e-5);
        }
    }
}
