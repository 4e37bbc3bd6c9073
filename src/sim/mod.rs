//! Simulated shelf scenes: object catalog, stable poses, procedural shelves, placement,
//! depth camera, ground-truth sidecars and training datasets.
//!
//! World frame as in DESIGN.md (REP-103: x into the shelf, y left, z up, metres). See
//! `shelf` for where the shelf stands and `camera` for where the camera looks from.

pub mod catalog;
pub mod dataset;
pub mod mesh;
pub mod place;
pub mod shelf;
pub mod stable;

pub use catalog::{catalog, lookup, CatalogObject};
pub use mesh::Mesh;

use crate::geometry::{Iso, Point, Vec3};
use parry3d::math::{Pose, Rotation, Vector};
use thiserror::Error;

/// What can go wrong while simulating scenes or reading/writing simulator files.
#[derive(Debug, Error)]
pub enum SimError {
    #[error("object count {requested} is out of range (1..={max})")]
    ObjectCount { requested: usize, max: usize },
    #[error("unknown catalog object `{0}`")]
    UnknownObject(String),
    #[error("could not place {objects} objects on the shelf after {attempts} attempts (seed {seed})")]
    PlacementFailed { objects: usize, attempts: usize, seed: u64 },
    #[error("cannot access {path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("{path}: not a rearrange dataset (bad magic)")]
    BadMagic { path: String },
    #[error("{path}: unsupported dataset version {version}")]
    BadVersion { path: String, version: u32 },
    #[error("{path}: corrupt dataset: {what}")]
    Corrupt { path: String, what: String },
    #[error("{path}: bad truth sidecar: {source}")]
    Json { path: String, source: serde_json::Error },
}

/// nalgebra point -> parry vector.
pub(crate) fn to_glam(p: &Point) -> Vector {
    Vector::new(p.x, p.y, p.z)
}

/// nalgebra vector -> parry vector.
pub(crate) fn vec_to_glam(v: &Vec3) -> Vector {
    Vector::new(v.x, v.y, v.z)
}

/// parry vector -> nalgebra point.
pub(crate) fn from_glam(v: Vector) -> Point {
    Point::new(v.x, v.y, v.z)
}

/// nalgebra isometry -> parry pose.
pub(crate) fn iso_to_pose(iso: &Iso) -> Pose {
    let q = iso.rotation.quaternion().coords;
    let t = iso.translation.vector;
    Pose::from_parts(Vector::new(t.x, t.y, t.z), Rotation::from_xyzw(q.x, q.y, q.z, q.w).normalize())
}

/// parry pose -> nalgebra isometry.
pub(crate) fn pose_to_iso(p: &Pose) -> Iso {
    let q = p.rotation;
    let uq = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q.w, q.x, q.y, q.z));
    Iso::from_parts(nalgebra::Translation3::new(p.translation.x, p.translation.y, p.translation.z), uq)
}
