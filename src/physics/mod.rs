//! Physics: collision proxies from single-view clouds, the shelf's environment model, exact
//! geometric checks on candidate arrangements (parry3d) and an optional rapier3d settle test.
//!
//! Frames follow docs/architecture.md (REP-103, metres, z up). An object's proxy lives in its
//! *centred frame*: world axes, origin at the observed centroid `c`. A candidate transform `T` (the
//! transform contract: observed point `p` goes to `T·p`) therefore places the proxy at the
//! world pose `T ∘ translate(c)`: a centred-frame point `q` lands at `R q + (R c + t)`.
//!
//! parry3d/rapier3d use glam; the conversion happens once, in [`convert`].

pub(crate) mod convert;
pub mod error;
pub mod polygon;
pub mod proxy;
pub mod env;
pub mod check;
pub mod settle;
pub mod project;
pub mod size_prior;

pub use check::{check_candidate, check_candidates, CheckKind, CheckReport, Failure, ObjectCheck, Partner, SceneModel, Support};
pub use env::{EnvModel, ShelfCollider, ColliderKind, Wall, WallSide};
pub use error::PhysicsError;
pub use proxy::{complete_by_symmetry, Completion, ObjectProxy, StableFace};
pub use settle::{settle_candidate, CandidateSettle, ObjectSettle};
pub use project::{rest_on_support, Projection};
