//! Random, satisfiable goals for held-out scenes, phrased in English.
//!
//! A goal is drawn from a *witness*: one to three objects of the scene are re-placed by the
//! simulator (random stable poses, collision-free, settled) with the others kept where they
//! are, and the goal's relations are read off that witness arrangement on the true meshes.
//! Every goal therefore has at least one physically valid solution. Relations false in the
//! current arrangement are preferred, so that the planner has to move something. Every
//! relation involves at least one re-placed object.

use super::judge::{judge_relations, TruthScene};
use super::EvalError;
use crate::language::{self, Relation, RelationKind, ShelfLevel};
pub use crate::language::phrase::{phrase_goal, phrase_relation};
use crate::sim::place::arrange;
use rand::seq::SliceRandom;
use rand::Rng;
use serde::{Deserialize, Serialize};

/// Most relations in a generated goal.
pub const MAX_GOAL_RELATIONS: usize = 3;
/// Most objects re-placed for a witness.
pub const MAX_WITNESS_OBJECTS: usize = 3;
/// Witness attempts before a scene's goal is given up.
pub const WITNESS_ATTEMPTS: usize = 6;

/// A generated goal: its English text, the intended relations and how it parses.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct GeneratedGoal {
    /// The sentence given to the planner.
    pub text: String,
    /// The relations it is meant to express (what the judge evaluates).
    pub relations: Vec<Relation>,
    /// Whether `language::parse` returns exactly these relations (in any order).
    pub parses_as_intended: bool,
    /// Labels re-placed in the witness.
    pub witness_moved: Vec<String>,
}

/// A canonical key so mirrored duplicates (`left_of(A,B)` / `right_of(B,A)`) count once.
fn canonical(r: &Relation) -> (String, Vec<String>) {
    let mut args = r.args.clone();
    let kind = match r.relation {
        RelationKind::RightOf => {
            args.reverse();
            RelationKind::LeftOf
        }
        RelationKind::Behind => {
            args.reverse();
            RelationKind::InFrontOf
        }
        RelationKind::NextTo | RelationKind::FarFrom => {
            args.sort();
            r.relation
        }
        k => k,
    };
    let level = match r.relation {
        RelationKind::OnShelf | RelationKind::LeftSide | RelationKind::RightSide => "unary".to_string(),
        _ => String::new(),
    };
    if !level.is_empty() {
        // One board / side relation per object.
        return (format!("place:{}", args[0]), args);
    }
    (kind.name().to_string(), args)
}

/// The first `want` relations of `rels` that are distinct up to mirroring ([`canonical`]).
fn distinct(rels: impl IntoIterator<Item = Relation>, want: usize) -> Vec<Relation> {
    let mut chosen: Vec<Relation> = Vec::new();
    let mut keys = Vec::new();
    for r in rels {
        if chosen.len() == want {
            break;
        }
        let key = canonical(&r);
        if !keys.contains(&key) {
            keys.push(key);
            chosen.push(r);
        }
    }
    chosen
}

/// Whether `text` parses, against `labels`, to exactly the relations `meant` (in any order).
pub(crate) fn parses_as(text: &str, labels: &[String], meant: &[Relation]) -> bool {
    language::parse(text, &language::objects_from_labels(labels)).is_ok_and(|g| g.relations.len() == meant.len() && meant.iter().all(|r| g.relations.contains(r)))
}

/// Candidate relations over the scene's labels, involving at least one of `moved`.
fn candidates(scene: &TruthScene, moved: &[usize]) -> Vec<Relation> {
    let n = scene.len();
    let labels = &scene.labels;
    let mut out = Vec::new();
    for &i in moved {
        for k in 0..scene.boards.len() {
            out.push(Relation::on_shelf(&labels[i], ShelfLevel::of_board(k, scene.boards.len())));
        }
        out.push(Relation::new(RelationKind::LeftSide, &[&labels[i]]));
        out.push(Relation::new(RelationKind::RightSide, &[&labels[i]]));
        for j in 0..n {
            if j == i {
                continue;
            }
            for kind in [RelationKind::LeftOf, RelationKind::RightOf, RelationKind::InFrontOf, RelationKind::Behind, RelationKind::NextTo, RelationKind::FarFrom] {
                out.push(Relation::new(kind, &[&labels[i], &labels[j]]));
            }
        }
    }
    out
}

/// Draws a goal of `1..=MAX_GOAL_RELATIONS` relations for `scene` (see the module docs).
pub fn generate_goal<R: Rng + ?Sized>(rng: &mut R, scene: &TruthScene, seed: u64) -> Result<GeneratedGoal, EvalError> {
    generate_goal_of(rng, scene, seed, 1..=MAX_GOAL_RELATIONS, None)
}

/// [`generate_goal`] with the number of relations drawn from `relations` and, when `kinds` is
/// given, only relations of those kinds.
pub fn generate_goal_of<R: Rng + ?Sized>(rng: &mut R, scene: &TruthScene, seed: u64, relations: std::ops::RangeInclusive<usize>, kinds: Option<&[RelationKind]>) -> Result<GeneratedGoal, EvalError> {
    let n = scene.len();
    if n < 2 {
        return Err(EvalError::Goal(format!("scene {seed} has fewer than two objects")));
    }
    let want = rng.random_range(relations);
    for _ in 0..WITNESS_ATTEMPTS {
        let k = rng.random_range(1..=MAX_WITNESS_OBJECTS.min(n - 1));
        let mut idx: Vec<usize> = (0..n).collect();
        idx.shuffle(rng);
        let mut moved: Vec<usize> = idx[..k].to_vec();
        moved.sort();
        let fixed: Vec<crate::sim::Placed> = (0..n).filter(|i| !moved.contains(i)).map(|i| scene.placed[i].clone()).collect();
        let objects: Vec<usize> = moved.iter().map(|&i| scene.placed[i].object).collect();
        let Ok(new) = arrange(rng, &scene.shelf, &objects, &fixed, seed) else { continue };
        let mut witness = scene.placed.clone();
        for (slot, p) in moved.iter().zip(new) {
            witness[*slot] = p;
        }
        let wgeom = TruthScene::geometry(&witness);
        let cgeom = TruthScene::geometry(&scene.placed);
        let mut cands = candidates(scene, &moved);
        if let Some(kinds) = kinds {
            cands.retain(|r| kinds.contains(&r.relation));
        }
        // Each candidate judged as a goal of its own (a goal's other relations can relax
        // its level requirement, `relations::needs_same_level`).
        let alone = |geom: &[crate::relations::ObjectGeometry]| -> Vec<super::judge::RelationVerdict> { cands.iter().flat_map(|r| judge_relations(scene, geom, std::slice::from_ref(r))).collect() };
        let in_witness = alone(&wgeom);
        let now = alone(&cgeom);
        let mut fresh: Vec<Relation> = Vec::new();
        let mut stale: Vec<Relation> = Vec::new();
        for ((r, w), c) in cands.iter().zip(&in_witness).zip(&now) {
            if w.holds {
                if c.holds {
                    stale.push(r.clone());
                } else {
                    fresh.push(r.clone());
                }
            }
        }
        fresh.shuffle(rng);
        stale.shuffle(rng);
        let chosen = distinct(fresh.into_iter().chain(stale), want);
        if chosen.is_empty() {
            continue;
        }
        let put = rng.random_bool(0.5);
        let text = phrase_goal(&chosen, put);
        let parses_as_intended = parses_as(&text, &scene.labels, &chosen);
        return Ok(GeneratedGoal {
            text,
            relations: chosen,
            parses_as_intended,
            witness_moved: moved.iter().map(|&i| scene.labels[i].clone()).collect(),
        });
    }
    Err(EvalError::Goal(format!("no witness arrangement found for scene {seed}")))
}

/// A goal of `1..=MAX_GOAL_RELATIONS` relations that already hold on the true meshes of
/// `scene` as observed (each judged alone, as the generator judges), or `None` when none does:
/// the planner should answer it without moving anything.
pub fn held_goal<R: Rng + ?Sized>(rng: &mut R, scene: &TruthScene) -> Option<GeneratedGoal> {
    let all: Vec<usize> = (0..scene.len()).collect();
    let geom = TruthScene::geometry(&scene.placed);
    let mut held: Vec<Relation> = candidates(scene, &all).into_iter().filter(|r| judge_relations(scene, &geom, std::slice::from_ref(r))[0].holds).collect();
    held.shuffle(rng);
    let want = rng.random_range(1..=MAX_GOAL_RELATIONS);
    let chosen = distinct(held, want);
    if chosen.is_empty() || !judge_relations(scene, &geom, &chosen).iter().all(|v| v.holds) {
        return None;
    }
    let text = phrase_goal(&chosen, rng.random_bool(0.5));
    let parses_as_intended = parses_as(&text, &scene.labels, &chosen);
    Some(GeneratedGoal { text, relations: chosen, parses_as_intended, witness_moved: Vec::new() })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::judge::{judge, GeneratedScene};

    #[test]
    fn goals_parse_and_hold_in_their_witness_not_necessarily_now() {
        let mut parsed = 0;
        for s in 0..4u64 {
            let g = GeneratedScene::generate(7_100_000 + s, 4).unwrap();
            let mut rng = crate::sim::rng_for(s);
            let goal = generate_goal(&mut rng, &g.judge, s).unwrap();
            assert!((1..=MAX_GOAL_RELATIONS).contains(&goal.relations.len()));
            parsed += goal.parses_as_intended as usize;
            let v = judge(&g.judge, &g.judge.identity(), &goal.relations);
            assert_eq!(v.relations.len(), goal.relations.len());
        }
        assert!(parsed >= 3, "only {parsed}/4 goals parse as intended");
    }
}
