//! Segmented single-view scenes: the `Scene` type and its PLY form (docs/formats.md "Scene PLY").

mod ply;
mod sidecar;

pub use ply::{ply_bytes, read_ply, read_ply_bytes, write_ply, PlyEncoding, SEGMENT_PROPERTIES};
pub use sidecar::{sidecar_path, LabelSidecar};

use crate::geometry::{Aabb, Point};
use thiserror::Error;

/// Fewest points an object segment may have for the planner to build a proxy from it.
pub const MIN_OBJECT_POINTS: usize = 20;

/// One segment of the cloud: an object to plan for or a piece of the environment.
#[derive(Clone, Debug, PartialEq)]
pub struct Segment {
    /// Integer id stored per vertex in the PLY `segment` property.
    pub id: u32,
    /// snake_case label, e.g. `mustard_bottle`; `segment_<id>` when the file names none.
    pub label: String,
    /// Environment (shelf) rather than a movable object.
    pub is_env: bool,
    /// Points in the world frame, metres.
    pub points: Vec<Point>,
    /// Per-point colours, when the file has them.
    pub colors: Option<Vec<[u8; 3]>>,
}

impl Segment {
    /// Axis-aligned bounds of the segment's points.
    pub fn bounds(&self) -> Option<Aabb> {
        Aabb::from_points(&self.points)
    }

    /// Mean of the segment's points (origin when empty).
    pub fn centroid(&self) -> Point {
        if self.points.is_empty() {
            return Point::origin();
        }
        let sum = self.points.iter().fold(nalgebra::Vector3::zeros(), |a, p| a + p.coords);
        Point::from(sum / self.points.len() as f32)
    }
}

/// A segmented scene: environment segments, object segments and the camera position.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Scene {
    /// All segments, in ascending id order.
    pub segments: Vec<Segment>,
    /// Camera (viewpoint) position in the world frame, when known.
    pub camera: Option<Point>,
    /// Non-fatal problems found while reading (e.g. unnamed segment ids).
    pub warnings: Vec<String>,
}

impl Scene {
    /// Object (movable) segments.
    pub fn objects(&self) -> impl Iterator<Item = &Segment> {
        self.segments.iter().filter(|s| !s.is_env)
    }

    /// Environment segments.
    pub fn env(&self) -> impl Iterator<Item = &Segment> {
        self.segments.iter().filter(|s| s.is_env)
    }

    /// All environment points, concatenated.
    pub fn env_points(&self) -> Vec<Point> {
        self.env().flat_map(|s| s.points.iter().copied()).collect()
    }

    /// The segment with this label.
    pub fn by_label(&self, label: &str) -> Option<&Segment> {
        self.segments.iter().find(|s| s.label == label)
    }

    /// The segment with this id.
    pub fn by_id(&self, id: u32) -> Option<&Segment> {
        self.segments.iter().find(|s| s.id == id)
    }

    /// The centroid of segment `id` (the origin when there is none): the observed centre a
    /// plan's transform moves.
    pub fn centroid_of(&self, id: u32) -> Point {
        self.by_id(id).map_or_else(Point::origin, Segment::centroid)
    }

    /// The scene with every object label unique: the second and later object segments
    /// sharing a label (in id order) become `<label>_2`, `<label>_3`, ... (the first free
    /// suffix), each with a warning. A goal then names one by that label or by what tells it
    /// apart ("the red mug", "the left can", [`crate::language`]).
    pub fn with_unique_labels(mut self) -> Scene {
        let mut taken: std::collections::HashSet<String> = self.segments.iter().map(|s| s.label.clone()).collect();
        let mut seen = std::collections::HashSet::new();
        let mut warnings = Vec::new();
        for s in self.segments.iter_mut().filter(|s| !s.is_env) {
            if seen.insert(s.label.clone()) {
                continue;
            }
            let label = (2..).map(|k| format!("{}_{k}", s.label)).find(|l| !taken.contains(l)).unwrap_or_default();
            warnings.push(format!("segment {} is labelled `{}` like an earlier segment; reading it as `{label}`", s.id, s.label));
            taken.insert(label.clone());
            seen.insert(label.clone());
            s.label = label;
        }
        self.warnings.extend(warnings);
        self
    }

    /// The scene moved rigidly by `iso`: every point and the camera.
    pub fn transformed(&self, iso: &crate::geometry::Iso) -> Scene {
        let mut out = self.clone();
        for s in &mut out.segments {
            for p in &mut s.points {
                *p = iso * *p;
            }
        }
        out.camera = self.camera.map(|c| iso * c);
        out
    }

    /// Labels of the object segments, for error messages.
    pub fn object_labels(&self) -> Vec<String> {
        self.objects().map(|s| s.label.clone()).collect()
    }

    /// Checks the planner's requirements: an env segment, unique labels, enough object points.
    pub fn validate(&self) -> Result<(), SceneError> {
        if self.env().next().is_none() {
            return Err(SceneError::NoEnvironment);
        }
        let mut seen = std::collections::HashSet::new();
        for s in &self.segments {
            if !seen.insert(s.label.as_str()) {
                return Err(SceneError::DuplicateLabel(s.label.clone()));
            }
        }
        for s in self.objects() {
            if s.points.len() < MIN_OBJECT_POINTS {
                return Err(SceneError::TooFewPoints {
                    label: s.label.clone(),
                    count: s.points.len(),
                    min: MIN_OBJECT_POINTS,
                });
            }
        }
        Ok(())
    }
}

/// What can be wrong with a scene file or its contents.
#[derive(Debug, Error)]
pub enum SceneError {
    #[error("cannot read {path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("not a PLY file (first line is not `ply`)")]
    NotPly,
    #[error("bad PLY header: {0}")]
    Header(String),
    #[error("PLY has no per-point segment property (required: an integer vertex property named one of segment, instance, instance_id, label, objectId)")]
    MissingSegment,
    #[error("label sidecar {path}: {reason}")]
    Sidecar { path: String, reason: String },
    #[error("PLY vertex {property} property missing (required: float x, y, z)")]
    MissingCoordinate { property: &'static str },
    #[error("PLY body ends early: header declares {declared} vertices, found {found}")]
    VertexCount { declared: usize, found: usize },
    #[error("PLY body has data after the {declared} declared vertices (vertex count does not match)")]
    TrailingData { declared: usize },
    #[error("PLY vertex {index}: {what}")]
    BadValue { index: usize, what: String },
    #[error("PLY vertex {index}: non-finite coordinate ({value})")]
    NonFinite { index: usize, value: String },
    #[error("duplicate segment label `{0}`")]
    DuplicateLabel(String),
    #[error("scene has no environment segment (mark shelf segments with `comment segment <id> <label> env`)")]
    NoEnvironment,
    #[error("object segment `{label}` has {count} points; at least {min} are needed to plan with it")]
    TooFewPoints { label: String, count: usize, min: usize },
}

/// Writes `bytes` to `path` through a temporary file in the same folder and a rename, so a
/// failure never leaves a partial output file.
pub fn write_atomically(path: &std::path::Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write;
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => std::path::PathBuf::from("."),
    };
    let name = path.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_else(|| "out".into());
    let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}
