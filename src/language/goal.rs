//! The parsed form of a goal: a conjunction of relations over object labels (the JSON form
//! printed by `rearrange parse`).

use serde::{Deserialize, Serialize};

/// Which relation holds between the argument objects (docs/architecture.md frame, robot's view).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RelationKind {
    /// `left_of(A, B)`: A on B's level, wholly at larger y than B.
    LeftOf,
    /// `right_of(A, B)`: A on B's level, wholly at smaller y than B.
    RightOf,
    /// `in_front_of(A, B)`: A on B's level, wholly at smaller x (nearer the robot) than B.
    InFrontOf,
    /// `behind(A, B)`: A on B's level, wholly at larger x than B.
    Behind,
    /// `above(A, B)`: A's bottom over B's top, footprints overlapping.
    Above,
    /// `below(A, B)`: `above(B, A)`.
    Below,
    /// `on_top_of(A, B)`: A above and resting on B, centre of mass over B's top face.
    OnTopOf,
    /// `next_to(A, B)`: same board, horizontal gap small.
    NextTo,
    /// `not_next_to(A, B)`: the negation of `next_to`.
    NotNextTo,
    /// `far_from(A, B)`: gap large.
    FarFrom,
    /// `between(A, B, C)`: A on B's or C's level, its y-interval inside the gap between them.
    Between,
    /// `on_shelf(A)` with a level: A rests on that board.
    OnShelf,
    /// `left_side(A)`: A's centre in the left third of its board.
    LeftSide,
    /// `right_side(A)`: A's centre in the right third of its board.
    RightSide,
}

impl RelationKind {
    /// Number of object arguments.
    pub fn arity(self) -> usize {
        match self {
            RelationKind::Between => 3,
            RelationKind::OnShelf | RelationKind::LeftSide | RelationKind::RightSide => 1,
            _ => 2,
        }
    }

    /// The snake_case name used in JSON.
    pub fn name(self) -> &'static str {
        match self {
            RelationKind::LeftOf => "left_of",
            RelationKind::RightOf => "right_of",
            RelationKind::InFrontOf => "in_front_of",
            RelationKind::Behind => "behind",
            RelationKind::Above => "above",
            RelationKind::Below => "below",
            RelationKind::OnTopOf => "on_top_of",
            RelationKind::NextTo => "next_to",
            RelationKind::NotNextTo => "not_next_to",
            RelationKind::FarFrom => "far_from",
            RelationKind::Between => "between",
            RelationKind::OnShelf => "on_shelf",
            RelationKind::LeftSide => "left_side",
            RelationKind::RightSide => "right_side",
        }
    }

    /// Every relation kind.
    pub const ALL: [RelationKind; 14] = [
        RelationKind::LeftOf,
        RelationKind::RightOf,
        RelationKind::InFrontOf,
        RelationKind::Behind,
        RelationKind::Above,
        RelationKind::Below,
        RelationKind::OnTopOf,
        RelationKind::NextTo,
        RelationKind::NotNextTo,
        RelationKind::FarFrom,
        RelationKind::Between,
        RelationKind::OnShelf,
        RelationKind::LeftSide,
        RelationKind::RightSide,
    ];
}

/// A named board level.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum NamedLevel {
    /// The highest board.
    Top,
    /// The lowest board.
    Bottom,
    /// The board in the middle (index `(n - 1) / 2` from the bottom of `n` boards).
    Middle,
}

/// Which board `on_shelf` means: a name or a 1-based number counted from the bottom.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(untagged)]
pub enum ShelfLevel {
    /// `"top"`, `"bottom"` or `"middle"`.
    Named(NamedLevel),
    /// Board number counted from the bottom, starting at 1.
    Number(u32),
}

impl ShelfLevel {
    /// The top board.
    pub const TOP: ShelfLevel = ShelfLevel::Named(NamedLevel::Top);
    /// The bottom board.
    pub const BOTTOM: ShelfLevel = ShelfLevel::Named(NamedLevel::Bottom);
    /// The middle board.
    pub const MIDDLE: ShelfLevel = ShelfLevel::Named(NamedLevel::Middle);

    /// How a goal names board `k` of `boards` (bottom to top): bottom, top, or its number
    /// counted from 1 (the inverse of [`ShelfLevel::index`] for those names).
    pub fn of_board(k: usize, boards: usize) -> ShelfLevel {
        if k == 0 {
            ShelfLevel::BOTTOM
        } else if k + 1 == boards {
            ShelfLevel::TOP
        } else {
            ShelfLevel::Number(k as u32 + 1)
        }
    }

    /// 0-based board index among `boards` boards sorted bottom to top; `None` if out of range.
    pub fn index(self, boards: usize) -> Option<usize> {
        if boards == 0 {
            return None;
        }
        match self {
            ShelfLevel::Named(NamedLevel::Bottom) => Some(0),
            ShelfLevel::Named(NamedLevel::Top) => Some(boards - 1),
            ShelfLevel::Named(NamedLevel::Middle) => Some((boards - 1) / 2),
            ShelfLevel::Number(n) => {
                let n = n as usize;
                (n >= 1 && n <= boards).then(|| n - 1)
            }
        }
    }
}

/// One relation over object labels.
#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Relation {
    /// Which relation.
    pub relation: RelationKind,
    /// Object labels, `relation.arity()` of them.
    pub args: Vec<String>,
    /// Board level, for `on_shelf` only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub level: Option<ShelfLevel>,
}

impl Relation {
    /// The arguments as plans and verdicts print them: the object labels, then the level of
    /// `on_shelf` (`top`, `bottom`, `middle` or the board number).
    pub fn printed_args(&self) -> Vec<String> {
        let mut args = self.args.clone();
        if let Some(level) = self.level {
            args.push(match level {
                ShelfLevel::Number(n) => n.to_string(),
                ShelfLevel::Named(NamedLevel::Top) => "top".to_string(),
                ShelfLevel::Named(NamedLevel::Bottom) => "bottom".to_string(),
                ShelfLevel::Named(NamedLevel::Middle) => "middle".to_string(),
            });
        }
        args
    }

    /// A relation without a level.
    pub fn new(relation: RelationKind, args: &[&str]) -> Relation {
        Relation { relation, args: args.iter().map(|s| s.to_string()).collect(), level: None }
    }

    /// An `on_shelf` relation.
    pub fn on_shelf(label: &str, level: ShelfLevel) -> Relation {
        Relation { relation: RelationKind::OnShelf, args: vec![label.to_string()], level: Some(level) }
    }
}

impl std::fmt::Display for Relation {
    /// `left_of(mug, bowl)`, `on_shelf(apple, top)`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}({})", self.relation.name(), self.printed_args().join(", "))
    }
}

/// A goal: all of its relations must hold, and the objects it says stay do not move.
#[derive(Clone, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Goal {
    /// The conjunction, in sentence order, without duplicates.
    pub relations: Vec<Relation>,
    /// Labels the goal says must stay where they are ("do not move the bowl", "the can stays
    /// put"): a hard constraint on what the plan moves.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub fixed: Vec<String>,
}
