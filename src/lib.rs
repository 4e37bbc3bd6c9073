//! `rearrange`: plans where to put objects on a shelf from a segmented single-view point
//! cloud and an English goal, and emits one rigid transform per object so that the
//! rearranged scene is stable, collision-free and does what the goal asks.
//!
//! ```no_run
//! use rearrange::{read_ply, Planner, PlannerConfig};
//! let planner = Planner::load(&PlannerConfig::default())?; // reads the weights once
//! let scene = read_ply("scenes/shelf.ply")?;
//! let plan = planner.plan(&scene, "mustard left of can")?;
//! for o in plan.output.objects.iter().filter(|o| o.moved) {
//!     println!("{}: {:?}", o.label, o.transform); // maps observed points p to T·p
//! }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! Frames, the transform contract and the file formats are in docs/architecture.md and
//! docs/formats.md.
//!
//! # Layers
//!
//! From the bottom up (a module uses only the layers below it; `tests/layers.rs` checks):
//! 0. `geometry`, `scene` (points, poses, PLY), `plotting`, `progress`;
//! 1. `catalog`: the known objects' shapes, masses, stable poses;
//! 2. `sim`: the shelf simulator (shelves, placement, the depth camera);
//! 3. `perception`: collision proxies and the shelf model from a cloud;
//! 4. `physics`: checks, projection onto supports, settle;
//! 5. `dataset`: training scenes;
//! 6. `language`: the goal grammar and grounding;
//! 7. `model`, `diffusion`, `guidance`: the network, its schedules, samplers and training,
//!    Universal Guidance;
//! 8. `relations`, `textmap`: the goal losses (relational, learned ψ);
//! 9. `plan` ([`Planner`]) and `prior` (unguided samples), which compose everything below;
//! 10. `eval`, `viz`; 11. `cli`, which only parses and prints.

pub mod geometry;
pub mod scene;
pub mod plotting;
pub mod progress;
pub mod catalog;
pub mod sim;
pub mod perception;
pub mod physics;
pub mod dataset;
pub mod language;
pub mod model;
pub mod diffusion;
pub mod guidance;
pub mod relations;
pub mod textmap;
pub mod plan;
pub mod prior;
pub mod eval;
pub mod viz;
pub mod cli;

pub use language::{Goal, Relation, RelationKind, ShelfLevel};
pub use plan::{CandidateCounts, ChecksOutcome, GuidanceMode, ObjectOutcome, Plan, PlanError, PlanOutput, Planner, PlannerConfig, RelationOutcome};
pub use prior::{PriorPreset, PriorSampler};
pub use scene::{read_ply, read_ply_bytes, write_ply, PlyEncoding, Scene, SceneError, Segment};
