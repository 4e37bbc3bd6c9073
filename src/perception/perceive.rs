//! [`perceive`]: the shelf model and one collision proxy per object from a segmented cloud.
//!
//! Boards come from the environment cloud ([`EnvModel`]); boards seen only edge-on are
//! inferred from the objects standing with nothing seen under them, and their tops bounded by
//! the rays that pass over them and by the objects standing on them. Each object's proxy is
//! then completed ([`ObjectProxy::from_cloud`]) down to the board under it. Last, every board
//! is raised by [`PLACEMENT_CLEARANCE_M`], so what is placed is set down a little above its
//! estimated top.

use super::env::EnvModel;
use super::error::PerceptionError;
use super::proxy::{ObjectProxy, MAX_BOTTOM_EXTENSION_M};
use crate::geometry::Point;
use crate::scene::Scene;

/// What perception makes of a scene: the shelf and one proxy per object segment (scene order).
#[derive(Clone, Debug)]
pub struct PerceivedScene {
    /// The shelf model.
    pub env: EnvModel,
    /// One proxy per object segment, in scene order.
    pub objects: Vec<ObjectProxy>,
}

/// After the snap, an object must be within this (m) of its support.
pub const SUPPORT_TOL_M: f32 = 0.01;
/// Objects floating or sunk by less than this (m) are snapped onto their support.
pub const SNAP_RANGE_M: f32 = 0.03;
/// Height (m) above a board's estimated top at which moved objects are set down: once the
/// observed objects' proxies are built on the estimated tops, [`perceive`] raises
/// every board (its slab and collider) by this much, so the snap, the checks, both settles and
/// the network's board-gap features all see the raised top. A top seen from below or at a
/// grazing angle can be estimated up to 7 mm low (`tools/board_tops.rs`), and objects put on
/// such tops sank 5-6.5 mm into the true board, which a 2 mm clearance prevents
/// (docs/results.md). On the true board an object then drops at most a few mm, well inside
/// the judge's 1 cm.
pub const PLACEMENT_CLEARANCE_M: f32 = 0.002;
/// Lateral slack (m) when deciding whether an observed object already stands on a seen board
/// or object (otherwise a hidden board is inferred under it).
pub const INFER_BOARD_SLACK_M: f32 = 0.05;
/// An edge-only board's top is moved down to the ray bound ([`EnvModel::ray_top_bound`])
/// when that lies at most this far (m) below it: the estimate sits 0.75 ·
/// `EDGE_ROW_SPACING_M` above the edge's highest row, and depth noise put that row up to a
/// row spacing above the true top on 200 held-out scenes; plus 1 mm of slack.
pub const RAY_TOP_BELOW_EDGE_M: f32 = 1.75 * super::env::EDGE_ROW_SPACING_M + 0.001;
/// ... and up to it when it lies at most this far (m) above it (three pixel rows).
pub const RAY_TOP_ABOVE_EDGE_M: f32 = 3.0 * super::env::EDGE_ROW_SPACING_M;
/// An edge-only board's top is lowered to the lowest seen point of the objects standing on it
/// when that lies at most this far (m) below it. With the camera about level with such a
/// board, its rays reach those objects' bottoms almost horizontally, so depth noise barely
/// moves them in z: an object's lowest seen point is on the board's top or above it (the
/// board's front edge may hide a few mm when the camera is lower). The edge estimate can be
/// up to 10 mm high (`tools/board_tops.rs`), and an object moved off such a board would sink
/// that much into its new one.
pub const STANDING_TOP_BELOW_EDGE_M: f32 = 0.012;
/// A board seen from above by a camera at most this high (m) above its top gets its top from
/// the lowest seen point of the objects standing on it (up to [`STANDING_TOP_BELOW_EDGE_M`]
/// down or [`STANDING_TOP_ABOVE_M`] up), as an edge-only board seen from above does. At such
/// a grazing view the top's own points are few, and its estimate can be 6 mm low or 9 mm
/// high, while the objects' lowest seen points lie within −0.8 to +2.7 mm of the true top.
pub const GRAZING_VIEW_M: f32 = 0.12;
/// How far (m) the objects standing on a board whose bottoms the camera sees may raise its
/// top: an edge-only board's top was up to 17.3 mm low where its front edge was all the
/// camera saw of it (7000333, seen from 43 cm above).
pub const STANDING_TOP_ABOVE_M: f32 = 0.02;
/// A board seen from below is raised to the lowest top its fitted known objects allow, less
/// this (m). An object's seen top is at or below its true top (its top face is hidden from
/// below), so seen top − known height ([`known_bottom_bound`]) bounds its board's top from
/// below. That bound lies at most about 2 mm above the true top (p95 1 mm), while boards seen
/// from below can be estimated up to 6.9 mm low, so raising to the bound less 1 mm corrects
/// the low estimates without lifting a board much above its true top.
pub const KNOWN_TOP_SLACK_M: f32 = 0.001;
/// ... at most this far (m): a larger disagreement means the fit is wrong, not the board.
pub const KNOWN_TOP_MAX_RAISE_M: f32 = 0.012;
/// Probes this far (m) below an object's lowest seen points test whether its bottom is hidden.
pub const BOTTOM_PROBE_DROP_M: f32 = 0.02;
/// Lowest seen points: within this band (m) of the lowest.
pub const BOTTOM_PROBE_BAND_M: f32 = 0.01;
/// A probe is hidden by another object's point within this angle (rad) of its ray...
pub const BOTTOM_PROBE_ANGLE_RAD: f32 = 0.01;
/// ... that is at least this much (m) nearer the camera.
pub const BOTTOM_PROBE_GAP_M: f32 = 0.02;
/// Lowest seen points probed per object (evenly picked).
pub const BOTTOM_PROBES: usize = 40;
/// A segment's lowest point is the lowest with at least [`LOW_CLUSTER_POINTS`] of the
/// segment's points within this height (m) above it: a real sensor's mixed points at depth
/// edges and points bled from the board's front edge lie alone below an object's bottom.
pub const LOW_CLUSTER_M: f32 = 0.004;
/// Points (the lowest included) that make a segment's lowest point ([`LOW_CLUSTER_M`]).
pub const LOW_CLUSTER_POINTS: usize = 4;

/// The lowest height of `points` that [`LOW_CLUSTER_POINTS`] of them support within
/// [`LOW_CLUSTER_M`] (the plain minimum for fewer points); infinite for no finite point.
pub fn robust_low(points: &[Point]) -> f32 {
    let mut z: Vec<f32> = points.iter().map(|p| p.z).filter(|z| z.is_finite()).collect();
    z.sort_by(f32::total_cmp);
    if z.len() < LOW_CLUSTER_POINTS {
        return z.first().copied().unwrap_or(f32::INFINITY);
    }
    (0..=z.len() - LOW_CLUSTER_POINTS).find(|&i| z[i + LOW_CLUSTER_POINTS - 1] - z[i] <= LOW_CLUSTER_M).map(|i| z[i]).unwrap_or(z[0])
}

/// Whether object `k` of `objects` (lowest seen height `z_min`) has its bottom hidden behind
/// another object: for most of its lowest seen points, the camera ray to a point
/// [`BOTTOM_PROBE_DROP_M`] below passes through another object's points nearer the camera.
/// Such an object can reach far below what it shows (a bottle behind a can), so it is not
/// taken to stand on an unseen board at its lowest seen point.
fn bottom_hidden_by_object(objects: &[&crate::scene::Segment], k: usize, z_min: f32, cam: &Point) -> bool {
    let Some(seg) = objects.get(k) else { return false };
    let low: Vec<&Point> = seg.points.iter().filter(|p| p.coords.iter().all(|v| v.is_finite()) && p.z <= z_min + BOTTOM_PROBE_BAND_M).collect();
    if low.is_empty() {
        return false;
    }
    let step = low.len().div_ceil(BOTTOM_PROBES).max(1);
    let cos_max = BOTTOM_PROBE_ANGLE_RAD.cos();
    let probes: Vec<&Point> = low.iter().copied().step_by(step).collect();
    let hidden = probes
        .iter()
        .filter(|p| {
            let q = Point::new(p.x, p.y, p.z - BOTTOM_PROBE_DROP_M);
            let (u, rq) = ((q - cam).normalize(), (q - cam).norm());
            objects.iter().enumerate().any(|(j, o)| {
                j != k && o.points.iter().any(|r| {
                    let d = r - cam;
                    let n = d.norm();
                    n < rq - BOTTOM_PROBE_GAP_M && n > 0.0 && d.dot(&u) >= cos_max * n
                })
            })
        })
        .count();
    2 * hidden >= probes.len()
}

/// The height below which an object's bottom cannot lie, from its known shape: its highest
/// seen point less the height of its catalogue object at the fitted pose (None without a
/// trusted fit, [`ObjectProxy::known_pose`]).
pub fn known_bottom_bound(o: &ObjectProxy, points: &[Point]) -> Option<f32> {
    let pose = o.known_pose?;
    let prior = super::size_prior::for_label(&o.label)?;
    let (lo, hi) = prior.hull_at(&pose).iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), p| (lo.min(p.z), hi.max(p.z)));
    let seen_top = points.iter().map(|p| p.z).filter(|z| z.is_finite()).fold(f32::NEG_INFINITY, f32::max);
    (seen_top.is_finite() && hi > lo).then(|| seen_top - (hi - lo))
}

/// Builds the shelf model and the proxies of `scene`. Each proxy is extended down to the board
/// under it when its lowest points were hidden.
pub fn perceive(scene: &Scene) -> Result<PerceivedScene, PerceptionError> {
    let mut env = EnvModel::from_points_seen_from(&scene.env_points(), scene.camera.as_ref())?;
    let segments: Vec<&crate::scene::Segment> = scene.objects().collect();
    // Boards seen edge-on leave no horizontal layer; an object standing with nothing seen
    // under it (no board within the snap range, no other object below) marks one.
    let lows: Vec<(Point, f32)> = segments
        .iter()
        .map(|s| (s.centroid(), robust_low(&s.points)))
        .collect();
    // Objects seen standing on another object (its points right below their lowest).
    let stacked: Vec<bool> = lows
        .iter()
        .enumerate()
        .map(|(k, (c, z_min))| {
            segments.iter().enumerate().any(|(j, o)| {
                j != k && o.points.iter().any(|p| (p.x - c.x).abs() < INFER_BOARD_SLACK_M && (p.y - c.y).abs() < INFER_BOARD_SLACK_M && p.z < *z_min && p.z > z_min - SNAP_RANGE_M)
            })
        })
        .collect();
    // An observed object stands on the highest seen board below its lowest seen point
    // within MAX_BOTTOM_EXTENSION_M (its bottom may be hidden by the board's front edge or
    // by objects in front), at any depth when its bottom is hidden behind another object;
    // otherwise on an unseen board at its lowest point.
    let near_board = |env: &EnvModel, c: &Point, z_min: f32| {
        env.board_under(c.x, c.y, z_min, SNAP_RANGE_M, -INFER_BOARD_SLACK_M).filter(|&b| z_min - env.boards[b].top_z <= MAX_BOTTOM_EXTENSION_M)
    };
    // Whether the bottom is hidden behind another object only matters for an object not
    // stacked and with no board within reach, so the ray probes run only for those.
    let hidden_bottom: Vec<bool> = match &scene.camera {
        Some(cam) => lows
            .iter()
            .enumerate()
            .map(|(k, (c, z_min))| z_min.is_finite() && !stacked[k] && near_board(&env, c, *z_min).is_none() && bottom_hidden_by_object(&segments, k, *z_min, cam))
            .collect(),
        None => vec![false; lows.len()],
    };
    let support_of = |env: &EnvModel, k: usize, c: &Point, z_min: f32| {
        if hidden_bottom[k] {
            env.board_under(c.x, c.y, z_min, SNAP_RANGE_M, -INFER_BOARD_SLACK_M)
        } else {
            near_board(env, c, z_min)
        }
    };
    // The board an observed object stands on, for objects seen on no other object.
    let stands_on = |env: &EnvModel, k: usize| {
        let (c, z_min) = &lows[k];
        (z_min.is_finite() && !stacked[k]).then(|| support_of(env, k, c, *z_min)).flatten()
    };
    let mut hidden: Vec<f32> = Vec::new();
    for (k, (c, z_min)) in lows.iter().enumerate() {
        if !z_min.is_finite() || hidden_bottom[k] {
            continue;
        }
        let on_board = support_of(&env, k, c, *z_min).is_some();
        if !on_board && !stacked[k] && !hidden.iter().any(|h| (h - z_min).abs() <= SUPPORT_TOL_M) {
            hidden.push(*z_min);
        }
    }
    for h in hidden {
        env.add_inferred_board(h);
    }
    // A board seen edge-on has its top somewhere in its front edge's highest pixel row
    // (EDGE_ROW_SPACING_M); the rays that pass over it to the points behind (objects, back
    // wall) bound it from above, to about a pixel pitch when the camera is level with it.
    // On 200 held-out scenes this took such boards with tops more than 5 mm too low from
    // 13 of 124 to 0 (tools/board_tops.rs). A bound far below the edge's own rows (a
    // ray that passed beside the board) is ignored.
    if let Some(cam) = scene.camera.filter(|_| env.inferred.iter().any(|&b| b)) {
        let all: Vec<Point> = scene.segments.iter().flat_map(|s| s.points.iter().copied()).collect();
        for b in 0..env.boards.len() {
            if !env.inferred.get(b).copied().unwrap_or(false) {
                continue;
            }
            let top = env.boards[b].top_z;
            if let Some(bound) = env.ray_top_bound(b, &all, &cam) {
                if bound >= top - RAY_TOP_BELOW_EDGE_M && bound <= top + RAY_TOP_ABOVE_EDGE_M {
                    env.set_board_top(b, bound);
                }
            }
        }
    }
    // Objects standing on an edge-only board bound its top from above
    // (STANDING_TOP_BELOW_EDGE_M); seen from above, they give it (STANDING_TOP_ABOVE_M),
    // as they do for a board seen from just above (GRAZING_VIEW_M).
    for b in 0..env.boards.len() {
        let top = env.boards[b].top_z;
        let edge_only = env.inferred.get(b).copied().unwrap_or(false);
        let above = scene.camera.map(|c| c.z - top).filter(|h| *h > 0.0);
        let bottoms_seen = above.is_some_and(|h| edge_only || h <= GRAZING_VIEW_M);
        if !edge_only && !bottoms_seen {
            continue;
        }
        let lowest = (0..lows.len()).filter(|&k| stands_on(&env, k) == Some(b)).map(|k| lows[k].1).fold(f32::INFINITY, f32::min);
        let within = lowest >= top - STANDING_TOP_BELOW_EDGE_M && (lowest < top || (bottoms_seen && lowest <= top + STANDING_TOP_ABOVE_M));
        if within {
            env.set_board_top(b, lowest);
        }
    }
    let build_proxies = |env: &EnvModel| -> Result<Vec<ObjectProxy>, PerceptionError> {
        let interior = env.interior();
        segments
            .iter()
            .enumerate()
            .map(|(k, seg)| {
                let (c, z_min) = lows[k];
                let support_z = support_of(env, k, &c, z_min).map(|i| env.boards[i].top_z);
                ObjectProxy::from_cloud(seg.id, &seg.label, &seg.points, scene.camera.as_ref(), support_z, Some(&interior))
            })
            .collect()
    };
    let mut objects = build_proxies(&env)?;
    // A board seen from below is bounded from below by the fitted known objects standing
    // on it (KNOWN_TOP_SLACK_M); raised boards get their objects' proxies rebuilt.
    if let Some(cam) = &scene.camera {
        let mut bound = vec![f32::NEG_INFINITY; env.boards.len()];
        for (k, o) in objects.iter().enumerate() {
            if let Some((b, z)) = stands_on(&env, k).zip(known_bottom_bound(o, &segments[k].points)) {
                bound[b] = bound[b].max(z);
            }
        }
        let raised: Vec<(usize, f32)> = bound
            .iter()
            .enumerate()
            .map(|(b, z)| (b, env.boards[b].top_z, z - KNOWN_TOP_SLACK_M))
            .filter(|&(_, top, z)| cam.z < top && z > top && z <= top + KNOWN_TOP_MAX_RAISE_M)
            .map(|(b, _, z)| (b, z))
            .collect();
        if !raised.is_empty() {
            // Raising by a few mm keeps the boards' order, so the indices stay valid.
            for (b, bound) in raised {
                env.set_board_top(b, bound);
            }
            objects = build_proxies(&env)?;
        }
    }
    // The proxies stand on the estimated tops; what is placed is set down a little above.
    env.raise_boards(PLACEMENT_CLEARANCE_M);
    Ok(PerceivedScene { env, objects })
}
