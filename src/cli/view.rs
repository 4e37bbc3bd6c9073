//! `rearrange view FILE.ply [--truth] [--rerun FILE.rrd] [--rerun-spawn]`.

use super::CliError;
use crate::scene::read_ply;
use crate::sim::truth::Truth;
use crate::viz::{record_scene, Target};
use std::path::PathBuf;

/// Flags of `view`.
#[derive(clap::Args, Debug)]
pub struct ViewArgs {
    /// Scene PLY file.
    pub file: PathBuf,
    /// Also log the true shelf, meshes and camera from NAME.truth.json beside NAME.ply.
    #[arg(long)]
    pub truth: bool,
    /// Save the recording to FILE.rrd instead of spawning a viewer.
    #[arg(long, value_name = "FILE.rrd")]
    pub rerun: Option<PathBuf>,
    /// Stream to a `rerun` viewer spawned from PATH (the default when --rerun is absent).
    #[arg(long)]
    pub rerun_spawn: bool,
}

/// Logs the scene to the viewer or file.
pub fn run(args: &ViewArgs) -> Result<i32, CliError> {
    let target = Target { file: args.rerun.clone(), spawn: args.rerun_spawn || args.rerun.is_none() };
    target.check().map_err(super::viz_error)?;
    let scene = read_ply(&args.file).map_err(|e| CliError::input(format!("{}: {e}", args.file.display())))?;
    for w in &scene.warnings {
        eprintln!("warning: {w}");
    }
    let truth = if args.truth {
        let path = args.file.with_extension("truth.json");
        Some(Truth::read_json(&path).map_err(|e| CliError::input(format!("{}: {e}", path.display())))?)
    } else {
        None
    };
    record_scene(&target, &scene, truth.as_ref()).map_err(CliError::input)?;
    if let Some(f) = &args.rerun {
        println!("wrote {}", f.display());
    }
    Ok(0)
}
