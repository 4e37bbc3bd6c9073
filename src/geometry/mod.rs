//! Project pose math (nalgebra, f32): 9-D pose vectors, rigid transforms, axis-aligned
//! bounds, support boards, footprint yaws and point-cloud sampling (farthest-point, random
//! subsets, k-nearest neighbours), 2-D convex polygons, and the one conversion to parry/rapier's
//! glam types (`convert`).

pub mod pose;
pub mod bounds;
pub mod support;
pub mod footprint;
pub mod pointcloud;
pub mod polygon;
pub(crate) mod convert;

pub use bounds::Aabb;
pub use support::Board;
pub use pose::{gram_schmidt, Pose9};

/// A 3-D point in the world frame (REP-103, metres).
pub type Point = nalgebra::Point3<f32>;
/// A 3-D vector in the world frame.
pub type Vec3 = nalgebra::Vector3<f32>;
/// A rigid transform (rotation + translation).
pub type Iso = nalgebra::Isometry3<f32>;
