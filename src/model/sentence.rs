//! The Sentence-BERT encoder: Hugging Face tokenizer + [`MiniLm`] + mean pooling, loaded from a
//! folder holding `config.json`, `tokenizer.json` and `model.safetensors`
//! (`scripts/fetch-models.sh` puts all-MiniLM-L6-v2 in the user cache, where
//! [`DEFAULT_MINILM_DIR`] is looked up: [`crate::shipped`]).
//!
//! Tokenisation matches sentence-transformers: `[CLS] … [SEP]`, truncated to
//! [`MAX_SEQUENCE_TOKENS`], padded to the longest sentence of the batch.

use super::minilm::{MiniLm, MiniLmConfig};
use burn::prelude::*;
use burn::store::{PyTorchToBurnAdapter, SafetensorsStore};
use std::path::{Path, PathBuf};
use tokenizers::{PaddingParams, PaddingStrategy, Tokenizer, TruncationParams};

/// The encoder's shipped name: `models/minilm`, found in the user cache (`minilm/` of
/// [`crate::shipped::user_cache`], where `scripts/fetch-models.sh` puts it) or the other
/// places of [`crate::shipped`].
pub const DEFAULT_MINILM_DIR: &str = "models/minilm";
/// Longest input in tokens (sentence-transformers' `max_seq_length` for all-MiniLM-L6-v2).
pub const MAX_SEQUENCE_TOKENS: usize = 256;
/// Sentences per forward pass in [`SentenceEncoder::encode`] (bounds padding waste and memory).
pub const ENCODE_BATCH: usize = 32;
/// Files the encoder folder must hold.
pub const MINILM_FILES: [&str; 3] = ["config.json", "tokenizer.json", "model.safetensors"];

/// Errors of loading or running the sentence encoder.
#[derive(Debug, thiserror::Error)]
pub enum SentenceError {
    /// The encoder's files are not there.
    #[error("sentence encoder file {} not found ({}); scripts/fetch-models.sh downloads all-MiniLM-L6-v2 into the user cache ($XDG_CACHE_HOME/rearrange/minilm, else ~/.cache/rearrange/minilm)", .0.display(), crate::shipped::looked_in(.0))]
    Missing(PathBuf),
    /// `config.json` cannot be read or is unusable.
    #[error("sentence encoder config {}: {reason}", path.display())]
    Config {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// `tokenizer.json` cannot be loaded, or a text cannot be tokenised.
    #[error("tokenizer {}: {reason}", path.display())]
    Tokenizer {
        /// The file.
        path: PathBuf,
        /// What the tokenizers crate reported.
        reason: String,
    },
    /// `model.safetensors` is corrupt or does not fit the config.
    #[error("sentence encoder weights {}: {reason}", path.display())]
    Weights {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
}

/// all-MiniLM-L6-v2 ready to embed text: 384-d unit vectors, cosine = dot product.
pub struct SentenceEncoder {
    tokenizer: Tokenizer,
    model: MiniLm,
    config: MiniLmConfig,
    device: Device,
    tokenizer_path: PathBuf,
}

impl std::fmt::Debug for SentenceEncoder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SentenceEncoder").field("config", &self.config).field("tokenizer", &self.tokenizer_path).finish()
    }
}

fn missing_or(path: &Path) -> Result<(), SentenceError> {
    if path.is_file() { Ok(()) } else { Err(SentenceError::Missing(path.to_path_buf())) }
}

impl SentenceEncoder {
    /// Loads the encoder from `dir` on the CPU (Flex) device.
    pub fn load(dir: &Path) -> Result<SentenceEncoder, SentenceError> {
        SentenceEncoder::load_on(dir, &Device::flex())
    }

    /// The encoder of `dir`, loaded once per process and shared afterwards (the weights are
    /// 91 MB and take about a second to read; an evaluation plans hundreds of goals). A failed
    /// load is not cached, so fetching the files later in the same process works.
    pub fn load_shared(dir: &Path) -> Result<std::sync::Arc<SentenceEncoder>, SentenceError> {
        use std::collections::HashMap;
        use std::sync::{Arc, Mutex, OnceLock};
        static CACHE: OnceLock<Mutex<HashMap<PathBuf, Arc<SentenceEncoder>>>> = OnceLock::new();
        let dir = &crate::shipped::locate(dir);
        let key = dir.canonicalize().unwrap_or_else(|_| dir.to_path_buf());
        let cache = CACHE.get_or_init(|| Mutex::new(HashMap::new()));
        if let Some(enc) = cache.lock().ok().and_then(|c| c.get(&key).cloned()) {
            return Ok(enc);
        }
        let enc = Arc::new(SentenceEncoder::load(dir)?);
        if let Ok(mut c) = cache.lock() {
            c.insert(key, enc.clone());
        }
        Ok(enc)
    }

    /// Loads the encoder from `dir` on `device`.
    /// A folder under `models/` that does not exist as given is looked up like every shipped
    /// file ([`crate::shipped`]; `scripts/fetch-models.sh` puts it in the user cache).
    pub fn load_on(dir: &Path, device: &Device) -> Result<SentenceEncoder, SentenceError> {
        let dir = &crate::shipped::locate(dir);
        let [config_file, tokenizer_file, weights_file] = MINILM_FILES.map(|f| dir.join(f));
        for p in [&config_file, &tokenizer_file, &weights_file] {
            missing_or(p)?;
        }
        let text = std::fs::read_to_string(&config_file).map_err(|e| SentenceError::Config { path: config_file.clone(), reason: e.to_string() })?;
        let config: MiniLmConfig = serde_json::from_str(&text).map_err(|e| SentenceError::Config { path: config_file.clone(), reason: e.to_string() })?;
        config.validate().map_err(|reason| SentenceError::Config { path: config_file.clone(), reason })?;

        let tok_err = |reason: String| SentenceError::Tokenizer { path: tokenizer_file.clone(), reason };
        let mut tokenizer = Tokenizer::from_file(&tokenizer_file).map_err(|e| tok_err(e.to_string()))?;
        let max_length = MAX_SEQUENCE_TOKENS.min(config.max_position_embeddings);
        tokenizer
            .with_truncation(Some(TruncationParams { max_length, ..TruncationParams::default() }))
            .map_err(|e| tok_err(e.to_string()))?;
        tokenizer.with_padding(Some(PaddingParams { strategy: PaddingStrategy::BatchLongest, ..PaddingParams::default() }));
        let vocab = tokenizer.get_vocab_size(true);
        if vocab > config.vocab_size {
            return Err(tok_err(format!("its vocabulary of {vocab} tokens does not fit the model's {} embeddings", config.vocab_size)));
        }

        let model = load_weights(MiniLm::new(&config, device), &weights_file)?;
        Ok(SentenceEncoder { tokenizer, model, config, device: device.clone(), tokenizer_path: tokenizer_file })
    }

    /// Embedding width (384 for MiniLM).
    pub fn dimension(&self) -> usize {
        self.config.hidden_size
    }

    /// Unit embeddings of `texts`, one row per text, in order.
    pub fn encode(&self, texts: &[&str]) -> Result<Vec<Vec<f32>>, SentenceError> {
        let mut out = Vec::with_capacity(texts.len());
        for chunk in texts.chunks(ENCODE_BATCH) {
            out.extend(self.encode_batch(chunk)?);
        }
        Ok(out)
    }

    /// Unit embedding of one text.
    pub fn encode_one(&self, text: &str) -> Result<Vec<f32>, SentenceError> {
        let mut rows = self.encode(&[text])?;
        rows.pop().ok_or_else(|| SentenceError::Tokenizer { path: self.tokenizer_path.clone(), reason: "no embedding produced".into() })
    }

    fn encode_batch(&self, texts: &[&str]) -> Result<Vec<Vec<f32>>, SentenceError> {
        if texts.is_empty() {
            return Ok(Vec::new());
        }
        let encodings = self
            .tokenizer
            .encode_batch(texts.to_vec(), true)
            .map_err(|e| SentenceError::Tokenizer { path: self.tokenizer_path.clone(), reason: e.to_string() })?;
        let len = encodings.iter().map(|e| e.len()).max().unwrap_or(0).max(1);
        let mut ids = Vec::with_capacity(texts.len() * len);
        let mut mask = Vec::with_capacity(texts.len() * len);
        for e in &encodings {
            for i in 0..len {
                ids.push(e.get_ids().get(i).map_or(0, |&t| t as i64));
                mask.push(e.get_attention_mask().get(i).map_or(0.0, |&m| m as f32));
            }
        }
        let ids = Tensor::<2, Int>::from_data(TensorData::new(ids, [texts.len(), len]), &self.device);
        let mask = Tensor::<2>::from_data(TensorData::new(mask, [texts.len(), len]), &self.device);
        let flat: Vec<f32> = self.model.embed(ids, mask).into_data().iter::<f32>().collect();
        Ok(flat.chunks(self.dimension()).map(|c| c.to_vec()).collect())
    }
}

/// Loads Hugging Face BERT weights into `model`: `LayerNorm` -> `layer_norm`,
/// `attention.self` -> `attention.self_attn`, PyTorch `[out, in]` linear weights transposed;
/// the checkpoint's pooler and `position_ids` are unused.
fn load_weights(model: MiniLm, path: &Path) -> Result<MiniLm, SentenceError> {
    let err = |reason: String| SentenceError::Weights { path: path.to_path_buf(), reason };
    let mut store = SafetensorsStore::from_file(path)
        .with_from_adapter(PyTorchToBurnAdapter)
        .with_key_remapping(r"\.LayerNorm\.", ".layer_norm.")
        .with_key_remapping(r"\.attention\.self\.", ".attention.self_attn.");
    let (model, result) = super::io::load_catching_panics(model, &mut store).ok_or_else(|| err("reader panicked (corrupt file)".into()))?;
    match result {
        Ok(applied) if applied.errors.is_empty() && applied.missing.is_empty() => Ok(model),
        Ok(applied) => Err(err(format!("{applied}"))),
        Err(e) => Err(err(e.to_string())),
    }
}

pub use crate::language::grounding::cosine;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_folder_names_the_fetch_script() {
        let dir = tempfile::tempdir().unwrap();
        let err = SentenceEncoder::load(dir.path()).unwrap_err();
        assert!(matches!(err, SentenceError::Missing(_)));
        assert!(err.to_string().contains("scripts/fetch-models.sh"), "{err}");
    }

    #[test]
    fn broken_files_are_typed_errors() {
        let dir = tempfile::tempdir().unwrap();
        for f in MINILM_FILES {
            std::fs::write(dir.path().join(f), "not what it should be").unwrap();
        }
        assert!(matches!(SentenceEncoder::load(dir.path()).unwrap_err(), SentenceError::Config { .. }));
        let cfg = r#"{"vocab_size":64,"hidden_size":32,"num_hidden_layers":2,"num_attention_heads":4,"intermediate_size":64,"max_position_embeddings":32,"type_vocab_size":2,"layer_norm_eps":1e-12}"#;
        std::fs::write(dir.path().join("config.json"), cfg).unwrap();
        assert!(matches!(SentenceEncoder::load(dir.path()).unwrap_err(), SentenceError::Tokenizer { .. }));
    }

    #[test]
    fn cosine_of_parallel_orthogonal_and_zero_vectors() {
        assert!((cosine(&[1.0, 2.0], &[2.0, 4.0]) - 1.0).abs() < 1e-6);
        assert!(cosine(&[1.0, 0.0], &[0.0, 3.0]).abs() < 1e-6);
        assert_eq!(cosine(&[0.0, 0.0], &[1.0, 0.0]), 0.0);
    }
}

/// Phrase grounding (`language::grounding`) embeds with the sentence encoder.
impl crate::language::grounding::TextEmbedder for SentenceEncoder {
    fn embed(&self, texts: &[&str]) -> Result<Vec<Vec<f32>>, String> {
        self.encode(texts).map_err(|e| e.to_string())
    }
}
