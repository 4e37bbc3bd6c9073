//! Typed errors of the physics module.

use thiserror::Error;

/// What can go wrong while building proxies, the environment model, or checking/settling.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum PhysicsError {
    /// The environment segments hold no (finite) points.
    #[error("the scene's environment segments hold no finite points")]
    EmptyEnvironment,
    /// No horizontal support surface was found among the environment points.
    #[error("no shelf board (horizontal support surface) found in {points} environment points")]
    NoBoards {
        /// Number of environment points searched.
        points: usize,
    },
    /// An object segment has too few finite points for a proxy.
    #[error("object `{label}` has {count} finite points; at least {min} are needed for a collision proxy")]
    TooFewPoints {
        /// Segment label.
        label: String,
        /// Finite points found.
        count: usize,
        /// Points required.
        min: usize,
    },
    /// The completed cloud of an object has no 3-D convex hull (flat, collinear, ...).
    #[error("cannot build a convex collision proxy for object `{label}`: {reason}")]
    DegenerateHull {
        /// Segment label.
        label: String,
        /// Why the hull failed.
        reason: String,
    },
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
