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
//! From the bottom up; a module uses only modules of lower layers, so there are no import
//! cycles (`tests/layers.rs` checks):
//! 0. `geometry` (poses, the transform contract, bounds, polygons), `plotting`, `progress`,
//!    `shipped` (where the shipped models are found);
//! 1. `scene`: segmented clouds and PLY;
//! 2. `catalog`: the known objects' shapes, masses, stable poses;
//! 3. `sim`: the shelf simulator (shelves, placement, the depth camera);
//! 4. `perception`: collision proxies and the shelf model from a cloud;
//! 5. `physics`: checks, projection onto supports, settle;
//! 6. `dataset`: training scenes;
//! 7. `language`: the goal grammar and grounding;
//! 8. `diffusion`: the noise schedule, the network seam (`Denoiser`), the held objects;
//! 9. `model`, `guidance`: the network (burn modules, MiniLM) and Universal Guidance;
//! 10. `sampler`: DDPM, DDIM and flow samplers, guided or not;
//! 11. `relations`, `training`: the relational goal losses; the network's training;
//! 12. `textmap`: the learned pose → Sentence-BERT map ψ and its loss;
//! 13. `plan`: the [`Planner`], which composes everything below;
//! 14. `prior`: unguided samples of the learned prior with the planner's network;
//! 15. `eval`, `viz`, `serve` (the request loop of `rearrange serve`); 16. `cli`, which only parses and prints.

pub mod geometry;
pub mod scene;
pub mod plotting;
pub mod progress;
pub mod shipped;
pub mod catalog;
pub mod sim;
pub mod perception;
pub mod physics;
pub mod dataset;
pub mod language;
pub mod model;
pub mod diffusion;
pub mod guidance;
pub mod sampler;
pub mod relations;
pub mod textmap;
pub mod training;
pub mod plan;
pub mod prior;
pub mod eval;
pub mod viz;
pub mod serve;
pub mod cli;

pub use language::{Goal, Relation, RelationKind, ShelfLevel};
pub use plan::{CandidateCounts, ChecksOutcome, GuidanceMode, ObjectOutcome, Plan, PlanError, PlanOutput, Planner, PlannerConfig, RelationOutcome};
pub use prior::{PriorPreset, PriorSampler};
pub use scene::{read_ply, read_ply_bytes, write_ply, PlyEncoding, Scene, SceneError, Segment};
