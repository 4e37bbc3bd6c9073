//! Perception: what the planner believes about a scene from one segmented view. The shelf's
//! boards and walls come from the environment cloud ([`env`](mod@env)); each object gets a convex
//! collision proxy completed from its visible points ([`proxy`]), sized and posed by its
//! catalogue shape when its label names a known object ([`size_prior`]); [`perceive()`] puts
//! them together. The checks and the settle ([`crate::physics`]) judge candidates on what
//! perception built.
//!
//! An object's proxy lives in its *centred frame*: world axes, origin at the observed
//! centroid `c` (docs/architecture.md, transform contract).

pub mod env;
pub mod error;
pub mod frame;
pub mod perceive;
pub mod proxy;
pub mod size_prior;

pub use env::{ColliderKind, EnvModel, ShelfCollider, Wall, WallSide};
pub use error::PerceptionError;
pub use frame::{FrameError, FrameHint, FrameOutcome, IntoSource, ShelfFrame, UpSource};
pub use perceive::{known_bottom_bound, perceive, PerceivedScene, PLACEMENT_CLEARANCE_M, SNAP_RANGE_M, SUPPORT_TOL_M};
pub use proxy::{complete_by_symmetry, Completion, ObjectProxy, StableFace};
