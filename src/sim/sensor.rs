//! A depth sensor as real ones are: range-dependent noise, missing returns at grazing angles,
//! "flying" points at depth edges and segmentation that bleeds between neighbours.
//!
//! - Depth noise along the ray, `σ(d) = σ₁ · (d / 1 m)²` (stereo and structured-light error
//!   grows with the square of the range).
//! - A return is lost with probability `clamp((θ - θ₀) / (90° - θ₀), 0, 1)`, θ the angle between
//!   the ray and the surface normal, θ₀ = [`SensorNoise::grazing_start_deg`].
//! - At a depth edge (the neighbouring ray's depth differs by more than [`FLYING_EDGE_M`]) a
//!   return is, with probability [`SensorNoise::flying_rate`], replaced by a point between the
//!   two depths (the mixed pixels of time-of-flight and stereo sensors).
//! - Segmentation bleed: up to [`SensorNoise::bleed_share`] of a segment's point count is taken
//!   from the shelf points and the other objects' points within [`BLEED_RADIUS_M`] of it.

use super::camera::Observation;
use crate::geometry::Point;
use rand::Rng;
use rand_distr::{Distribution, Normal};

/// Neighbouring depths further apart than this (m) make a depth edge.
pub const FLYING_EDGE_M: f32 = 0.03;
/// Points this close (m) to a segment may bleed into it.
pub const BLEED_RADIUS_M: f32 = 0.012;

/// Parameters of the sensor model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensorNoise {
    /// Depth noise σ (m) at 1 m range.
    pub sigma_at_1m: f32,
    /// Incidence angle (degrees) beyond which returns start to go missing.
    pub grazing_start_deg: f32,
    /// Probability that a return at a depth edge is a mixed point.
    pub flying_rate: f32,
    /// Most points, as a share of a segment's own, that bleed into it from its neighbours.
    pub bleed_share: f32,
}

impl SensorNoise {
    /// A consumer depth camera (RealSense-class at about 1 m): σ 2 mm at 1 m, returns thinning
    /// beyond 70° incidence, a third of edge returns mixed, 3% segmentation bleed.
    pub fn depth_camera() -> SensorNoise {
        SensorNoise { sigma_at_1m: 0.002, grazing_start_deg: 70.0, flying_rate: 0.35, bleed_share: 0.03 }
    }

    /// The measured range along a ray that hit at `t` (m) with incidence cosine `cos_incidence`
    /// (|ray · normal|), or `None` when the return is lost.
    pub fn range<R: Rng + ?Sized>(&self, rng: &mut R, t: f32, cos_incidence: f32) -> Option<f32> {
        let theta = cos_incidence.clamp(0.0, 1.0).acos().to_degrees();
        let lost = ((theta - self.grazing_start_deg) / (90.0 - self.grazing_start_deg)).clamp(0.0, 1.0);
        if lost > 0.0 && rng.random_bool(lost as f64) {
            return None;
        }
        let sigma = self.sigma_at_1m * t * t;
        let n = Normal::new(0.0f32, sigma.max(1e-9)).map(|d| d.sample(rng)).unwrap_or(0.0);
        Some(t + n)
    }

    /// A mixed ("flying") range between a hit at `t` and its neighbour's at `t_next`, or `None`
    /// when the pair is no depth edge or this return is not mixed.
    pub fn flying<R: Rng + ?Sized>(&self, rng: &mut R, t: f32, t_next: Option<f32>) -> Option<f32> {
        let far = t_next.unwrap_or(t + 1.0);
        if (far - t).abs() <= FLYING_EDGE_M || !rng.random_bool(self.flying_rate as f64) {
            return None;
        }
        Some(t + (far - t).min(0.3) * rng.random_range(0.15..0.85))
    }

    /// Moves points of the shelf and of other objects lying within [`BLEED_RADIUS_M`] of a
    /// segment into it, at most `bleed_share` of its size per segment.
    pub fn bleed<R: Rng + ?Sized>(&self, rng: &mut R, obs: &mut Observation) {
        let grid = |p: &Point| ((p.x / BLEED_RADIUS_M).floor() as i64, (p.y / BLEED_RADIUS_M).floor() as i64, (p.z / BLEED_RADIUS_M).floor() as i64);
        for k in 0..obs.objects.len() {
            let quota = (obs.objects[k].len() as f32 * self.bleed_share * rng.random_range(0.3..1.0)).round() as usize;
            if quota == 0 {
                continue;
            }
            let cells: std::collections::HashSet<_> = obs.objects[k].iter().map(grid).collect();
            let near = |p: &Point| {
                let (x, y, z) = grid(p);
                (-1..=1).any(|dx| (-1..=1).any(|dy| (-1..=1).any(|dz| cells.contains(&(x + dx, y + dy, z + dz)))))
            };
            // Candidates: (source segment, index), source usize::MAX = the shelf.
            let mut candidates: Vec<(usize, usize)> = obs.env.iter().enumerate().filter(|(_, p)| near(p)).map(|(i, _)| (usize::MAX, i)).collect();
            for (j, other) in obs.objects.iter().enumerate() {
                if j != k {
                    candidates.extend(other.iter().enumerate().filter(|(_, p)| near(p)).map(|(i, _)| (j, i)));
                }
            }
            let take = rand::seq::index::sample(rng, candidates.len(), quota.min(candidates.len())).into_vec();
            let mut chosen: Vec<(usize, usize)> = take.into_iter().map(|i| candidates[i]).collect();
            // Remove from the sources back to front so indices stay valid.
            chosen.sort_by(|a, b| b.1.cmp(&a.1));
            for (src, i) in chosen {
                let p = if src == usize::MAX { obs.env.swap_remove(i) } else { obs.objects[src].swap_remove(i) };
                obs.objects[k].push(p);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn noise_grows_with_range_and_grazing_returns_go_missing() {
        let s = SensorNoise::depth_camera();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let spread = |rng: &mut rand_chacha::ChaCha8Rng, t: f32| {
            let e: Vec<f32> = (0..2000).map(|_| s.range(rng, t, 1.0).unwrap() - t).collect();
            (e.iter().map(|x| x * x).sum::<f32>() / e.len() as f32).sqrt()
        };
        let (near, far) = (spread(&mut rng, 1.0), spread(&mut rng, 2.0));
        assert!((near - 0.002).abs() < 0.0003, "σ at 1 m {near}");
        assert!((far / near - 4.0).abs() < 0.5, "σ grows with the square of range: {far} / {near}");
        let grazing = (0..1000).filter(|_| s.range(&mut rng, 1.0, 85f32.to_radians().cos()).is_none()).count();
        assert!(grazing > 600, "{grazing} of 1000 returns lost at 85°");
        assert!((0..1000).all(|_| s.range(&mut rng, 1.0, 0.9).is_some()), "no loss at 26°");
    }

    #[test]
    fn bleed_moves_nearby_points_only() {
        let s = SensorNoise { bleed_share: 0.1, ..SensorNoise::depth_camera() };
        let object: Vec<Point> = (0..100).map(|i| Point::new(0.0, i as f32 * 0.001, 0.0)).collect();
        let near = Point::new(0.005, 0.05, 0.0);
        let far = Point::new(0.5, 0.0, 0.0);
        let mut obs = Observation { env: vec![near; 20].into_iter().chain(std::iter::once(far)).collect(), objects: vec![object] };
        s.bleed(&mut rand_chacha::ChaCha8Rng::seed_from_u64(3), &mut obs);
        let moved = obs.objects[0].len() - 100;
        assert!((1..=10).contains(&moved), "{moved}");
        assert!(obs.env.contains(&far), "a far point stays with the shelf");
        assert_eq!(obs.env.len() + moved, 21);
    }
}
