//! The learned map ψ from object poses into a text-embedding space, and the guidance loss
//! built on it (`--guidance sbert`): `ℓ = 1 - cos(ψ(shapes, poses), SBERT(goal))`.
//!
//! - [`network`]: ψ itself (PointNet shape tokens + pose MLP, a small set transformer, mean
//!   pooling, a unit output of the embedder's width).
//! - [`data`]: training targets, English descriptions of relations true in dataset scenes.
//! - [`train`]: MSE (eq. 3.6) with an optional InfoNCE term, and validation metrics
//!   (contrast accuracy, retrieval).
//! - [`loss`]: the [`crate::guidance::GuidanceLoss`] of a scene and goal embedding.
//!
//! ψ does not know which text encoder made its targets: any
//! [`crate::language::grounding::TextEmbedder`] trains it, so a CLIP text tower can replace SBERT.

pub mod data;
pub mod loss;
pub mod network;
pub mod train;

pub use loss::TextGoalLoss;
pub use network::{TextMapConfig, TextMapper};
pub use train::{train_text_map, TextMapReport, TextMapTrainConfig, TEXTMAP_WEIGHTS_FILE};

use crate::model::io::{load_weights_into, config_path};
use crate::model::ModelError;
use burn::prelude::*;
use std::path::{Path, PathBuf};

/// Where the shipped ψ lives, relative to the repository root.
pub const DEFAULT_TEXTMAP_DIR: &str = "models/textmap-sbert";

/// Errors of training or loading ψ.
#[derive(Debug, thiserror::Error)]
pub enum TextMapError {
    /// Weights or config files (missing, corrupt, mismatched).
    #[error(transparent)]
    Model(#[from] ModelError),
    /// Unusable settings.
    #[error("invalid text-map config: {0}")]
    Config(String),
    /// The text encoder failed.
    #[error("text encoder: {0}")]
    Embed(String),
    /// Training produced a non-finite loss.
    #[error("text-map training diverged at step {step}")]
    Diverged {
        /// Step index.
        step: usize,
    },
    /// Reading or writing a file failed.
    #[error("i/o error on {}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
}

/// Loads ψ from a folder holding `textmap.bpk` and `textmap.json`, on `device`.
/// A folder under `models/` that does not exist as given is looked up like every shipped file
/// ([`crate::shipped`]).
pub fn load_text_map(dir: &Path, device: &Device) -> Result<(TextMapper, TextMapConfig), TextMapError> {
    let weights = crate::shipped::locate(dir).join(TEXTMAP_WEIGHTS_FILE);
    let cfg_file = config_path(&weights);
    if !weights.is_file() {
        return Err(ModelError::MissingFile(weights).into());
    }
    let text = std::fs::read_to_string(&cfg_file).map_err(|source| TextMapError::Io { path: cfg_file.clone(), source })?;
    let config: TextMapConfig = serde_json::from_str(&text).map_err(|e| ModelError::ConfigFile { path: cfg_file.clone(), reason: e.to_string() })?;
    config.validate().map_err(|reason| ModelError::ConfigFile { path: cfg_file, reason })?;
    let mapper = load_weights_into(TextMapper::new(&config, device), &weights)?;
    Ok((mapper, config))
}
