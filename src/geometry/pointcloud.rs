//! Deterministic point-cloud sampling used to give every network input a fixed size:
//! farthest-point sampling (FPS), seeded random subsets and k-nearest neighbours.

use rand::Rng;

/// Squared Euclidean distance between two points.
fn dist2(a: &[f32; 3], b: &[f32; 3]) -> f32 {
    let (dx, dy, dz) = (a[0] - b[0], a[1] - b[1], a[2] - b[2]);
    dx * dx + dy * dy + dz * dz
}

/// Relative tolerance within which a symmetric shape's distances are a tie
/// ([`first_near_max`], [`farthest_point_indices_of_shape`]): a box's vertices are
/// equidistant up to rounding, and which one rounding favours depends on the frame.
pub const SHAPE_TIE_REL: f32 = 1e-4;

/// The first index whose value is within `rel` (relative) of the maximum, and the maximum.
/// With `rel = 0` this is the first index of the maximum.
pub fn first_near_max(values: &[f32], rel: f32) -> (usize, f32) {
    let max = values.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let i = values.iter().position(|&v| v >= max - max.abs() * rel).unwrap_or(0);
    (i, max)
}

/// [`farthest_point_indices`] for the vertices of a shape, where distances tie by symmetry:
/// near-ties ([`SHAPE_TIE_REL`]) go to the earliest vertex.
pub fn farthest_point_indices_of_shape(points: &[[f32; 3]], count: usize) -> Vec<usize> {
    farthest_point_indices_within(points, count, SHAPE_TIE_REL)
}

/// Indices of `count` points chosen by farthest-point sampling, starting at index 0.
///
/// FPS greedily picks the point whose distance to the already chosen set,
/// `d(p) = min_j |p - c_j|`, is largest (the first of equal ones). When the cloud has fewer than `count` points,
/// every index is taken and the list is filled by cycling through them again.
/// Returns an empty list for an empty cloud.
pub fn farthest_point_indices(points: &[[f32; 3]], count: usize) -> Vec<usize> {
    farthest_point_indices_within(points, count, 0.0)
}

fn farthest_point_indices_within(points: &[[f32; 3]], count: usize, rel: f32) -> Vec<usize> {
    let n = points.len();
    if n == 0 || count == 0 {
        return Vec::new();
    }
    if n <= count {
        return (0..count).map(|i| i % n).collect();
    }
    let mut chosen = Vec::with_capacity(count);
    let mut nearest = vec![f32::INFINITY; n];
    let mut current = 0usize;
    for _ in 0..count {
        chosen.push(current);
        let c = points[current];
        for (i, p) in points.iter().enumerate() {
            nearest[i] = nearest[i].min(dist2(p, &c));
        }
        current = first_near_max(&nearest, rel).0;
    }
    chosen
}

/// Indices of a uniformly random subset of `count` points (all indices when there are fewer).
pub fn random_subset_indices<R: Rng>(len: usize, count: usize, rng: &mut R) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..len).collect();
    if len <= count {
        return idx;
    }
    // Partial Fisher-Yates shuffle: the first `count` entries are a uniform sample.
    for i in 0..count {
        let j = rng.random_range(i..len);
        idx.swap(i, j);
    }
    idx.truncate(count);
    idx
}

/// Indices of the `k` points nearest to `centre` (cycled when the cloud has fewer than `k`).
pub fn nearest_indices(points: &[[f32; 3]], centre: &[f32; 3], k: usize) -> Vec<usize> {
    let n = points.len();
    if n == 0 || k == 0 {
        return Vec::new();
    }
    let mut order: Vec<(f32, usize)> = points.iter().enumerate().map(|(i, p)| (dist2(p, centre), i)).collect();
    let take = k.min(n);
    if take < n {
        order.select_nth_unstable_by(take - 1, |a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        order.truncate(take);
    }
    order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    (0..k).map(|i| order[i % take].1).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn fps_spreads_points_and_handles_small_clouds() {
        // Two clusters far apart: FPS with 2 picks must take one from each.
        let mut pts = vec![[0.0, 0.0, 0.0]; 10];
        pts.extend(vec![[5.0, 0.0, 0.0]; 10]);
        pts[3] = [0.01, 0.0, 0.0];
        let idx = farthest_point_indices(&pts, 2);
        assert_eq!(idx.len(), 2);
        assert!(pts[idx[0]][0] < 1.0 && pts[idx[1]][0] > 4.0);
        assert_eq!(farthest_point_indices(&pts[..3], 7), vec![0, 1, 2, 0, 1, 2, 0]);
        assert!(farthest_point_indices(&[], 4).is_empty());
    }

    #[test]
    fn knn_returns_the_closest_points() {
        let pts: Vec<[f32; 3]> = (0..20).map(|i| [i as f32, 0.0, 0.0]).collect();
        let idx = nearest_indices(&pts, &[10.2, 0.0, 0.0], 3);
        assert_eq!(idx, vec![10, 11, 9]);
        assert_eq!(nearest_indices(&pts[..2], &[0.0, 0.0, 0.0], 4), vec![0, 1, 0, 1]);
    }

    #[test]
    fn random_subset_is_deterministic_and_distinct() {
        let mut a = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut b = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let s = random_subset_indices(100, 10, &mut a);
        assert_eq!(s, random_subset_indices(100, 10, &mut b));
        let mut sorted = s.clone();
        sorted.sort();
        sorted.dedup();
        assert_eq!(sorted.len(), 10);
    }
}
