//! [`Choice`]: which candidate a plan emits. With the settle on, the best-ranked acceptable
//! candidates are simulated in rank order until one stays put; without it the best-ranked
//! candidate is taken.

use super::pool::CandidatePool;
use super::{PlanError, SETTLE_TRIES};
use crate::physics::{settle_candidate, CandidateSettle, SceneModel};

/// The candidate chosen so far and what its settle found; kept across retry rounds so a
/// candidate is simulated at most once.
#[derive(Default)]
pub struct Choice {
    /// Index of the chosen candidate in the pool.
    pub chosen: usize,
    /// Settle of the chosen candidate (when the settle is on).
    pub settle: Option<CandidateSettle>,
    /// Candidates whose settle failed.
    pub settle_failures: usize,
    /// Candidates simulated so far.
    settled: Vec<usize>,
}

impl Choice {
    /// Updates the choice after a round ranked `order`. With `settle`, simulates up to
    /// [`SETTLE_TRIES`] acceptable candidates not yet simulated, in rank order, until one
    /// stays put; on the `last_round`, if none was ever simulated, settles the best-ranked one
    /// to report on it.
    pub fn update(&mut self, model: &SceneModel, pool: &CandidatePool, order: &[usize], by_text: bool, settle_on: bool, last_round: bool) -> Result<(), PlanError> {
        if !settle_on {
            self.chosen = order[0];
            return Ok(());
        }
        let tries: Vec<usize> = order.iter().copied().filter(|&i| pool.acceptable(i, by_text) && !self.settled.contains(&i)).take(SETTLE_TRIES).collect();
        for i in tries {
            let report = settle_candidate(model, &pool.reports[i].transforms)?;
            self.settled.push(i);
            let stayed = report.passed;
            self.chosen = i;
            self.settle = Some(report);
            if stayed {
                break;
            }
            self.settle_failures += 1;
        }
        if last_round && self.settle.is_none() {
            self.chosen = order[0];
            self.settle = Some(settle_candidate(model, &pool.reports[self.chosen].transforms)?);
        }
        Ok(())
    }

    /// Whether the chosen candidate is feasible: it passed the checks, meets every relation
    /// and, with the settle on, stayed put.
    pub fn feasible(&self, pool: &CandidatePool, settle_on: bool) -> bool {
        let settled_ok = !settle_on || self.settle.as_ref().is_some_and(|s| s.passed);
        pool.reports[self.chosen].passed && pool.goal_met[self.chosen] && settled_ok
    }
}
