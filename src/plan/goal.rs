//! The first stage of a plan: the goal sentence read against the scene's objects, and the
//! objects the plan moves.

use super::PlanError;
use crate::language::grounding::GroundedGoal;
use crate::language::{self, Goal, LanguageError};
use crate::model::sentence::{SentenceEncoder, SentenceError};
use crate::scene::Scene;
use std::path::Path;

/// Longest goal sentence accepted (bytes): goals are a few relations, not documents.
pub const MAX_GOAL_BYTES: usize = 4096;

/// Parses `goal` against the scene's objects.
pub fn parse_goal(scene: &Scene, goal: &str) -> Result<Goal, PlanError> {
    check_goal_length(goal)?;
    let objects = language::objects_from_scene(scene);
    Ok(language::parse(goal, &objects)?)
}

fn check_goal_length(goal: &str) -> Result<(), PlanError> {
    if goal.len() > MAX_GOAL_BYTES {
        return Err(PlanError::Config(format!("goal is {} bytes long; at most {MAX_GOAL_BYTES} are accepted", goal.len())));
    }
    Ok(())
}

/// Parses `goal` with the rules first; when they fail and the sentence encoder is in
/// `encoder_dir`, phrases they do not know are grounded by similarity
/// ([`language::grounding`]). Returns the goal and what was grounded.
pub fn parse_goal_grounded(scene: &Scene, goal: &str, encoder_dir: &Path) -> Result<GroundedGoal, PlanError> {
    match parse_goal(scene, goal) {
        Ok(g) => Ok(GroundedGoal { goal: g, resolutions: Vec::new() }),
        Err(PlanError::Goal(e)) => {
            // No encoder fetched: grounding is off and the rule parser's error stands.
            let encoder = match SentenceEncoder::load_shared(encoder_dir) {
                Ok(enc) => enc,
                Err(SentenceError::Missing(_)) => return Err(PlanError::Goal(e)),
                Err(other) => return Err(PlanError::TextGuidance(other.to_string())),
            };
            let objects = language::objects_from_scene(scene);
            // If grounding cannot help either, the rule parser's error is the clearer one
            // unless grounding found nearest candidates to show.
            match language::grounding::parse_grounded(goal, &objects, Some(encoder.as_ref())) {
                Ok(g) => Ok(g),
                Err(ge @ (LanguageError::UnresolvedObject { .. } | LanguageError::UnresolvedRelation { .. })) => Err(PlanError::Goal(ge)),
                Err(_) => Err(PlanError::Goal(e)),
            }
        }
        Err(e) => Err(e),
    }
}

/// Refuses a goal that names a board the shelf does not have (`boards` boards, as perceived),
/// the check planning makes when it binds the relations, so parsing and planning agree.
pub fn check_levels(goal: &Goal, boards: usize) -> Result<(), PlanError> {
    for level in goal.relations.iter().filter_map(|r| r.level) {
        crate::relations::board_index(level, boards)?;
    }
    Ok(())
}

/// Labels the plan moves: the `requested` labels (checked against the scene) or the goal's
/// objects except those it says stay.
pub fn moved_labels(scene: &Scene, goal: &Goal, requested: Option<&[String]>) -> Result<Vec<String>, PlanError> {
    let labels = scene.object_labels();
    match requested {
        Some(req) if !req.is_empty() => {
            if let Some(r) = req.iter().find(|r| !labels.contains(r)) {
                return Err(PlanError::Config(format!("object to move {r:?}: no such object (scene objects: {})", labels.join(", "))));
            }
            Ok(req.to_vec())
        }
        _ => {
            let mut out: Vec<String> = Vec::new();
            for a in goal.relations.iter().flat_map(|rel| &rel.args) {
                if !out.contains(a) && !goal.fixed.contains(a) {
                    out.push(a.clone());
                }
            }
            Ok(out)
        }
    }
}
