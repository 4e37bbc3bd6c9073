//! The ground-truth sidecar of a generated scene (`NAME.truth.json`, schema in
//! docs/formats.md "Truth sidecar"): the shelf, the camera and every object's true pose and
//! mesh, so any outside tool can judge a plan against the real geometry.

use super::camera::Camera;
use super::shelf::ShelfBox;
use super::SimError;
use crate::geometry::Board;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Schema version written to `version`.
pub const TRUTH_VERSION: u32 = 1;

/// A mesh in the object frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TruthMesh {
    /// Vertex positions (m, object frame).
    pub vertices: Vec<[f32; 3]>,
    /// Triangles (vertex indices, counter-clockwise from outside).
    pub triangles: Vec<[u32; 3]>,
}

/// The shelf: its solid boxes and its support boards.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TruthShelf {
    /// Solid boxes (boards, side walls, back wall, top panel).
    pub boxes: Vec<ShelfBox>,
    /// Support boards, bottom first.
    pub boards: Vec<Board>,
}

/// An environment segment of the cloud.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TruthEnvSegment {
    /// Segment id in the PLY.
    pub segment: u32,
    /// Segment label.
    pub label: String,
}

/// One object: its segment, identity, mass, true pose and mesh.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TruthObject {
    /// Segment id in the PLY.
    pub segment: u32,
    /// Segment label (catalog name, `_2`, `_3`... for repeated objects).
    pub label: String,
    /// The shape's library id (`catalog::CatalogObject::shape_id`): the catalogue name for a
    /// scan, `procedural:<name>` for a procedural twin.
    pub catalog_name: String,
    /// Mass (kg).
    pub mass: f32,
    /// Index of the board it stands on (into `shelf.boards`).
    pub board: usize,
    /// World-from-object transform, 4x4 row-major (world = pose × local).
    pub pose: [[f32; 4]; 4],
    /// Mesh in the object frame.
    pub mesh: TruthMesh,
}

/// The whole sidecar.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Truth {
    /// Schema version (`TRUTH_VERSION`).
    pub version: u32,
    /// Generator seed.
    pub seed: u64,
    /// The shelf.
    pub shelf: TruthShelf,
    /// The camera that produced the cloud.
    pub camera: Camera,
    /// Environment segments.
    pub env_segments: Vec<TruthEnvSegment>,
    /// Objects, by ascending segment id.
    pub objects: Vec<TruthObject>,
}

impl Truth {
    /// Writes pretty JSON to `path` (through a temporary file, so no partial file is left).
    pub fn write_json(&self, path: impl AsRef<Path>) -> Result<(), SimError> {
        let path = path.as_ref();
        let text = serde_json::to_string(self).map_err(|source| SimError::Json { path: path.display().to_string(), source })?;
        crate::scene::write_atomically(path, text.as_bytes()).map_err(|source| SimError::Io { path: path.display().to_string(), source })
    }

    /// Reads a sidecar and checks its version.
    pub fn read_json(path: impl AsRef<Path>) -> Result<Truth, SimError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| SimError::Io { path: path.display().to_string(), source })?;
        let t: Truth = serde_json::from_str(&text).map_err(|source| SimError::Json { path: path.display().to_string(), source })?;
        if t.version != TRUTH_VERSION {
            return Err(SimError::BadVersion { path: path.display().to_string(), version: t.version });
        }
        Ok(t)
    }

    /// The object with this segment label.
    pub fn object(&self, label: &str) -> Option<&TruthObject> {
        self.objects.iter().find(|o| o.label == label)
    }
}
