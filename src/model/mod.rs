//! Burn modules of the pose prior: PointNet object encoder, environment patch encoder and the
//! object-set transformer (see [`network`]), input preparation ([`scene`]), pose normalisation
//! ([`normalize`]), the [`SceneDenoiser`] binding used by samplers and guidance, weight I/O,
//! and the Sentence-BERT text encoder ([`minilm`], [`sentence`]).

pub mod bound;
pub mod config;
pub mod io;
pub mod minilm;
pub mod network;
pub mod normalize;
pub mod scene;
pub mod sentence;

pub use bound::SceneDenoiser;
pub use config::{InputFeatures, ModelConfig};
pub use io::{load_model, load_model_on, save_model};
pub use network::{PoseModel, SceneEncoding};
pub use normalize::PoseNormalizer;
pub use scene::{PreparedScene, SceneBatch};
pub use sentence::{SentenceEncoder, SentenceError};

use std::path::PathBuf;

/// Errors of the model module (inputs, configs and weight files).
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// A scene or cloud the model cannot use.
    #[error("invalid model input: {0}")]
    InvalidInput(String),
    /// An unusable model configuration.
    #[error("invalid model config: {0}")]
    Config(String),
    /// A weights or config file that does not exist.
    #[error("model file not found: {} ({})", .0.display(), crate::shipped::looked_in(.0))]
    MissingFile(PathBuf),
    /// A weights file that cannot be parsed (truncated, not burnpack, corrupt).
    #[error("weights file {} is corrupt or truncated: {reason}", path.display())]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What the reader reported.
        reason: String,
    },
    /// A weights file whose tensors do not fit the configured architecture.
    #[error("weights file {} does not match its config: {reason}", path.display())]
    Mismatch {
        /// The file.
        path: PathBuf,
        /// Which tensors differ.
        reason: String,
    },
    /// A config file that is not valid JSON for [`ModelConfig`].
    #[error("model config {} is invalid: {reason}", path.display())]
    ConfigFile {
        /// The file.
        path: PathBuf,
        /// The parse error.
        reason: String,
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
