//! Physics: exact geometric checks on candidate arrangements of the perceived scene
//! ([`crate::perception`]: proxies and the shelf model) with parry3d, the projection of
//! candidates onto their supports, and the rapier3d settle test.
//!
//! Frames follow docs/architecture.md (REP-103, metres, z up). An object's proxy lives in its
//! *centred frame*: world axes, origin at the observed centroid `c`. A candidate transform `T` (the
//! transform contract: observed point `p` goes to `T·p`) therefore places the proxy at the
//! world pose `T ∘ translate(c)`: a centred-frame point `q` lands at `R q + (R c + t)`.
//!
//! parry3d/rapier3d use glam; the conversion happens once, in `geometry::convert`.

pub mod error;
pub mod check;
pub mod settle;
pub mod project;

pub use check::{check_candidate, check_candidates, CheckKind, CheckReport, Failure, ObjectCheck, Partner, SceneModel, Support};
pub use error::PhysicsError;
pub use settle::{settle_candidate, CandidateSettle, ObjectSettle};
pub use project::{rest_on_support, Projection};
