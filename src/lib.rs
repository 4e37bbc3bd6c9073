//! `rearrange`: plans where to put objects on a shelf from a segmented single-view point
//! cloud and an English goal. See `../shared/DESIGN.md` and `docs/` for the architecture.
//!
//! Modules depend downward: `plan` composes the rest; `relations` knows nothing of `model`;
//! `cli` only parses and prints.

pub mod geometry;
pub mod scene;
pub mod sim;
pub mod language;
pub mod relations;
pub mod model;
pub mod diffusion;
pub mod guidance;
pub mod textmap;
pub mod physics;
pub mod plan;
pub mod plotting;
pub mod progress;
pub mod viz;
pub mod eval;
pub mod cli;
