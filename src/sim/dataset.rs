//! Training examples: the data the pose model learns from (written by `gen-data`).
//!
//! An example holds the environment cloud, each object's cloud as observed in an initial
//! arrangement, and the object's target pose in a second valid arrangement. The target is
//! expressed by the DESIGN.md transform contract relative to the observed centred cloud:
//! target points = `target_rotation · (p - centroid(p)) + target_center`.

use crate::geometry::Point;
use nalgebra::Rotation3;

/// One object of a training example.
#[derive(Clone, Debug, PartialEq)]
pub struct ExampleObject {
    /// Catalog name (e.g. `mustard_bottle`).
    pub label: String,
    /// Observed cloud in the world frame (initial arrangement, single view).
    pub points: Vec<Point>,
    /// Rotation applied to the centred observed cloud to reach the target arrangement.
    pub target_rotation: Rotation3<f32>,
    /// Where the observed centroid lands in the target arrangement (world frame).
    pub target_center: Point,
    /// Moved objects are generated; fixed objects keep their pose (rotation = I, centre = centroid).
    pub moved: bool,
}

/// One training scene.
#[derive(Clone, Debug, PartialEq)]
pub struct Example {
    /// Generator seed of the scene (train/validation split is by seed).
    pub seed: u64,
    /// Environment (shelf) cloud, world frame.
    pub env_points: Vec<Point>,
    /// 1-8 objects.
    pub objects: Vec<ExampleObject>,
}
