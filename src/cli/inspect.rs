//! `rearrange inspect FILE.ply`.

use super::CliError;
use crate::scene::read_ply;
use std::path::Path;

/// Prints what the planner will see in a scene file.
pub fn run(file: &Path) -> Result<i32, CliError> {
    let scene = read_ply(file).map_err(|e| CliError::input(format!("{}: {e}", file.display())))?;
    for w in &scene.warnings {
        eprintln!("warning: {w}");
    }
    println!("{}", file.display());
    match scene.camera {
        Some(c) => println!("camera: ({:.3}, {:.3}, {:.3})", c.x, c.y, c.z),
        None => println!("camera: (not given)"),
    }
    println!("{:>4}  {:<24} {:<6} {:>8}  {:>22}", "id", "label", "kind", "points", "extents x*y*z (m)");
    for s in &scene.segments {
        let ext = s.bounds().map(|b| b.extents()).unwrap_or_default();
        println!(
            "{:>4}  {:<24} {:<6} {:>8}  {:>6.3} x {:>6.3} x {:>6.3}",
            s.id,
            s.label,
            if s.is_env { "env" } else { "object" },
            s.points.len(),
            ext.x,
            ext.y,
            ext.z
        );
    }
    if let Err(e) = scene.validate() {
        eprintln!("warning: the planner will refuse this scene: {e}");
    }
    Ok(0)
}
