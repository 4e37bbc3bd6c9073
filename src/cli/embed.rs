//! `rearrange embed TEXT...`: Sentence-BERT (all-MiniLM-L6-v2) embeddings as JSON.

use super::CliError;
use crate::model::sentence::{SentenceEncoder, DEFAULT_MINILM_DIR};
use crate::plan::MAX_GOAL_BYTES;
use std::path::PathBuf;

/// Flags of `rearrange embed`.
#[derive(clap::Args, Debug)]
pub struct EmbedArgs {
    /// Texts to embed, one embedding each, in order.
    #[arg(required = true)]
    pub texts: Vec<String>,
    /// Folder with config.json, tokenizer.json and model.safetensors (scripts/fetch-models.sh).
    #[arg(long, default_value = DEFAULT_MINILM_DIR)]
    pub model_dir: PathBuf,
}

/// Prints `{"embeddings": [[...384 floats], ...]}`.
pub fn run(args: &EmbedArgs) -> Result<i32, CliError> {
    if let Some(long) = args.texts.iter().find(|t| t.len() > MAX_GOAL_BYTES) {
        return Err(CliError::input(format!("text of {} bytes is longer than the limit of {MAX_GOAL_BYTES} bytes", long.len())));
    }
    let encoder = SentenceEncoder::load(&args.model_dir).map_err(CliError::input)?;
    let texts: Vec<&str> = args.texts.iter().map(|s| s.as_str()).collect();
    let embeddings = encoder.encode(&texts).map_err(CliError::input)?;
    let json = serde_json::to_string(&serde_json::json!({ "embeddings": embeddings })).map_err(CliError::input)?;
    println!("{json}");
    Ok(0)
}
