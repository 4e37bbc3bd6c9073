//! Training targets for ψ: English descriptions of the relations that truly hold in a
//! dataset example's target arrangement.
//!
//! Relations are evaluated with the predicates of [`crate::relations`] on the observed
//! (partial) clouds moved to their target poses, against boards estimated from the
//! environment cloud; descriptions use the goal phrasing of [`crate::eval::goals`], so they read
//! like the evaluation goals. A *contrast* of a description swaps its relation for one that
//! does not hold (left <-> right, front <-> behind, next to <-> far from, another board), for the
//! retrieval test that asks whether ψ tells the two apart.

use crate::training::objective::{prepare_example, TrainingScene};
use crate::language::phrase::phrase_goal;
use crate::geometry::{Iso, Point};
use crate::language::{Relation, RelationKind, ShelfLevel};
use crate::model::{ModelConfig, ModelError};
use crate::perception::env::EnvModel;
use crate::relations::{self, sorted_boards, ObjectGeometry};
use crate::dataset::Example;
use nalgebra::Translation3;
use rand::seq::IndexedRandom;
use rand::Rng;

/// Pairwise relation kinds used in descriptions.
pub const PAIR_KINDS: [RelationKind; 7] = [
    RelationKind::LeftOf,
    RelationKind::RightOf,
    RelationKind::InFrontOf,
    RelationKind::Behind,
    RelationKind::NextTo,
    RelationKind::FarFrom,
    RelationKind::OnTopOf,
];

/// One example made ready for ψ: network inputs and the true relations of its target.
#[derive(Clone, Debug)]
pub struct DescribedScene {
    /// Object clouds, normaliser and normalised target poses.
    pub scene: TrainingScene,
    /// Object labels in scene order.
    pub labels: Vec<String>,
    /// Relations that hold in the target arrangement (each with at least one moved object).
    pub true_relations: Vec<Relation>,
    /// For each true relation, one that does not hold (its contrast), if there is one.
    pub contrasts: Vec<Option<Relation>>,
}

/// The relation a contrast replaces `r` with (before checking it is false).
fn mirror(r: &Relation, boards: usize) -> Option<Relation> {
    let args: Vec<&str> = r.args.iter().map(|s| s.as_str()).collect();
    let kind = match r.relation {
        RelationKind::LeftOf => RelationKind::RightOf,
        RelationKind::RightOf => RelationKind::LeftOf,
        RelationKind::InFrontOf => RelationKind::Behind,
        RelationKind::Behind => RelationKind::InFrontOf,
        RelationKind::NextTo => RelationKind::FarFrom,
        RelationKind::FarFrom => RelationKind::NextTo,
        RelationKind::LeftSide => RelationKind::RightSide,
        RelationKind::RightSide => RelationKind::LeftSide,
        RelationKind::OnTopOf => return Some(Relation::new(RelationKind::OnTopOf, &[args.get(1)?, args.first()?])),
        RelationKind::OnShelf => {
            let now = r.level?.index(boards)?;
            let other = if now == 0 { boards.checked_sub(1)? } else { 0 };
            return (other != now).then(|| Relation::on_shelf(r.args.first().map_or("", |s| s.as_str()), ShelfLevel::of_board(other, boards)));
        }
        _ => return None,
    };
    Some(Relation::new(kind, &args))
}

/// Prepares `example` and finds its true relations; `None` when labels repeat (a description
/// could not say which object is meant), no boards are found in the environment cloud, or an
/// object cloud is empty.
pub fn describe_example(example: &Example, config: &ModelConfig) -> Result<Option<DescribedScene>, ModelError> {
    let labels: Vec<String> = example.objects.iter().map(|o| o.label.clone()).collect();
    let mut unique = labels.clone();
    unique.sort();
    unique.dedup();
    if unique.len() != labels.len() {
        return Ok(None);
    }
    let Ok(env) = EnvModel::from_points(&example.env_points) else { return Ok(None) };
    let boards = sorted_boards(&env.boards);
    if boards.is_empty() {
        return Ok(None);
    }
    let scene = prepare_example(example, config)?;
    let mut geometry = Vec::with_capacity(example.objects.len());
    for (k, obj) in example.objects.iter().enumerate() {
        let c = scene.scene.centroids[k];
        let local: Vec<Point> = obj.points.iter().map(|p| Point::from(p - c)).collect();
        let pose = if obj.moved {
            Iso::from_parts(Translation3::from(obj.target_center.coords), obj.target_rotation.into())
        } else {
            Iso::from_parts(Translation3::from(c.coords), nalgebra::UnitQuaternion::identity())
        };
        match ObjectGeometry::of_points(&local, &pose) {
            Some(g) => geometry.push(g),
            None => return Ok(None),
        }
    }
    let mut candidates = Vec::new();
    for (i, a) in labels.iter().enumerate() {
        if !example.objects[i].moved {
            continue;
        }
        for k in 0..boards.len() {
            candidates.push(Relation::on_shelf(a, ShelfLevel::of_board(k, boards.len())));
        }
        candidates.push(Relation::new(RelationKind::LeftSide, &[a]));
        candidates.push(Relation::new(RelationKind::RightSide, &[a]));
        for (j, b) in labels.iter().enumerate() {
            if i != j {
                for kind in PAIR_KINDS {
                    candidates.push(Relation::new(kind, &[a, b]));
                }
            }
        }
    }
    let holds = |r: &Relation| relations::bind(r, &labels, &boards).is_ok_and(|b| relations::holds(&b, &geometry, &boards));
    let true_relations: Vec<Relation> = candidates.into_iter().filter(|r| holds(r)).collect();
    let contrasts = true_relations.iter().map(|r| mirror(r, boards.len()).filter(|m| !holds(m))).collect();
    Ok(Some(DescribedScene { scene, labels, true_relations, contrasts }))
}

/// A description of `relations` in the evaluation goals' phrasing.
pub fn describe(relations: &[Relation]) -> String {
    phrase_goal(relations, false)
}

/// The description of `chosen` (indices into `true_relations`) with its first relation that
/// has a contrast replaced by that contrast: a false description worded almost the same.
pub fn contrast_description(scene: &DescribedScene, chosen: &[usize]) -> Option<String> {
    let swap = chosen.iter().position(|&i| scene.contrasts.get(i).is_some_and(|c| c.is_some()))?;
    let rels: Option<Vec<Relation>> = chosen
        .iter()
        .enumerate()
        .map(|(k, &i)| if k == swap { scene.contrasts.get(i).cloned().flatten() } else { scene.true_relations.get(i).cloned() })
        .collect();
    Some(describe(&rels?))
}

/// Draws `count` descriptions of one scene: each of one or two true relations (indices into
/// `true_relations` returned alongside, so contrasts can be formed).
pub fn draw_descriptions<R: Rng + ?Sized>(scene: &DescribedScene, count: usize, rng: &mut R) -> Vec<(String, Vec<usize>)> {
    let n = scene.true_relations.len();
    if n == 0 {
        return Vec::new();
    }
    let idx: Vec<usize> = (0..n).collect();
    (0..count)
        .map(|_| {
            let k = if n >= 2 && rng.random_bool(0.5) { 2 } else { 1 };
            let chosen: Vec<usize> = idx.choose_multiple(rng, k).copied().collect();
            let rels: Vec<Relation> = chosen.iter().map(|&i| scene.true_relations[i].clone()).collect();
            (describe(&rels), chosen)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mirrors_flip_direction_and_change_the_board() {
        let r = Relation::new(RelationKind::LeftOf, &["a", "b"]);
        assert_eq!(mirror(&r, 3).unwrap().relation, RelationKind::RightOf);
        let top = Relation::on_shelf("a", ShelfLevel::TOP);
        let m = mirror(&top, 3).unwrap();
        assert_eq!(m.level.unwrap().index(3), Some(0));
        let on = Relation::new(RelationKind::OnTopOf, &["a", "b"]);
        assert_eq!(mirror(&on, 3).unwrap().args, vec!["b".to_string(), "a".to_string()]);
        assert!(mirror(&Relation::on_shelf("a", ShelfLevel::BOTTOM), 1).is_none());
    }

    #[test]
    fn generated_examples_get_true_relations_and_false_contrasts() {
        let config = ModelConfig::tiny();
        let mut described = 0;
        for seed in 0..6 {
            let ex = crate::dataset::generate_example(seed).unwrap();
            let Some(d) = describe_example(&ex, &config).unwrap() else { continue };
            described += 1;
            assert!(d.true_relations.iter().all(|r| r.args.iter().all(|a| d.labels.contains(a))));
            // a relation and its contrast are never both in the true set
            for (r, c) in d.true_relations.iter().zip(&d.contrasts) {
                if let Some(c) = c {
                    assert!(!d.true_relations.contains(c), "{r:?} and its contrast {c:?} both hold");
                }
            }
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            for (text, idx) in draw_descriptions(&d, 3, &mut rng) {
                assert!(!text.is_empty() && !idx.is_empty());
            }
        }
        assert!(described >= 3, "only {described} of 6 examples could be described");
    }
    use rand::SeedableRng;
}
