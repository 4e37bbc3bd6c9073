//! `rearrange parse --scene S --goal TEXT`: the goal's relations as JSON.

use super::CliError;
use crate::model::sentence::DEFAULT_MINILM_DIR;
use crate::perception::perceive;
use crate::plan::{check_levels, parse_goal_grounded};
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
    /// Sentence encoder folder used to ground phrases the rules do not know.
    #[arg(long, default_value = DEFAULT_MINILM_DIR)]
    pub sentence_encoder: PathBuf,
}

/// Prints `{"relations": [...], "fixed": [...]}` after checking that every board level the
/// goal names exists on the scene's shelf (both in the scene's shelf frame); phrases grounded by similarity are listed on stderr.
pub fn run(args: &ParseArgs) -> Result<i32, CliError> {
    let scene = read_ply(&args.scene).map_err(|e| CliError::input(format!("{}: {e}", args.scene.display())))?;
    // Grounded like a plan: in the shelf frame, where "the left mug" is the viewer's left.
    let frame = crate::perception::ShelfFrame::estimate(&scene, &Default::default()).map_err(|e| CliError::input(format!("{}: shelf frame: {e}", args.scene.display())))?;
    let scene = frame.scene(&scene);
    let grounded = parse_goal_grounded(&scene, &args.goal, &args.sentence_encoder).map_err(CliError::input)?;
    let shelf = perceive(&scene).map_err(|e| CliError::input(format!("{}: {e}", args.scene.display())))?;
    check_levels(&grounded.goal, shelf.env.boards.len()).map_err(CliError::input)?;
    for r in &grounded.resolutions {
        eprintln!("grounded {:?} as {} (similarity {:.2})", r.phrase, r.resolved, r.similarity);
    }
    let json = serde_json::to_string_pretty(&grounded.goal).map_err(CliError::input)?;
    println!("{json}");
    Ok(0)
}
