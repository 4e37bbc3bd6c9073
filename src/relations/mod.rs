//! One definition per relation, two faces: a boolean predicate on world-frame geometry of
//! the transformed objects ([`holds`]) and a differentiable loss in burn tensors batched over
//! candidates ([`loss::RelationalLoss`]).
//!
//! Frame (docs/architecture.md, REP-103): x from the robot into the shelf, y to the robot's left, z up.
//! "left of" = larger y, "in front of" = smaller x, "above" = larger z.
//!
//! Predicates, with `A`, `B` the objects' world AABBs and `c` centres of mass
//! (tolerance [`TOLERANCE`] = 1 cm unless said):
//! - `left_of(A,B)`: `A.min.y >= B.max.y - tol`; `right_of(A,B)`: `A.max.y <= B.min.y + tol`.
//! - `in_front_of(A,B)`: `A.max.x <= B.min.x + tol`; `behind(A,B)`: `A.min.x >= B.max.x - tol`.
//! - These four and `between` also require A on B's level ([`same_level`]: the same board
//!   below both, the highest with `top_z <= min.z + tol`; with no boards there are no
//!   levels) — "left of the can" is beside the can — unless the goal itself places A
//!   vertically (`on_shelf`, `above`, `below`, `on_top_of` with A first; [`needs_same_level`]).
//!   For `between`, B's or C's level.
//! - `above(A,B)`: `A.min.z >= B.max.z - tol` and the xy footprints overlap (positive area);
//!   `below(A,B) = above(B,A)`.
//! - `on_top_of(A,B)`: `above(A,B)`, `|A.min.z - B.max.z| <= `[`REST_GAP`] and `c_A.xy` inside
//!   `B`'s xy rectangle.
//! - `next_to(A,B)`: same support (same board; without boards, bottoms within `tol`) and
//!   horizontal AABB gap `<= `[`NEXT_TO_GAP`]` + tol`; `not_next_to` is its negation.
//! - `far_from(A,B)`: 3-D AABB gap `>= `[`FAR_GAP`]` - tol`.
//! - `between(A,B,C)`: A's y-interval inside the open gap between B's and C's y-intervals
//!   (either order), each bound relaxed by `tol`.
//! - `on_shelf(A, level)`: A rests on that board: `|A.min.z - top_z| <= tol`, `c_A.xy` on it.
//! - `left_side(A)` / `right_side(A)`: `c_A.y` in the outer third ([`SIDE_FRACTION`]) of A's
//!   board (the board it rests on, else the one whose top is nearest A's bottom).

pub mod loss;

pub use loss::{resample_points, RelationalLoss, LOSS_POINTS};

use crate::geometry::{Aabb, Board, Iso, Point};
use crate::language::{Goal, Relation, RelationKind, ShelfLevel};
use thiserror::Error;

/// Geometric tolerance of every predicate (metres).
pub const TOLERANCE: f32 = 0.01;
/// Largest vertical gap of a resting contact (`on_top_of`), metres.
pub const REST_GAP: f32 = 0.01;
/// Largest horizontal gap of `next_to`, metres.
pub const NEXT_TO_GAP: f32 = 0.05;
/// Smallest gap of `far_from`, metres.
pub const FAR_GAP: f32 = 0.20;
/// Fraction of the board width that counts as its left/right side.
pub const SIDE_FRACTION: f32 = 1.0 / 3.0;

/// World-frame geometry of one transformed object.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObjectGeometry {
    /// Axis-aligned bounds of the transformed object.
    pub aabb: Aabb,
    /// Centre of mass (mean of the transformed points).
    pub com: Point,
}

impl ObjectGeometry {
    /// Geometry of `local` points (object frame) moved by `pose`; `None` for an empty set.
    pub fn of_points(local: &[Point], pose: &Iso) -> Option<ObjectGeometry> {
        let moved: Vec<Point> = local.iter().map(|p| pose * p).collect();
        let aabb = Aabb::from_points(&moved)?;
        let sum = moved.iter().fold(nalgebra::Vector3::zeros(), |a, p| a + p.coords);
        Some(ObjectGeometry { aabb, com: Point::from(sum / moved.len() as f32) })
    }
}

/// What can be wrong when binding relations to a scene.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum RelationError {
    /// A relation names a label the object list lacks.
    #[error("relation {relation} names `{label}`, which is not an object of the scene; objects: {}", .objects.join(", "))]
    UnknownLabel {
        /// Relation name.
        relation: &'static str,
        /// The missing label.
        label: String,
        /// Known labels.
        objects: Vec<String>,
    },
    /// Wrong number of arguments.
    #[error("relation {relation} takes {expected} objects, got {got}")]
    Arity {
        /// Relation name.
        relation: &'static str,
        /// Expected count.
        expected: usize,
        /// Given count.
        got: usize,
    },
    /// `on_shelf` without a level.
    #[error("relation on_shelf needs a level (top, bottom, middle or a number from the bottom)")]
    MissingLevel,
    /// A board relation in a scene without boards.
    #[error("relation {relation} needs shelf boards, but the scene has none")]
    NoBoards {
        /// Relation name.
        relation: &'static str,
    },
    /// A board number larger than the shelf.
    #[error("shelf level {level} does not exist: the shelf has {boards} boards (counted from the bottom)")]
    LevelOutOfRange {
        /// The level as written.
        level: String,
        /// Number of boards.
        boards: usize,
    },
    /// Object point sets do not match the labels.
    #[error("{labels} labels but {clouds} point sets")]
    PointCount {
        /// Labels given.
        labels: usize,
        /// Point sets given.
        clouds: usize,
    },
    /// An object without points.
    #[error("object `{0}` has no points")]
    EmptyCloud(String),
}

/// A relation bound to object indices and a board index.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BoundRelation {
    /// Which relation.
    pub kind: RelationKind,
    /// Object indices (unused slots are 0).
    pub args: [usize; 3],
    /// Board index (bottom = 0) for `on_shelf`.
    pub board: usize,
    /// A horizontal relation that also requires the subject on its reference's level
    /// ([`needs_same_level`]).
    pub same_level: bool,
}

/// Whether horizontal relation `rel` of a goal with relations `goal` requires its subject on
/// its reference's level: always for left/right/front/behind/between, unless the goal places
/// the subject vertically itself ("the mug left of the can and on the top shelf").
pub fn needs_same_level(rel: &Relation, goal: &[Relation]) -> bool {
    use RelationKind::*;
    matches!(rel.relation, LeftOf | RightOf | InFrontOf | Behind | Between)
        && !goal.iter().any(|g| matches!(g.relation, OnShelf | Above | Below | OnTopOf) && g.args.first() == rel.args.first())
}

/// [`bind`] for a relation of a goal whose relations are `goal` (which decide
/// [`BoundRelation::same_level`]).
pub fn bind_in(rel: &Relation, goal: &[Relation], labels: &[String], boards: &[Board]) -> Result<BoundRelation, RelationError> {
    Ok(BoundRelation { same_level: needs_same_level(rel, goal), ..bind(rel, labels, boards)? })
}

/// Boards sorted bottom to top.
pub fn sorted_boards(boards: &[Board]) -> Vec<Board> {
    let mut b = boards.to_vec();
    b.sort_by(|x, y| x.top_z.total_cmp(&y.top_z));
    b
}

/// Index (bottom to top) of the board `level` names on a shelf of `boards` boards; the error
/// when the shelf has no such board.
pub fn board_index(level: ShelfLevel, boards: usize) -> Result<usize, RelationError> {
    level.index(boards).ok_or_else(|| RelationError::LevelOutOfRange {
        level: match level {
            ShelfLevel::Number(n) => n.to_string(),
            ShelfLevel::Named(n) => format!("{n:?}").to_lowercase(),
        },
        boards,
    })
}

/// Binds a relation's labels to indices of `labels` and its level to a board of `boards`
/// (sorted bottom to top), as a goal of this relation alone ([`bind_in`] for a goal).
pub fn bind(rel: &Relation, labels: &[String], boards: &[Board]) -> Result<BoundRelation, RelationError> {
    let kind = rel.relation;
    if rel.args.len() != kind.arity() {
        return Err(RelationError::Arity { relation: kind.name(), expected: kind.arity(), got: rel.args.len() });
    }
    let mut args = [0usize; 3];
    for (slot, label) in args.iter_mut().zip(&rel.args) {
        *slot = labels.iter().position(|l| l == label).ok_or_else(|| RelationError::UnknownLabel {
            relation: kind.name(),
            label: label.clone(),
            objects: labels.to_vec(),
        })?;
    }
    let mut board = 0;
    if matches!(kind, RelationKind::OnShelf | RelationKind::LeftSide | RelationKind::RightSide) && boards.is_empty() {
        return Err(RelationError::NoBoards { relation: kind.name() });
    }
    if kind == RelationKind::OnShelf {
        let level = rel.level.ok_or(RelationError::MissingLevel)?;
        board = board_index(level, boards.len())?;
    }
    Ok(BoundRelation { kind, args, board, same_level: needs_same_level(rel, std::slice::from_ref(rel)) })
}

/// Binds every relation of a goal.
pub fn bind_goal(goal: &Goal, labels: &[String], boards: &[Board]) -> Result<Vec<BoundRelation>, RelationError> {
    goal.relations.iter().map(|r| bind_in(r, &goal.relations, labels, boards)).collect()
}

/// Horizontal (xy) separation of two boxes along x and y (positive = gap, negative = overlap).
fn separation(a: &Aabb, b: &Aabb, axis: usize) -> f32 {
    (a.min[axis] - b.max[axis]).max(b.min[axis] - a.max[axis])
}

/// Euclidean gap between boxes over the given axes (0 when they touch or overlap).
pub fn box_gap(a: &Aabb, b: &Aabb, axes: &[usize]) -> f32 {
    axes.iter().map(|&k| separation(a, b, k).max(0.0).powi(2)).sum::<f32>().sqrt()
}

/// Index of the board `g` rests on: bottom within [`TOLERANCE`] of its top, centre over it.
pub fn resting_board(g: &ObjectGeometry, boards: &[Board]) -> Option<usize> {
    boards
        .iter()
        .enumerate()
        .filter(|(_, b)| (g.aabb.min.z - b.top_z).abs() <= TOLERANCE && b.contains_xy(g.com.x, g.com.y, 0.0))
        .min_by(|(_, x), (_, y)| (g.aabb.min.z - x.top_z).abs().total_cmp(&(g.aabb.min.z - y.top_z).abs()))
        .map(|(i, _)| i)
}

/// The board `g` belongs to: the one it rests on, else the one whose top is nearest its bottom.
pub fn support_board(g: &ObjectGeometry, boards: &[Board]) -> Option<usize> {
    resting_board(g, boards).or_else(|| {
        boards
            .iter()
            .enumerate()
            .min_by(|(_, x), (_, y)| (g.aabb.min.z - x.top_z).abs().total_cmp(&(g.aabb.min.z - y.top_z).abs()))
            .map(|(i, _)| i)
    })
}

fn overlap(a: &Aabb, b: &Aabb, axis: usize) -> f32 {
    a.max[axis].min(b.max[axis]) - a.min[axis].max(b.min[axis])
}

fn same_support(a: &ObjectGeometry, b: &ObjectGeometry, boards: &[Board]) -> bool {
    if boards.is_empty() {
        (a.aabb.min.z - b.aabb.min.z).abs() <= TOLERANCE
    } else {
        matches!((resting_board(a, boards), resting_board(b, boards)), (Some(x), Some(y)) if x == y)
    }
}

/// Whether `above(a, b)` holds.
fn above(a: &ObjectGeometry, b: &ObjectGeometry) -> bool {
    a.aabb.min.z >= b.aabb.max.z - TOLERANCE && overlap(&a.aabb, &b.aabb, 0) > 0.0 && overlap(&a.aabb, &b.aabb, 1) > 0.0
}

/// Index of the board under `g`: the highest whose top is at most [`TOLERANCE`] above its bottom.
pub fn board_below(g: &ObjectGeometry, boards: &[Board]) -> Option<usize> {
    boards.iter().enumerate().filter(|(_, b)| b.top_z <= g.aabb.min.z + TOLERANCE).max_by(|(_, x), (_, y)| x.top_z.total_cmp(&y.top_z)).map(|(i, _)| i)
}

/// Whether `a` is on `b`'s level: the same board below both ([`board_below`]). Without boards
/// there are no levels, and any height counts.
pub fn same_level(a: &ObjectGeometry, b: &ObjectGeometry, boards: &[Board]) -> bool {
    boards.is_empty() || matches!((board_below(a, boards), board_below(b, boards)), (Some(x), Some(y)) if x == y)
}

fn next_to(a: &ObjectGeometry, b: &ObjectGeometry, boards: &[Board]) -> bool {
    same_support(a, b, boards) && box_gap(&a.aabb, &b.aabb, &[0, 1]) <= NEXT_TO_GAP + TOLERANCE
}

/// The predicate of a bound relation on world geometry `geom` (indexed like the labels)
/// with `boards` sorted bottom to top. Out-of-range indices give `false`.
pub fn holds(rel: &BoundRelation, geom: &[ObjectGeometry], boards: &[Board]) -> bool {
    use RelationKind::*;
    let get = |k: usize| geom.get(rel.args[k]);
    let (Some(a), b, c) = (get(0), get(1), get(2)) else { return false };
    let (ab, aa) = (b.map(|g| g.aabb), a.aabb);
    let level = |o: Option<&ObjectGeometry>| !rel.same_level || o.is_some_and(|o| same_level(a, o, boards));
    match rel.kind {
        LeftOf => level(b) && ab.is_some_and(|bb| aa.min.y >= bb.max.y - TOLERANCE),
        RightOf => level(b) && ab.is_some_and(|bb| aa.max.y <= bb.min.y + TOLERANCE),
        InFrontOf => level(b) && ab.is_some_and(|bb| aa.max.x <= bb.min.x + TOLERANCE),
        Behind => level(b) && ab.is_some_and(|bb| aa.min.x >= bb.max.x - TOLERANCE),
        Above => b.is_some_and(|b| above(a, b)),
        Below => b.is_some_and(|b| above(b, a)),
        OnTopOf => b.is_some_and(|b| {
            above(a, b)
                && (aa.min.z - b.aabb.max.z).abs() <= REST_GAP
                && a.com.x >= b.aabb.min.x
                && a.com.x <= b.aabb.max.x
                && a.com.y >= b.aabb.min.y
                && a.com.y <= b.aabb.max.y
        }),
        NextTo => b.is_some_and(|b| next_to(a, b, boards)),
        NotNextTo => b.is_some_and(|b| !next_to(a, b, boards)),
        FarFrom => ab.is_some_and(|bb| box_gap(&aa, &bb, &[0, 1, 2]) >= FAR_GAP - TOLERANCE),
        Between => match (b, c) {
            (Some(b), Some(c)) => {
                let inside = |lo: &Aabb, hi: &Aabb| aa.min.y >= lo.max.y - TOLERANCE && aa.max.y <= hi.min.y + TOLERANCE;
                (level(Some(b)) || level(Some(c))) && (inside(&b.aabb, &c.aabb) || inside(&c.aabb, &b.aabb))
            }
            _ => false,
        },
        OnShelf => resting_board(a, boards) == Some(rel.board),
        LeftSide | RightSide => match support_board(a, boards).and_then(|k| boards.get(k)) {
            Some(board) => {
                let width = board.max_xy[1] - board.min_xy[1];
                if rel.kind == LeftSide {
                    a.com.y >= board.max_xy[1] - SIDE_FRACTION * width
                } else {
                    a.com.y <= board.min_xy[1] + SIDE_FRACTION * width
                }
            }
            None => false,
        },
    }
}

#[cfg(test)]
mod tests;
