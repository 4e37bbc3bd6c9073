//! `rearrange parse --scene S --goal TEXT`: the goal's relations as JSON.

use super::CliError;
use crate::plan::parse_goal;
use crate::scene::read_ply;
use std::path::PathBuf;

/// Flags of `rearrange parse`.
#[derive(clap::Args, Debug)]
pub struct ParseArgs {
    /// Scene PLY whose object labels ground the goal's phrases.
    #[arg(long)]
    pub scene: PathBuf,
    /// Goal in English.
    #[arg(long)]
    pub goal: String,
}

/// Prints `{"relations": [...]}`.
pub fn run(args: &ParseArgs) -> Result<i32, CliError> {
    let scene = read_ply(&args.scene).map_err(|e| CliError::input(format!("{}: {e}", args.scene.display())))?;
    let goal = parse_goal(&scene, &args.goal).map_err(CliError::input)?;
    let json = serde_json::to_string_pretty(&goal).map_err(CliError::input)?;
    println!("{json}");
    Ok(0)
}
