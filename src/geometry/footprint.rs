//! The yaw of an object's footprint: the directions of its side faces about world z.
//!
//! An object resting on a shelf stands on one of its faces, so a box's side faces are vertical
//! and their normals horizontal, at `ψ + k·π/2`. Turning the object's cloud by `−ψ` lines those
//! faces up with x and y; the pose network reads objects in that frame
//! ([`crate::model::InputFeatures::footprint_frames`]), where turning a box onto another face is
//! a quarter turn about x or y rather than a rotation that depends on the yaw the box happened
//! to be observed at.
//!
//! [`footprint_yaw`] estimates `ψ` from the normals of the seen points: each point's normal is
//! the least-variance direction of its [`FOOTPRINT_NORMAL_NEIGHBOURS`] nearest neighbours; the
//! nearly horizontal ones (weight `w = 1 − n_z² ≥` [`FOOTPRINT_VERTICAL_WEIGHT`]), at angles
//! `φ_i`, vote with the four-fold circular mean `ψ = ¼·atan2(Σ w_i sin 4φ_i, Σ w_i cos 4φ_i)`,
//! which treats the four side directions of a box alike. A camera sees one or two side faces
//! and the top, and the top's normals are vertical, so they do not vote. Without enough votes
//! (fewer than [`FOOTPRINT_MIN_VOTES`], or a resultant under [`FOOTPRINT_MIN_AGREEMENT`] of the
//! total weight, as for a ball) it falls back to the minimum-area rectangle around the points'
//! xy projection. Finally the frame is turned so that its x side lies along the longer side of
//! the rectangle at `ψ`, in `(−π/2, π/2]`.
//!
//! The minimum-area rectangle alone is worse on partial views: on the turned boxes of 500
//! validation scenes it leaves 57% of target up directions within 2° of a frame axis, the
//! normals 92% (docs/results.md).
//! The rectangle at angle `θ` has sides along `u = (cos θ, sin θ)` and `v = (−sin θ, cos θ)`;
//! its area is `A(θ) = (max u·p − min u·p)(max v·p − min v·p)`, minimised on a grid of
//! [`FOOTPRINT_COARSE_STEPS`] angles over `[0, π/2)` and then on a finer grid of ±one coarse
//! step around the best.

/// Angles of the coarse search over `[0, π/2)` (a 1° grid).
pub const FOOTPRINT_COARSE_STEPS: usize = 90;
/// Angles of the fine search over ±one coarse step around the coarse minimum (0.05° apart).
pub const FOOTPRINT_FINE_STEPS: usize = 40;
/// Neighbours (the point included) whose spread gives a point's normal.
pub const FOOTPRINT_NORMAL_NEIGHBOURS: usize = 10;
/// Least horizontal weight `1 − n_z²` of a normal that votes (within about 27° of horizontal).
pub const FOOTPRINT_VERTICAL_WEIGHT: f32 = 0.8;
/// Fewest voting normals for the normal estimate.
pub const FOOTPRINT_MIN_VOTES: usize = 8;
/// Normals further than this from the first vote's side directions are left out of the second.
pub const FOOTPRINT_REFINE_RAD: f32 = 0.2618; // 15°
/// Least resultant of the four-fold votes, as a fraction of their total weight.
pub const FOOTPRINT_MIN_AGREEMENT: f32 = 0.2;

/// Sides `(along u, along v)` of the rectangle at angle `theta` around the xy points.
fn rectangle_sides(xy: &[[f32; 2]], theta: f32) -> (f32, f32) {
    let (s, c) = theta.sin_cos();
    let (mut u_lo, mut u_hi, mut v_lo, mut v_hi) = (f32::INFINITY, f32::NEG_INFINITY, f32::INFINITY, f32::NEG_INFINITY);
    for p in xy {
        let u = c * p[0] + s * p[1];
        let v = -s * p[0] + c * p[1];
        u_lo = u_lo.min(u);
        u_hi = u_hi.max(u);
        v_lo = v_lo.min(v);
        v_hi = v_hi.max(v);
    }
    (u_hi - u_lo, v_hi - v_lo)
}

/// Angle in `[from, from + span)` on an `n`-point grid with the smallest rectangle area (the
/// first one on ties).
fn smallest_area_angle(xy: &[[f32; 2]], from: f32, span: f32, n: usize) -> f32 {
    let mut best = (f32::INFINITY, from);
    for i in 0..n {
        let theta = from + span * i as f32 / n as f32;
        let (a, b) = rectangle_sides(xy, theta);
        if a * b < best.0 {
            best = (a * b, theta);
        }
    }
    best.1
}

/// Normal of `points[i]`: the least-variance direction of its nearest neighbours
/// ([`super::pointcloud::nearest_indices`]; unit, its sign arbitrary).
fn normal_at(points: &[[f32; 3]], i: usize) -> nalgebra::Vector3<f32> {
    let near = super::pointcloud::nearest_indices(points, &points[i], FOOTPRINT_NORMAL_NEIGHBOURS.min(points.len()));
    let k = near.len() as f32;
    let mean = near.iter().fold(nalgebra::Vector3::zeros(), |a, &j| a + nalgebra::Vector3::from(points[j])) / k;
    let cov = near.iter().fold(nalgebra::Matrix3::zeros(), |a, &j| {
        let d = nalgebra::Vector3::from(points[j]) - mean;
        a + d * d.transpose()
    });
    let eig = nalgebra::SymmetricEigen::new(cov);
    let least = (0..3).min_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b])).unwrap_or(2);
    eig.eigenvectors.column(least).into_owned()
}

/// `ψ` from the four-fold vote of the horizontal normals, or `None` without enough agreement.
/// A second vote keeps only the normals within [`FOOTPRINT_REFINE_RAD`] of the first one's
/// side directions, so normals across an edge (at 45° to both faces) do not pull it.
fn normal_vote_yaw(points: &[[f32; 3]]) -> Option<f32> {
    let mut votes: Vec<(f32, f32)> = Vec::new(); // (4φ, w)
    for i in 0..points.len() {
        let n = normal_at(points, i);
        let w = 1.0 - n.z * n.z;
        if w >= FOOTPRINT_VERTICAL_WEIGHT {
            votes.push((4.0 * n.y.atan2(n.x), w));
        }
    }
    let vote = |keep: &dyn Fn(f32) -> bool| -> Option<f32> {
        let (mut c4, mut s4, mut total, mut count) = (0.0f32, 0.0f32, 0.0f32, 0usize);
        for &(a, w) in votes.iter().filter(|v| keep(v.0)) {
            c4 += w * a.cos();
            s4 += w * a.sin();
            total += w;
            count += 1;
        }
        (count >= FOOTPRINT_MIN_VOTES && c4.hypot(s4) >= FOOTPRINT_MIN_AGREEMENT * total).then(|| s4.atan2(c4))
    };
    let first = vote(&|_| true)?;
    let near = |a: f32| (a - first).sin().atan2((a - first).cos()).abs() <= 4.0 * FOOTPRINT_REFINE_RAD;
    Some(vote(&near).unwrap_or(first) / 4.0)
}

/// Yaw `ψ ∈ (−π/2, π/2]` (radians, about world z) of the footprint of `points` (an object's
/// centred or world cloud, a few hundred points): the direction of its side faces' normals,
/// else of the minimum-area rectangle around the xy projection, with the frame's x side
/// (`(cos ψ, sin ψ)`) along the longer side. 0 for fewer than two points or non-finite input.
pub fn footprint_yaw(points: &[[f32; 3]]) -> f32 {
    if points.len() < 2 || points.iter().any(|p| !p.iter().all(|v| v.is_finite())) {
        return 0.0;
    }
    let xy: Vec<[f32; 2]> = points.iter().map(|p| [p[0], p[1]]).collect();
    let quarter = std::f32::consts::FRAC_PI_2;
    let mut theta = match normal_vote_yaw(points) {
        Some(psi) => psi,
        None => {
            let step = quarter / FOOTPRINT_COARSE_STEPS as f32;
            let coarse = smallest_area_angle(&xy, 0.0, quarter, FOOTPRINT_COARSE_STEPS);
            smallest_area_angle(&xy, coarse - step, 2.0 * step, FOOTPRINT_FINE_STEPS)
        }
    };
    let (along_u, along_v) = rectangle_sides(&xy, theta);
    if along_u < along_v {
        theta += quarter;
    }
    // Into (−π/2, π/2]: a rectangle is the same turned by π.
    let pi = std::f32::consts::PI;
    while theta > quarter {
        theta -= pi;
    }
    while theta <= -quarter {
        theta += pi;
    }
    theta
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Points on the side faces of an `a × b × h` box (x side `a`) turned by `yaw`; `faces`
    /// picks which of the four sides are seen (a camera sees one or two).
    fn box_sides(a: f32, b: f32, h: f32, yaw: f32, faces: &[usize]) -> Vec<[f32; 3]> {
        let corners = [(-a / 2.0, -b / 2.0), (a / 2.0, -b / 2.0), (a / 2.0, b / 2.0), (-a / 2.0, b / 2.0)];
        let (s, c) = yaw.sin_cos();
        let mut out = Vec::new();
        for &f in faces {
            let (p, q) = (corners[f], corners[(f + 1) % 4]);
            for i in 0..=20 {
                let t = i as f32 / 20.0;
                let (x, y) = (p.0 + t * (q.0 - p.0), p.1 + t * (q.1 - p.1));
                for j in 0..=8 {
                    // A little unevenness, as a depth camera gives.
                    let z = h * j as f32 / 8.0 + 0.0005 * ((i * 7 + j * 3) as f32).sin();
                    out.push([c * x - s * y + 0.3, s * x + c * y - 0.1, z]);
                }
            }
        }
        out
    }

    fn angle_gap(a: f32, b: f32) -> f32 {
        let d = (a - b).rem_euclid(std::f32::consts::PI);
        d.min(std::f32::consts::PI - d)
    }

    #[test]
    fn a_whole_footprint_gives_the_boxs_yaw_along_its_longer_side() {
        for yaw_deg in [0.0f32, 17.0, 44.0, 63.5, -30.0, 89.0] {
            let yaw = yaw_deg.to_radians();
            // The longer side (0.2 m) along the box's x.
            let got = footprint_yaw(&box_sides(0.2, 0.08, 0.1, yaw, &[0, 1, 2, 3]));
            assert!(angle_gap(got, yaw) < 0.1f32.to_radians(), "yaw {yaw_deg}°: got {}°", got.to_degrees());
            assert!(got > -std::f32::consts::FRAC_PI_2 && got <= std::f32::consts::FRAC_PI_2);
            // The longer side along the box's y: the frame turns a quarter.
            let got = footprint_yaw(&box_sides(0.08, 0.2, 0.1, yaw, &[0, 1, 2, 3]));
            assert!(angle_gap(got, yaw + std::f32::consts::FRAC_PI_2) < 0.1f32.to_radians(), "yaw {yaw_deg}° (long y): got {}°", got.to_degrees());
        }
    }

    #[test]
    fn one_or_two_seen_faces_give_the_same_yaw() {
        let yaw = 23.0f32.to_radians();
        // Two faces meeting at a corner (an L), and the long face alone (a segment).
        let l_shape = footprint_yaw(&box_sides(0.2, 0.08, 0.1, yaw, &[0, 1]));
        // Normals near the shared edge lean towards both faces: half a degree.
        assert!(angle_gap(l_shape, yaw) < 0.5f32.to_radians(), "L: {}°", l_shape.to_degrees());
        let segment = footprint_yaw(&box_sides(0.2, 0.08, 0.1, yaw, &[0]));
        assert!(angle_gap(segment, yaw) < 0.5f32.to_radians(), "segment: {}°", segment.to_degrees());
    }

    #[test]
    fn a_cloud_without_side_faces_falls_back_to_the_smallest_rectangle() {
        // Only a flat top is seen (all normals vertical): the rectangle around it decides.
        let yaw = 31.0f32.to_radians();
        let (s, c) = yaw.sin_cos();
        let top: Vec<[f32; 3]> = (0..=20).flat_map(|i| (0..=8).map(move |j| (i as f32 * 0.01 - 0.1, j as f32 * 0.01 - 0.04))).map(|(x, y)| [c * x - s * y, s * x + c * y, 0.1]).collect();
        let got = footprint_yaw(&top);
        assert!(angle_gap(got, yaw) < 0.1f32.to_radians(), "top only: {}°", got.to_degrees());
    }

    #[test]
    fn too_few_or_non_finite_points_give_zero() {
        assert_eq!(footprint_yaw(&[]), 0.0);
        assert_eq!(footprint_yaw(&[[0.1, 0.2, 0.3]]), 0.0);
        assert_eq!(footprint_yaw(&[[0.0, 0.0, 0.0], [1.0, f32::NAN, 0.0], [0.5, 0.5, 0.0]]), 0.0);
    }
}
