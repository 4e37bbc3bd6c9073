//! Goals that already hold: on each held-out scene a goal read off the scene as observed
//! ([`super::goals::held_goal`]), planned with the default configuration. A planner that does
//! what the person means answers each with a zero-motion plan: feasible, nothing moved.

use super::goals::held_goal;
use super::harness::{default_config, EvalSettings};
use super::judge::GeneratedScene;
use super::{scene_objects, EvalError, GOAL_SEED_SALT};
use crate::plan::Planner;
use serde::{Deserialize, Serialize};

/// Salt of the held goals' random choices (apart from the default suite's goals).
const HELD_GOAL_SALT: u64 = 0x4E1D_600D;

/// What the planner made of already-satisfied goals.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct HeldGoalSummary {
    /// Scenes tried.
    pub scenes: usize,
    /// Scenes with a goal that holds and parses as intended.
    pub goals: usize,
    /// Plans that moved nothing (`already_met`, every object unmoved).
    pub zero_motion: usize,
    /// Plans claimed feasible.
    pub feasible: usize,
    /// Planning errors.
    pub errors: usize,
    /// Goals answered with motion, as `seed: goal (what moved)`.
    pub moved: Vec<String>,
}

impl HeldGoalSummary {
    /// Share of zero-motion plans among the goals.
    pub fn zero_motion_share(&self) -> f64 {
        if self.goals == 0 {
            0.0
        } else {
            self.zero_motion as f64 / self.goals as f64
        }
    }
}

/// Plans an already-satisfied goal on each of `settings.scenes` held-out scenes.
pub fn run_held_goals(settings: &EvalSettings) -> Result<HeldGoalSummary, EvalError> {
    let planner = Planner::load(&default_config(settings)).map_err(EvalError::Plan)?;
    let mut s = HeldGoalSummary::default();
    let bar = crate::progress::bar(settings.scenes as u64, "held goals", settings.progress);
    for seed in settings.seed_base..settings.seed_base + settings.scenes as u64 {
        bar.inc(1);
        s.scenes += 1;
        let Ok(g) = GeneratedScene::generate(seed, scene_objects(seed)) else { continue };
        let mut rng = crate::sim::rng_for(seed ^ GOAL_SEED_SALT ^ HELD_GOAL_SALT);
        let Some(goal) = held_goal(&mut rng, &g.judge).filter(|goal| goal.parses_as_intended) else { continue };
        s.goals += 1;
        match planner.plan(&g.scene, &goal.text) {
            Ok(p) => {
                let moved: Vec<&str> = p.output.objects.iter().filter(|o| o.moved).map(|o| o.label.as_str()).collect();
                s.feasible += p.output.feasible as usize;
                if p.output.already_met && moved.is_empty() {
                    s.zero_motion += 1;
                } else {
                    s.moved.push(format!("{seed}: \"{}\" ({})", goal.text, moved.join(", ")));
                }
            }
            Err(_) => s.errors += 1,
        }
    }
    bar.finish_and_clear();
    Ok(s)
}

/// The Markdown report of [`run_held_goals`].
pub fn held_goal_markdown(s: &HeldGoalSummary, settings: &EvalSettings) -> String {
    let mut md = format!(
        "Already-satisfied goals on held-out scenes {}..{} (default configuration): {} goals that hold and parse as intended.\n\n| goals | zero-motion plans | share | feasible | errors |\n|---|---|---|---|---|\n| {} | {} | {:.1}% | {} | {} |\n",
        settings.seed_base,
        settings.seed_base + settings.scenes as u64 - 1,
        s.goals,
        s.goals,
        s.zero_motion,
        100.0 * s.zero_motion_share(),
        s.feasible,
        s.errors
    );
    if !s.moved.is_empty() {
        md.push_str("\nGoals answered with motion:\n\n");
        for m in &s.moved {
            md.push_str(&format!("- {m}\n"));
        }
    }
    md
}
