//! Label sidecars: segment names for a PLY whose header has none (exports of Open3D-, ScanNet-
//! and Replica-style tools carry instance ids but no names). `NAME.labels.json` beside
//! `NAME.ply`: `{"segments": {"1": "mug", "2": "bowl"}, "env": [0]}`.

use super::{Scene, SceneError};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The label sidecar of a scene file: `shelf.ply` → `shelf.labels.json`.
pub fn sidecar_path(ply: &Path) -> PathBuf {
    ply.with_extension("labels.json")
}

/// Segment names and environment ids read from a sidecar.
#[derive(Clone, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LabelSidecar {
    /// Label per object segment id (keys are the ids as strings).
    #[serde(default)]
    pub segments: BTreeMap<String, String>,
    /// Segment ids of the environment (shelf).
    #[serde(default)]
    pub env: Vec<u32>,
}

impl LabelSidecar {
    /// Reads and checks a sidecar (every key a segment id, every label non-empty).
    pub fn read(path: &Path) -> Result<LabelSidecar, SceneError> {
        let err = |reason: String| SceneError::Sidecar { path: path.display().to_string(), reason };
        let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
        let sidecar: LabelSidecar = serde_json::from_str(&text).map_err(|e| err(e.to_string()))?;
        for (id, label) in &sidecar.segments {
            id.parse::<u32>().map_err(|_| err(format!("key {id:?} is not a segment id")))?;
            if label.trim().is_empty() || label.contains(char::is_whitespace) {
                return Err(err(format!("segment {id}: label {label:?} must be one word (snake_case)")));
            }
        }
        Ok(sidecar)
    }

    /// Names `scene`'s segments and marks its environment; ids the sidecar names that the
    /// cloud lacks, and segments it leaves unnamed, become warnings.
    pub fn apply(&self, scene: &mut Scene) {
        scene.warnings.retain(|w| !w.contains("no `comment segment` line"));
        for s in scene.segments.iter_mut() {
            s.is_env = self.env.contains(&s.id);
            match self.segments.get(&s.id.to_string()) {
                Some(label) => s.label = label.clone(),
                None if s.is_env => s.label = format!("env_{}", s.id),
                None => scene.warnings.push(format!("segment {} is not named in the label sidecar; naming it segment_{}", s.id, s.id)),
            }
        }
        for id in self.segments.keys().filter_map(|k| k.parse::<u32>().ok()).chain(self.env.iter().copied()) {
            if scene.by_id(id).is_none() {
                scene.warnings.push(format!("the label sidecar names segment {id}, which has no points"));
            }
        }
    }
}
