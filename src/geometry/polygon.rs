//! Small 2-D convex-polygon toolkit (xy plane) for support polygons.
//!
//! Polygons are `Vec<[f32; 2]>` in counter-clockwise order. Support polygons are convex
//! (the xy hull of an object's contact vertices, clipped by the convex region it rests on),
//! so Sutherland-Hodgman clipping and the "minimum over edges" signed distance are exact.

/// A 2-D point or vector.
pub type P2 = [f32; 2];

/// Below this area (m²) a polygon is treated as degenerate (a point or a segment).
pub const DEGENERATE_AREA_M2: f32 = 1e-8;

fn cross(o: P2, a: P2, b: P2) -> f32 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

/// Convex hull of 2-D points (Andrew's monotone chain), counter-clockwise, no repeated
/// first vertex; collinear points are dropped. Non-finite points are ignored.
pub fn convex_hull(points: &[P2]) -> Vec<P2> {
    let mut pts: Vec<P2> = points.iter().copied().filter(|p| p[0].is_finite() && p[1].is_finite()).collect();
    pts.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let mut lower: Vec<P2> = Vec::with_capacity(pts.len());
    for &p in &pts {
        while lower.len() >= 2 && cross(lower[lower.len() - 2], lower[lower.len() - 1], p) <= 0.0 {
            lower.pop();
        }
        lower.push(p);
    }
    let mut upper: Vec<P2> = Vec::with_capacity(pts.len());
    for &p in pts.iter().rev() {
        while upper.len() >= 2 && cross(upper[upper.len() - 2], upper[upper.len() - 1], p) <= 0.0 {
            upper.pop();
        }
        upper.push(p);
    }
    lower.pop();
    upper.pop();
    lower.extend(upper);
    lower
}

/// Signed area (positive for counter-clockwise order), shoelace formula.
pub fn area(poly: &[P2]) -> f32 {
    if poly.len() < 3 {
        return 0.0;
    }
    let mut s = 0.0;
    for i in 0..poly.len() {
        let a = poly[i];
        let b = poly[(i + 1) % poly.len()];
        s += a[0] * b[1] - b[0] * a[1];
    }
    0.5 * s
}

/// Axis-aligned rectangle `[min, max]` as a counter-clockwise polygon.
pub fn rect(min: P2, max: P2) -> Vec<P2> {
    vec![min, [max[0], min[1]], max, [min[0], max[1]]]
}

/// Distance from `p` to segment `ab`.
fn seg_dist(p: P2, a: P2, b: P2) -> f32 {
    let ab = [b[0] - a[0], b[1] - a[1]];
    let ap = [p[0] - a[0], p[1] - a[1]];
    let l2 = ab[0] * ab[0] + ab[1] * ab[1];
    let t = if l2 > 0.0 { ((ap[0] * ab[0] + ap[1] * ab[1]) / l2).clamp(0.0, 1.0) } else { 0.0 };
    let d = [ap[0] - t * ab[0], ap[1] - t * ab[1]];
    (d[0] * d[0] + d[1] * d[1]).sqrt()
}

/// Signed distance of `p` to the boundary of a convex CCW polygon: positive inside (the
/// distance to the nearest edge), negative outside (minus the distance to the polygon).
/// A degenerate polygon (point, segment, empty) has no inside: the result is `-distance`
/// (`-inf` when empty).
pub fn signed_distance(poly: &[P2], p: P2) -> f32 {
    if poly.is_empty() {
        return f32::NEG_INFINITY;
    }
    let n = poly.len();
    let outside_dist = || {
        if n == 1 {
            let d = [p[0] - poly[0][0], p[1] - poly[0][1]];
            return (d[0] * d[0] + d[1] * d[1]).sqrt();
        }
        (0..n).map(|i| seg_dist(p, poly[i], poly[(i + 1) % n])).fold(f32::INFINITY, f32::min)
    };
    if n < 3 || area(poly).abs() < DEGENERATE_AREA_M2 {
        return -outside_dist();
    }
    // Inside a convex CCW polygon iff left of every edge; the inside distance is the
    // smallest edge-line distance.
    let mut min_line = f32::INFINITY;
    for i in 0..n {
        let a = poly[i];
        let b = poly[(i + 1) % n];
        let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        if len <= 0.0 {
            continue;
        }
        min_line = min_line.min(cross(a, b, p) / len);
    }
    if min_line >= 0.0 {
        min_line
    } else {
        -outside_dist()
    }
}

/// Intersection of convex polygon `subject` with convex CCW polygon `clip`
/// (Sutherland-Hodgman: clip successively by each edge's inner half-plane).
pub fn clip(subject: &[P2], clip: &[P2]) -> Vec<P2> {
    let mut out: Vec<P2> = subject.to_vec();
    let n = clip.len();
    if n < 3 {
        return Vec::new();
    }
    for i in 0..n {
        if out.is_empty() {
            break;
        }
        let a = clip[i];
        let b = clip[(i + 1) % n];
        let input = std::mem::take(&mut out);
        let m = input.len();
        for j in 0..m {
            let cur = input[j];
            let prev = input[(j + m - 1) % m];
            let dc = cross(a, b, cur);
            let dp = cross(a, b, prev);
            if dc >= 0.0 {
                if dp < 0.0 {
                    out.push(intersect(prev, cur, dp, dc));
                }
                out.push(cur);
            } else if dp >= 0.0 {
                out.push(intersect(prev, cur, dp, dc));
            }
        }
    }
    out
}

/// Point where segment `p→c` crosses the line with signed values `dp` at `p`, `dc` at `c`.
fn intersect(p: P2, c: P2, dp: f32, dc: f32) -> P2 {
    let denom = dp - dc;
    let t = if denom.abs() > 0.0 { dp / denom } else { 0.0 };
    [p[0] + t * (c[0] - p[0]), p[1] + t * (c[1] - p[1])]
}

/// Whether two point sets' xy footprints overlap: their convex hulls intersect with positive
/// area, or (for degenerate footprints) a vertex of one lies within `tol` of the other.
pub fn footprints_overlap(a: &[P2], b: &[P2], tol: f32) -> bool {
    if a.is_empty() || b.is_empty() {
        return false;
    }
    if a.len() >= 3 && b.len() >= 3 && area(&clip(a, b)).abs() > DEGENERATE_AREA_M2 {
        return true;
    }
    a.iter().any(|&p| signed_distance(b, p) >= -tol) || b.iter().any(|&p| signed_distance(a, p) >= -tol)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hull_area_and_distance() {
        let pts = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.5, 0.5], [0.2, 0.0]];
        let h = convex_hull(&pts);
        assert_eq!(h.len(), 4);
        assert!((area(&h) - 1.0).abs() < 1e-6);
        assert!((signed_distance(&h, [0.5, 0.5]) - 0.5).abs() < 1e-6);
        assert!((signed_distance(&h, [0.9, 0.5]) - 0.1).abs() < 1e-6);
        assert!((signed_distance(&h, [2.0, 0.5]) + 1.0).abs() < 1e-6);
        // degenerate: a segment has no inside
        assert!(signed_distance(&[[0.0, 0.0], [1.0, 0.0]], [0.5, 0.0]) <= 0.0);
    }

    #[test]
    fn clipping_two_squares() {
        let a = rect([0.0, 0.0], [1.0, 1.0]);
        let b = rect([0.5, 0.5], [2.0, 2.0]);
        let c = clip(&a, &b);
        assert!((area(&c) - 0.25).abs() < 1e-6);
        assert!(footprints_overlap(&a, &b, 0.0));
        let far = rect([3.0, 3.0], [4.0, 4.0]);
        assert!(clip(&a, &far).is_empty() || area(&clip(&a, &far)).abs() < 1e-9);
        assert!(!footprints_overlap(&a, &far, 0.01));
    }
}
