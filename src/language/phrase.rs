//! Goals phrased in English from their relations: the inverse of the parser, used to write
//! the evaluation's goals and the text map's training sentences.

use super::{Relation, RelationKind, ShelfLevel};

/// Human phrase for a label (`mustard_bottle` -> `the mustard bottle`).
fn phrase(label: &str) -> String {
    format!("the {}", label.replace('_', " "))
}

fn ordinal(n: u32) -> String {
    match n {
        1 => "first".into(),
        2 => "second".into(),
        3 => "third".into(),
        4 => "fourth".into(),
        5 => "fifth".into(),
        k => format!("{k}th"),
    }
}

/// One relation in English.
pub fn phrase_relation(r: &Relation) -> String {
    let a = r.args.first().map(|s| phrase(s)).unwrap_or_default();
    let b = r.args.get(1).map(|s| phrase(s)).unwrap_or_default();
    match r.relation {
        RelationKind::LeftOf => format!("{a} left of {b}"),
        RelationKind::RightOf => format!("{a} to the right of {b}"),
        RelationKind::InFrontOf => format!("{a} in front of {b}"),
        RelationKind::Behind => format!("{a} behind {b}"),
        RelationKind::Above => format!("{a} above {b}"),
        RelationKind::Below => format!("{a} below {b}"),
        RelationKind::OnTopOf => format!("{a} on top of {b}"),
        RelationKind::NextTo => format!("{a} next to {b}"),
        RelationKind::NotNextTo => format!("{a} not next to {b}"),
        RelationKind::FarFrom => format!("{a} far from {b}"),
        RelationKind::Between => format!("{a} between {b} and {}", r.args.get(2).map(|s| phrase(s)).unwrap_or_default()),
        RelationKind::OnShelf => match r.level {
            Some(ShelfLevel::Number(n)) => format!("{a} on the {} shelf", ordinal(n)),
            Some(ShelfLevel::Named(l)) => format!("{a} on the {} shelf", format!("{l:?}").to_lowercase()),
            None => format!("{a} on the shelf"),
        },
        RelationKind::LeftSide => format!("{a} on the left side of the shelf"),
        RelationKind::RightSide => format!("{a} on the right side of the shelf"),
    }
}

/// A conjunction in English: "X", "X and Y", "X, Y and Z"; sometimes led by "put".
pub fn phrase_goal(relations: &[Relation], put: bool) -> String {
    let parts: Vec<String> = relations.iter().map(phrase_relation).collect();
    let body = match parts.len() {
        0 => String::new(),
        1 => parts[0].clone(),
        k => format!("{} and {}", parts[..k - 1].join(", "), parts[k - 1]),
    };
    if put {
        format!("put {body}")
    } else {
        body
    }
}

