//! `rearrange average-weights A/model.bpk B/model.bpk ... --out DIR`: one model whose weights
//! are the mean of several fine-tunes of one base (`model::io::average_weights`).

use super::CliError;
use crate::model::io::{average_weights, save_model};
use std::path::PathBuf;

/// Arguments of `rearrange average-weights`.
#[derive(clap::Args, Debug)]
pub struct AverageArgs {
    /// Weights files (`model.bpk`, each with its `model.json` beside it) to average; all must
    /// share one config, e.g. fine-tunes of one base model.
    #[arg(required = true, num_args = 2..)]
    pub models: Vec<PathBuf>,
    /// Output folder for the averaged weights (`model.bpk` and `model.json`).
    #[arg(long)]
    pub out: PathBuf,
}

/// Averages the weights and writes them with their config.
pub fn run(args: &AverageArgs) -> Result<i32, CliError> {
    let (model, config) = average_weights(&args.models).map_err(CliError::input)?;
    std::fs::create_dir_all(&args.out).map_err(|e| CliError::input(format!("{}: {e}", args.out.display())))?;
    let path = args.out.join("model.bpk");
    save_model(&model, &config, &path).map_err(CliError::input)?;
    println!("averaged {} models into {}", args.models.len(), path.display());
    Ok(0)
}
