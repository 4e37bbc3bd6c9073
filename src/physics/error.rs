//! Typed errors of the physics module.

use thiserror::Error;

/// What can go wrong while checking or settling candidates (or perceiving their scene).
#[derive(Debug, Error, Clone, PartialEq)]
pub enum PhysicsError {
    /// The scene could not be perceived (no boards, too few points, ...).
    #[error(transparent)]
    Perception(#[from] crate::perception::PerceptionError),
    /// A moved-object id does not name an object segment of the scene.
    #[error("segment id {id} is not an object segment of the scene (objects: {known})")]
    UnknownSegment {
        /// The id asked for.
        id: u32,
        /// Comma-separated `id:label` list of the scene's objects.
        known: String,
    },
    /// The number of transforms does not match the moved objects.
    #[error("expected {expected} transforms (one per moved object), got {got}")]
    TransformCount {
        /// Moved objects.
        expected: usize,
        /// Transforms given.
        got: usize,
    },
    /// A transform is not a finite rigid motion.
    #[error("transform for `{label}` is not a finite rigid transform (rotation must be orthonormal, det +1)")]
    BadTransform {
        /// Segment label.
        label: String,
    },
    /// The settle simulation produced non-finite state.
    #[error("settle simulation diverged for object `{label}`")]
    SettleDiverged {
        /// Segment label.
        label: String,
    },
}
