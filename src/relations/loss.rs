//! The differentiable face of the relations: per-candidate losses in burn tensors.
//!
//! Each object carries a constant set of `P` local points (its centred cloud, subsampled by
//! farthest-point sampling, [`resample_points`]). For normalised poses `x` `[B, N, 9]`:
//!
//! - world translation `t = c + h ⊙ x[..., 0:3]` (the pose normaliser map),
//! - rotation `R = [b1 b2 b3]` by Gram-Schmidt of `a1 = x[..., 3:6]`, `a2 = x[..., 6:9]`:
//!   `b1 = a1/|a1|`, `b2 = (a2 - (b1·a2) b1)/|..|`, `b3 = b1 × b2`,
//! - world points `q = R p + t` `[B, N, P, 3]`, then per-object min / max / mean over `P`.
//!
//! Every relation turns into violations `v` (metres, `v <= 0` when the predicate holds with
//! margin [`LOSS_MARGIN`]) mapped by the penalty
//! `φ(v) = exp(min(v⁺, V_CAP)/s) - 1 + (v⁺ - min(v⁺, V_CAP)) · exp(V_CAP/s)/s`
//! (`v⁺ = max(0, v)`, `s` = [`LOSS_SCALE`], `V_CAP` = [`LOSS_CAP`]): the seed form
//! `max(0, exp(gap) - 1)` with a linear tail so far-off noisy estimates do not explode.
//! The loss of a candidate is the sum over relations; 0 iff all hold with margin.

use super::{bind_goal, sorted_boards, BoundRelation, RelationError, FAR_GAP, NEXT_TO_GAP, REST_GAP, SIDE_FRACTION, TOLERANCE};
use crate::geometry::{Board, Point};
use crate::guidance::GuidanceLoss;
use crate::language::{Goal, RelationKind};
use burn::tensor::{Tensor, TensorData};

/// Points per object used by the loss.
pub const LOSS_POINTS: usize = 32;
/// Margin by which the loss asks each inequality to hold (inside the predicate's tolerance).
pub const LOSS_MARGIN: f32 = 0.005;
/// Length scale `s` of the exponential penalty, metres.
pub const LOSS_SCALE: f32 = 0.1;
/// Violation beyond which the penalty grows linearly, metres.
pub const LOSS_CAP: f32 = 0.2;
/// Guard added under square roots and norms.
const NORM_EPS: f32 = 1e-8;
/// Bottoms closer than this (metres) count as the same level for `not_next_to`.
pub const SAME_LEVEL_TOL: f32 = 0.02;

/// `count` points of `points` by farthest-point sampling (deterministic: starts at the point
/// farthest from the centroid); repeats points when the set is smaller.
pub fn resample_points(points: &[Point], count: usize) -> Vec<Point> {
    if points.is_empty() || count == 0 {
        return Vec::new();
    }
    if points.len() <= count {
        return (0..count).map(|i| points[i % points.len()]).collect();
    }
    let centroid = points.iter().fold(nalgebra::Vector3::zeros(), |a, p| a + p.coords) / points.len() as f32;
    let mut dist: Vec<f32> = points.iter().map(|p| (p.coords - centroid).norm_squared()).collect();
    let mut out = Vec::with_capacity(count);
    for _ in 0..count {
        let (idx, _) = dist.iter().enumerate().fold((0, f32::MIN), |best, (i, d)| if *d > best.1 { (i, *d) } else { best });
        let chosen = points[idx];
        out.push(chosen);
        for (d, p) in dist.iter_mut().zip(points) {
            *d = d.min((p - chosen).norm_squared());
        }
    }
    out
}

/// The penalty `φ(v)` of the module docs.
pub fn penalty(v: Tensor<1>) -> Tensor<1> {
    let u = v.clamp_min(0.0);
    let capped = u.clone().clamp_max(LOSS_CAP);
    let tail = (u - capped.clone()).mul_scalar((LOSS_CAP / LOSS_SCALE).exp() / LOSS_SCALE);
    capped.div_scalar(LOSS_SCALE).exp().sub_scalar(1.0) + tail
}

/// Per-object world extents of a batch: mins, maxs and centres of mass, each `[B, N, 3]`.
pub struct Extents {
    /// Per-axis minimum of the transformed points.
    pub min: Tensor<3>,
    /// Per-axis maximum.
    pub max: Tensor<3>,
    /// Mean of the transformed points.
    pub com: Tensor<3>,
}

/// Normalises the last axis: `a / sqrt(|a|² + ε)`.
fn normalize_last(a: Tensor<3>) -> Tensor<3> {
    let n = a.clone().powi_scalar(2).sum_dim(2).add_scalar(NORM_EPS).sqrt();
    a / n
}

fn comp(t: &Tensor<3>, k: usize) -> Tensor<3> {
    let [b, n, _] = t.dims();
    t.clone().slice([0..b, 0..n, k..k + 1])
}

/// Rotation columns `(b1, b2, b3)` `[B, N, 3]` of 6-D rotations in `x[..., 3:9]`.
pub fn rotation_columns(x: &Tensor<3>) -> (Tensor<3>, Tensor<3>, Tensor<3>) {
    let [b, n, _] = x.dims();
    let a1 = x.clone().slice([0..b, 0..n, 3..6]);
    let a2 = x.clone().slice([0..b, 0..n, 6..9]);
    let b1 = normalize_last(a1);
    let dot = (b1.clone() * a2.clone()).sum_dim(2);
    let b2 = normalize_last(a2 - b1.clone() * dot);
    let (x1, y1, z1) = (comp(&b1, 0), comp(&b1, 1), comp(&b1, 2));
    let (x2, y2, z2) = (comp(&b2, 0), comp(&b2, 1), comp(&b2, 2));
    let b3 = Tensor::cat(
        vec![
            y1.clone() * z2.clone() - z1.clone() * y2.clone(),
            z1 * x2.clone() - x1.clone() * z2,
            x1 * y2 - y1 * x2,
        ],
        2,
    );
    (b1, b2, b3)
}

/// Holds relations, per-object local points, boards and the pose normaliser; its loss is
/// the relational guidance loss (docs/planning.md).
#[derive(Clone, Debug)]
pub struct RelationalLoss {
    relations: Vec<BoundRelation>,
    /// Local points, `N * P * 3` row-major.
    local: Vec<f32>,
    points: usize,
    boards: Vec<Board>,
    center: [f32; 3],
    half_extent: [f32; 3],
    /// Local points as nalgebra points, for the predicates.
    local_pts: Vec<Vec<Point>>,
}

impl RelationalLoss {
    /// Binds `goal` to the objects `labels` (pose order of the sampler), each with its local
    /// point set (object frame, centred; resampled to [`LOSS_POINTS`]), the scene's boards and
    /// the normaliser `world = center + half_extent ⊙ x`.
    pub fn new(
        goal: &Goal,
        labels: &[String],
        local_points: &[Vec<Point>],
        boards: &[Board],
        center: [f32; 3],
        half_extent: [f32; 3],
    ) -> Result<RelationalLoss, RelationError> {
        if labels.len() != local_points.len() {
            return Err(RelationError::PointCount { labels: labels.len(), clouds: local_points.len() });
        }
        let boards = sorted_boards(boards);
        let relations = bind_goal(goal, labels, &boards)?;
        let mut local = Vec::with_capacity(labels.len() * LOSS_POINTS * 3);
        let mut local_pts = Vec::new();
        for (label, pts) in labels.iter().zip(local_points) {
            if pts.is_empty() {
                return Err(RelationError::EmptyCloud(label.clone()));
            }
            let r = resample_points(pts, LOSS_POINTS);
            for p in &r {
                local.extend_from_slice(&[p.x, p.y, p.z]);
            }
            local_pts.push(r);
        }
        Ok(RelationalLoss { relations, local, points: LOSS_POINTS, boards, center, half_extent, local_pts })
    }

    /// The bound relations.
    pub fn relations(&self) -> &[BoundRelation] {
        &self.relations
    }

    /// Boards, bottom to top.
    pub fn boards(&self) -> &[Board] {
        &self.boards
    }

    /// World extents `[B, N, 3]` of normalised poses `x` `[B, N, 9]`; `N` must equal the number
    /// of labels this loss was built with (the sampler's object order).
    pub fn extents(&self, x: &Tensor<3>) -> Extents {
        let device = x.device();
        let [b, n, _] = x.dims();
        let p = self.points;
        let local: Tensor<4> = Tensor::from_data(TensorData::new(self.local.clone(), [1, n, p, 3]), &device);
        let center: Tensor<3> = Tensor::from_data(TensorData::new(self.center.to_vec(), [1, 1, 3]), &device);
        let half: Tensor<3> = Tensor::from_data(TensorData::new(self.half_extent.to_vec(), [1, 1, 3]), &device);
        let t = x.clone().slice([0..b, 0..n, 0..3]) * half + center;
        let (b1, b2, b3) = rotation_columns(x);
        let px = local.clone().slice([0..1, 0..n, 0..p, 0..1]);
        let py = local.clone().slice([0..1, 0..n, 0..p, 1..2]);
        let pz = local.slice([0..1, 0..n, 0..p, 2..3]);
        let world: Tensor<4> = b1.unsqueeze_dim::<4>(2) * px + b2.unsqueeze_dim::<4>(2) * py + b3.unsqueeze_dim::<4>(2) * pz + t.unsqueeze_dim::<4>(2);
        let min = world.clone().min_dim(2).reshape([b, n, 3]);
        let max = world.clone().max_dim(2).reshape([b, n, 3]);
        let com = world.mean_dim(2).reshape([b, n, 3]);
        Extents { min, max, com }
    }

    /// Loss of each relation, `[B]` each, in relation order.
    pub fn per_relation(&self, x: Tensor<3>) -> Vec<Tensor<1>> {
        let e = self.extents(&x);
        self.relations.iter().map(|r| relation_loss(r, &e, &self.boards)).collect()
    }

    /// Predicate of each relation for each candidate of normalised poses `x` `[B, N, 9]`
    /// (`result[b][r]`), evaluated on the loss's point sets.
    pub fn predicates(&self, x: &Tensor<3>) -> Vec<Vec<bool>> {
        let [b, n, _] = x.dims();
        let data: Vec<f32> = x.clone().try_into_vec_as::<f32>().unwrap_or_default();
        if data.len() != b * n * 9 {
            return vec![vec![false; self.relations.len()]; b];
        }
        (0..b)
            .map(|bi| {
                let geom: Vec<super::ObjectGeometry> = (0..n.min(self.local_pts.len()))
                    .filter_map(|ni| {
                        let s = &data[(bi * n + ni) * 9..(bi * n + ni + 1) * 9];
                        let mut pose = [0f32; 9];
                        pose.copy_from_slice(s);
                        for k in 0..3 {
                            pose[k] = self.center[k] + self.half_extent[k] * pose[k];
                        }
                        let iso = crate::geometry::Pose9(pose).to_iso();
                        super::ObjectGeometry::of_points(&self.local_pts[ni], &iso)
                    })
                    .collect();
                self.relations.iter().map(|r| super::holds(r, &geom, &self.boards)).collect()
            })
            .collect()
    }
}

impl GuidanceLoss for RelationalLoss {
    fn loss(&self, x0: Tensor<3>) -> Tensor<1> {
        let [b, _, _] = x0.dims();
        let device = x0.device();
        let mut total: Tensor<1> = Tensor::zeros([b], &device);
        for l in self.per_relation(x0) {
            total = total + l;
        }
        total
    }
}

/// Column `axis` of object `obj`: `[B]`.
fn col(t: &Tensor<3>, obj: usize, axis: usize) -> Tensor<1> {
    let [b, _, _] = t.dims();
    t.clone().slice([0..b, obj..obj + 1, axis..axis + 1]).reshape([b])
}

/// Signed separation along `axis` (positive = gap): `max(a.min - b.max, b.min - a.max)`.
fn sep(e: &Extents, a: usize, b: usize, axis: usize) -> Tensor<1> {
    let s1 = col(&e.min, a, axis) - col(&e.max, b, axis);
    let s2 = col(&e.min, b, axis) - col(&e.max, a, axis);
    s1.max_pair(s2)
}

/// Euclidean gap over `axes`: `sqrt(Σ max(0, sep)² + ε)`.
fn gap(e: &Extents, a: usize, b: usize, axes: &[usize]) -> Tensor<1> {
    let mut acc: Option<Tensor<1>> = None;
    for &k in axes {
        let s = sep(e, a, b, k).clamp_min(0.0).powi_scalar(2);
        acc = Some(match acc {
            Some(x) => x + s,
            None => s,
        });
    }
    acc.map(|a| a.add_scalar(NORM_EPS).sqrt()).unwrap_or_else(|| Tensor::zeros([1], &e.min.device()))
}

/// Overlap of a and b along `axis` (negative = gap).
fn overlap(e: &Extents, a: usize, b: usize, axis: usize) -> Tensor<1> {
    let hi = col(&e.max, a, axis).min_pair(col(&e.max, b, axis));
    let lo = col(&e.min, a, axis).max_pair(col(&e.min, b, axis));
    hi - lo
}

/// Penalty for `above(a, b)` with margin.
fn above_loss(e: &Extents, a: usize, b: usize) -> Tensor<1> {
    let m = LOSS_MARGIN;
    penalty((col(&e.max, b, 2) - col(&e.min, a, 2)).add_scalar(m))
        + penalty(overlap(e, a, b, 0).neg().add_scalar(m))
        + penalty(overlap(e, a, b, 1).neg().add_scalar(m))
}

/// Penalty keeping the xy point (cx, cy) inside a rectangle shrunk by the margin.
fn inside_rect(cx: Tensor<1>, cy: Tensor<1>, min: [Tensor<1>; 2], max: [Tensor<1>; 2]) -> Tensor<1> {
    let m = LOSS_MARGIN;
    let [minx, miny] = min;
    let [maxx, maxy] = max;
    penalty((minx - cx.clone()).add_scalar(m))
        + penalty((cx - maxx).add_scalar(m))
        + penalty((miny - cy.clone()).add_scalar(m))
        + penalty((cy - maxy).add_scalar(m))
}

fn scalar(v: f32, b: usize, like: &Tensor<3>) -> Tensor<1> {
    Tensor::full([b], v, &like.device())
}

/// `penalty(|A.min.z − z_ref| − (tol − m))`: object `a`'s bottom on the level of `reference`,
/// `z_ref` the top of the board under the reference ([`super::board_below`], chosen without
/// gradient), or the reference's bottom when no board is under it; zero without boards
/// ([`super::same_level`]).
fn level_loss(e: &Extents, a: usize, reference: usize, boards: &[Board]) -> Tensor<1> {
    let [bsz, _, _] = e.min.dims();
    let device = e.min.device();
    if boards.is_empty() {
        return Tensor::zeros([bsz], &device);
    }
    let bottom = col(&e.min, reference, 2).detach();
    let target = {
        let k = boards.len();
        let tops: Tensor<2> = Tensor::from_data(TensorData::new(boards.iter().map(|b| b.top_z).collect::<Vec<_>>(), [1, k]), &device);
        let under = (tops.clone() - bottom.clone().reshape([bsz, 1]).add_scalar(TOLERANCE)).lower_equal_elem(0.0).float();
        let none = -1.0e3;
        let highest = (tops * under.clone() + (under.neg().add_scalar(1.0)) * none).max_dim(1).reshape([bsz]);
        let found = highest.clone().greater_elem(none / 2.0).float();
        highest * found.clone() + bottom * found.neg().add_scalar(1.0)
    };
    penalty((col(&e.min, a, 2) - target).abs().sub_scalar(TOLERANCE - LOSS_MARGIN))
}

/// The loss `[B]` of one bound relation.
fn relation_loss(r: &BoundRelation, e: &Extents, boards: &[Board]) -> Tensor<1> {
    use RelationKind::*;
    let [bsz, _, _] = e.min.dims();
    let m = LOSS_MARGIN;
    let [a, b, c] = r.args;
    let level = |reference: usize| if r.same_level { level_loss(e, a, reference, boards) } else { Tensor::zeros([bsz], &e.min.device()) };
    match r.kind {
        LeftOf => penalty((col(&e.max, b, 1) - col(&e.min, a, 1)).add_scalar(m)) + level(b),
        RightOf => penalty((col(&e.max, a, 1) - col(&e.min, b, 1)).add_scalar(m)) + level(b),
        InFrontOf => penalty((col(&e.max, a, 0) - col(&e.min, b, 0)).add_scalar(m)) + level(b),
        Behind => penalty((col(&e.max, b, 0) - col(&e.min, a, 0)).add_scalar(m)) + level(b),
        Above => above_loss(e, a, b),
        Below => above_loss(e, b, a),
        OnTopOf => {
            let dz = (col(&e.min, a, 2) - col(&e.max, b, 2)).abs();
            penalty(dz.sub_scalar(REST_GAP - m))
                + inside_rect(
                    col(&e.com, a, 0),
                    col(&e.com, a, 1),
                    [col(&e.min, b, 0), col(&e.min, b, 1)],
                    [col(&e.max, b, 0), col(&e.max, b, 1)],
                )
        }
        NextTo => {
            let dz = (col(&e.min, a, 2) - col(&e.min, b, 2)).abs();
            penalty(gap(e, a, b, &[0, 1]).sub_scalar(NEXT_TO_GAP - m)) + penalty(dz.sub_scalar(TOLERANCE - m))
        }
        NotNextTo => {
            let dz = (col(&e.min, a, 2) - col(&e.min, b, 2)).abs();
            let same = dz.lower_elem(SAME_LEVEL_TOL).float();
            penalty(gap(e, a, b, &[0, 1]).neg().add_scalar(NEXT_TO_GAP + TOLERANCE + m)) * same
        }
        FarFrom => penalty(gap(e, a, b, &[0, 1, 2]).neg().add_scalar(FAR_GAP + m)),
        Between => {
            let inside = |lo: usize, hi: usize| {
                penalty((col(&e.max, lo, 1) - col(&e.min, a, 1)).add_scalar(m)) + penalty((col(&e.max, a, 1) - col(&e.min, hi, 1)).add_scalar(m))
            };
            inside(b, c).min_pair(inside(c, b)) + level(b).min_pair(level(c))
        }
        OnShelf => match boards.get(r.board) {
            Some(board) => {
                let dz = col(&e.min, a, 2).sub_scalar(board.top_z).abs();
                penalty(dz.sub_scalar(TOLERANCE - m))
                    + inside_rect(
                        col(&e.com, a, 0),
                        col(&e.com, a, 1),
                        [scalar(board.min_xy[0], bsz, &e.min), scalar(board.min_xy[1], bsz, &e.min)],
                        [scalar(board.max_xy[0], bsz, &e.min), scalar(board.max_xy[1], bsz, &e.min)],
                    )
            }
            None => Tensor::zeros([bsz], &e.min.device()),
        },
        LeftSide | RightSide => {
            if boards.is_empty() {
                return Tensor::zeros([bsz], &e.min.device());
            }
            // Board per candidate: the one whose top is nearest the object's bottom (no gradient
            // flows through the choice).
            let device = e.min.device();
            let k = boards.len();
            let tops: Tensor<2> = Tensor::from_data(TensorData::new(boards.iter().map(|b| b.top_z).collect::<Vec<_>>(), [1, k]), &device);
            let dz = (col(&e.min, a, 2).detach().reshape([bsz, 1]) - tops).abs();
            let best = dz.clone().min_dim(1);
            let mask = (dz - best).lower_equal_elem(1e-7).float();
            let count = mask.clone().sum_dim(1).clamp_min(1.0);
            let thresholds: Vec<f32> = boards
                .iter()
                .map(|bd| {
                    let w = bd.max_xy[1] - bd.min_xy[1];
                    if r.kind == LeftSide {
                        bd.max_xy[1] - SIDE_FRACTION * w
                    } else {
                        bd.min_xy[1] + SIDE_FRACTION * w
                    }
                })
                .collect();
            let thr: Tensor<2> = Tensor::from_data(TensorData::new(thresholds, [1, k]), &device);
            let thr = ((mask * thr).sum_dim(1) / count).reshape([bsz]);
            let cy = col(&e.com, a, 1);
            if r.kind == LeftSide {
                penalty((thr - cy).add_scalar(m))
            } else {
                penalty((cy - thr).add_scalar(m))
            }
        }
    }
}
