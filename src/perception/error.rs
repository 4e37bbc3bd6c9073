//! Typed errors of perception.

use thiserror::Error;

/// What can go wrong while building the shelf model and the objects' collision proxies.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum PerceptionError {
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
}
