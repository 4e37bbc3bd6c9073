//! The plan JSON (docs/formats.md "Plan JSON"): the one output every consumer reads.

use crate::geometry::pose::{iso_from_matrix, matrix_rows};
use nalgebra::Matrix4;
use serde::{Deserialize, Serialize};

/// Plan JSON schema version.
pub const PLAN_VERSION: u32 = 1;

/// A relation of the goal and whether the emitted plan satisfies it (judged on the proxies).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct RelationOutcome {
    pub relation: String,
    pub args: Vec<String>,
    pub satisfied: bool,
}

/// One object of the scene and the transform the plan applies to it.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ObjectOutcome {
    pub segment: u32,
    pub label: String,
    pub moved: bool,
    /// Row-major 4x4 world-frame matrix mapping each observed point `p` to `T·p`.
    pub transform: [[f32; 4]; 4],
    /// Translation of `transform`.
    pub position: [f32; 3],
    /// Rotation of `transform` as a unit quaternion (x, y, z, w).
    pub quaternion_xyzw: [f32; 4],
}

impl ObjectOutcome {
    /// Entry for a segment with its transform; position and quaternion derive from it.
    pub fn new(segment: u32, label: &str, moved: bool, transform: &Matrix4<f32>) -> ObjectOutcome {
        let iso = iso_from_matrix(transform);
        let q = iso.rotation;
        ObjectOutcome {
            segment,
            label: label.to_string(),
            moved,
            transform: matrix_rows(transform),
            position: [iso.translation.x, iso.translation.y, iso.translation.z],
            quaternion_xyzw: [q.i, q.j, q.k, q.w],
        }
    }
}

/// Physical checks of the emitted candidate.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ChecksOutcome {
    pub max_penetration_m: f32,
    pub supported: bool,
    pub stable: bool,
    pub in_bounds: bool,
    pub snapped: bool,
    pub settle_displacement_m: Option<f32>,
}

/// How many candidates were drawn and how many passed, with counts per failed check.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, Default)]
pub struct CandidateCounts {
    pub sampled: usize,
    pub passed_checks: usize,
    pub failed_penetration: usize,
    pub failed_support: usize,
    pub failed_stability: usize,
    pub failed_bounds: usize,
    pub failed_goal: usize,
    pub failed_settle: usize,
    pub snapped: usize,
    /// Objects (over all candidates) whose resting face the projection turned down.
    pub projected_rotated: usize,
    /// Objects (over all candidates) the projection dropped onto a support.
    pub projected_dropped: usize,
    /// Sampling rounds drawn (1, plus one per retry while no candidate was feasible).
    #[serde(default = "one_round")]
    pub rounds: usize,
}

fn one_round() -> usize {
    1
}

/// The whole plan document.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct PlanOutput {
    pub version: u32,
    pub scene: String,
    pub goal: String,
    pub feasible: bool,
    pub relations: Vec<RelationOutcome>,
    pub objects: Vec<ObjectOutcome>,
    pub checks: ChecksOutcome,
    pub candidates: CandidateCounts,
    /// Further ranked alternatives (`--top K` > 1), best first, excluding the chosen plan.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub alternatives: Vec<Vec<ObjectOutcome>>,
    /// Goal phrases the rule parser did not know, resolved by Sentence-BERT similarity.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub grounded: Vec<crate::language::grounding::Resolution>,
    pub config: serde_json::Value,
    pub timing_ms: std::collections::BTreeMap<String, f64>,
}
