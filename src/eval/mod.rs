//! Benchmark harness: held-out generated scenes judged by ground truth.
//!
//! - [`judge`](mod@judge): the truth verdict of an arrangement (exact interpenetration of catalog
//!   colliders, support, rapier settle, relations on the true meshes).
//! - [`goals`]: random satisfiable goals of one to three relations, phrased in English.
//! - [`harness`]: runs the planner (or a baseline) in named configurations and aggregates
//!   goal success, physical validity, joint success, feasible-claimed precision, network
//!   evaluations, latency and memory.
//! - [`baseline`]: an optimisation-only planner with no learned prior.
//! - [`prior`]: quality of unguided prior samples against a random stable-pose baseline.
//! - [`agreement`]: agreement of the proxy-based checks with the truth verdict.
//! - [`frames`]: the same scenes in other rigid frames, and whether they give the same plan.
//! - [`report`]: Markdown, JSON and PNG plots.
//! - [`bench`](mod@bench): hot-path and end-to-end timings (`rearrange bench`).
//!
//! Held-out scenes use generator seeds from [`HELD_OUT_SEED_BASE`] (7 000 000) upwards;
//! training data uses `dataset` seeds from 1 000 000 (`scene_seed`), so the two ranges
//! are disjoint for any dataset of fewer than six million scenes.

pub mod agreement;
pub mod baseline;
pub mod corpus;
pub mod frames;
pub mod bench;
pub mod goals;
pub mod harness;
pub mod intent;
pub mod judge;
pub mod language;
pub mod prior;
pub mod real;
pub mod report;
pub mod shape_fit;

pub use goals::{generate_goal, GeneratedGoal};
pub use harness::{run_suite, EvalSettings, Suite};
pub use judge::{judge, judge_physics, GeneratedScene, TruthScene, Verdict};

use thiserror::Error;

/// First generator seed of the held-out scenes.
pub const HELD_OUT_SEED_BASE: u64 = 7_000_000;
/// Fewest objects in a held-out scene.
pub const MIN_SCENE_OBJECTS: usize = 3;
/// Most objects in a held-out scene.
pub const MAX_SCENE_OBJECTS: usize = 6;
/// Salt mixed into a scene seed for its goal's random choices.
pub const GOAL_SEED_SALT: u64 = 0x60A1_5EED;

/// Objects in held-out scene `seed` (cycles through `MIN..=MAX_SCENE_OBJECTS`).
pub fn scene_objects(seed: u64) -> usize {
    MIN_SCENE_OBJECTS + (seed % (MAX_SCENE_OBJECTS - MIN_SCENE_OBJECTS + 1) as u64) as usize
}

/// What can go wrong in the evaluation harness.
#[derive(Debug, Error)]
pub enum EvalError {
    /// The simulator failed (scene generation, truth files).
    #[error("simulator: {0}")]
    Sim(#[from] crate::sim::SimError),
    /// A truth object names a catalog object that does not exist.
    #[error("truth names unknown catalog object `{0}`")]
    UnknownObject(String),
    /// No goal could be generated.
    #[error("goal generation: {0}")]
    Goal(String),
    /// The planner failed on a configuration (not an infeasible plan: an error).
    #[error("planner: {0}")]
    Plan(#[from] crate::plan::PlanError),
    /// Physics model construction failed.
    #[error("physics: {0}")]
    Physics(#[from] crate::physics::PhysicsError),
    /// A model file could not be read.
    #[error("model: {0}")]
    Model(#[from] crate::model::ModelError),
    /// A bad setting (e.g. zero scenes).
    #[error("{0}")]
    Config(String),
    /// Writing a report failed.
    #[error("cannot write {path}: {reason}")]
    Write {
        /// The file.
        path: String,
        /// What failed.
        reason: String,
    },
}

/// Peak resident set size of this process (MiB) from `/proc/self/status` `VmHWM`; `None`
/// where that file does not exist.
pub fn peak_rss_mib() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

/// The `q`-quantile (0..=1) of `values` by nearest rank; `None` when empty.
pub fn quantile(values: &[f64], q: f64) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let rank = ((q.clamp(0.0, 1.0) * v.len() as f64).ceil() as usize).clamp(1, v.len());
    Some(v[rank - 1])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_and_object_counts() {
        let v = [5.0, 1.0, 3.0, 2.0, 4.0];
        assert_eq!(quantile(&v, 0.5), Some(3.0));
        assert_eq!(quantile(&v, 0.95), Some(5.0));
        assert_eq!(quantile(&[], 0.5), None);
        for s in 0..20 {
            assert!((MIN_SCENE_OBJECTS..=MAX_SCENE_OBJECTS).contains(&scene_objects(s)));
        }
        assert!(peak_rss_mib().is_some_and(|m| m > 0.0));
    }
}
