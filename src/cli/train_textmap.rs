//! `rearrange train-textmap`: trains ψ (poses -> Sentence-BERT space) for `--guidance sbert`.

use super::CliError;
use crate::model::sentence::{SentenceEncoder, DEFAULT_MINILM_DIR};
use crate::dataset::{read_examples, TRAIN_FILE, VAL_FILE};
use crate::textmap::{train_text_map, TextMapConfig, TextMapTrainConfig, DEFAULT_TEXTMAP_DIR};
use std::path::PathBuf;

/// Name recorded in the text-map config for the MiniLM targets.
pub const MINILM_NAME: &str = "sentence-transformers/all-MiniLM-L6-v2";

/// Flags of `rearrange train-textmap`.
#[derive(clap::Args, Debug)]
pub struct TrainTextMapArgs {
    /// Dataset folder holding train.bin and val.bin (from `rearrange gen-data`).
    #[arg(long)]
    pub data: PathBuf,
    /// Output folder (textmap.bpk + textmap.json, report.json, loss.csv).
    #[arg(long, default_value = DEFAULT_TEXTMAP_DIR)]
    pub out: PathBuf,
    /// Sentence encoder folder (scripts/fetch-models.sh).
    #[arg(long, default_value = DEFAULT_MINILM_DIR)]
    pub model_dir: PathBuf,
    /// Wall-clock budget.
    #[arg(long, default_value_t = 10.0)]
    pub minutes: f64,
    /// Hard cap on optimiser steps.
    #[arg(long)]
    pub max_steps: Option<usize>,
    /// Use at most this many training scenes.
    #[arg(long)]
    pub limit: Option<usize>,
    /// Use at most this many validation scenes.
    #[arg(long, default_value_t = 1000)]
    pub val_limit: usize,
    /// Weight of the InfoNCE term added to the MSE (0 = MSE only).
    #[arg(long, default_value_t = 0.0)]
    pub contrastive: f64,
    /// Use the tiny architecture (seconds to train; for smoke tests only).
    #[arg(long)]
    pub tiny: bool,
    /// Seed of every random choice.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

/// Trains and prints the validation figures.
pub fn run(args: &TrainTextMapArgs) -> Result<i32, CliError> {
    let encoder = SentenceEncoder::load(&args.model_dir).map_err(CliError::input)?;
    let read = |name: &str| {
        let path = args.data.join(name);
        read_examples(&path).map_err(|e| CliError::input(format!("{}: {e}", path.display())))
    };
    let mut train_set = read(TRAIN_FILE)?;
    let mut val_set = read(VAL_FILE)?;
    if let Some(n) = args.limit {
        train_set.truncate(n);
    }
    val_set.truncate(args.val_limit);
    let dim = encoder.dimension();
    let model = if args.tiny { TextMapConfig { embedder: MINILM_NAME.into(), ..TextMapConfig::tiny(dim) } } else { TextMapConfig::default_for(dim, MINILM_NAME) };
    let mut config = TextMapTrainConfig::new(model);
    config.minutes = args.minutes;
    config.max_steps = args.max_steps;
    config.contrastive_weight = args.contrastive;
    config.seed = args.seed;
    let report = train_text_map(&config, &train_set, &val_set, &encoder, &args.out).map_err(CliError::input)?;
    let v = &report.validation;
    println!(
        "trained ψ: {} steps in {:.0} s on {} scenes ({} descriptions embedded in {:.0} s)",
        report.steps, report.train_seconds, report.train_scenes, report.unique_descriptions, report.embed_seconds
    );
    println!(
        "validation on {} scenes: cosine {:.3}, contrast accuracy {:.1}% over {} pairs (SBERT cosine true vs contrast {:.3}), retrieval top-1 {:.1}% top-5 {:.1}% (pools of {})",
        v.scenes,
        v.cosine,
        100.0 * v.contrast_accuracy,
        v.contrast_pairs,
        v.text_cosine_true_vs_contrast,
        100.0 * v.retrieval_top1,
        100.0 * v.retrieval_top5,
        crate::textmap::train::RETRIEVAL_POOL
    );
    println!("wrote {}", args.out.display());
    Ok(0)
}
