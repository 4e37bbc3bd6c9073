//! `cargo install --path .` gives a binary that plans from any directory: installed into a
//! temporary root (with this build's target directory, so only the binary is linked again) and
//! run from a temporary working directory that has no `models/`.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The target directory this test was built in (`<target>/release/rearrange`).
fn target_dir() -> PathBuf {
    Path::new(env!("CARGO_BIN_EXE_rearrange")).parent().and_then(Path::parent).unwrap().to_path_buf()
}

#[test]
fn an_installed_binary_plans_from_any_directory_and_says_where_it_looked() {
    let root = tempfile::tempdir().unwrap();
    let work = tempfile::tempdir().unwrap();
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let install = Command::new(cargo)
        .args(["install", "--path", env!("CARGO_MANIFEST_DIR"), "--root"])
        .arg(root.path())
        .args(["--locked", "--quiet", "--no-track"])
        .env("CARGO_TARGET_DIR", target_dir())
        .output()
        .unwrap();
    assert!(install.status.success(), "cargo install: {}", String::from_utf8_lossy(&install.stderr));
    let bin = root.path().join("bin").join("rearrange");
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/shelf.ply");
    let run = |extra: &[&str]| {
        Command::new(&bin).current_dir(work.path()).env_remove("REARRANGE_MODELS").arg("--scene").arg(&scene).args(["--goal", "mustard left of can"]).args(extra).output().unwrap()
    };
    let plan = run(&["--json"]);
    assert_eq!(plan.status.code(), Some(0), "{}", String::from_utf8_lossy(&plan.stderr));
    let json: serde_json::Value = serde_json::from_slice(&plan.stdout).unwrap();
    assert_eq!(json["feasible"], true);
    // A model that is nowhere: the one-line error lists every place it looked.
    let missing = run(&["--model", "models/no-such-model/model.bpk"]);
    assert_eq!(missing.status.code(), Some(2));
    let err = String::from_utf8_lossy(&missing.stderr);
    assert!(err.contains("looked in") && err.contains(&root.path().join("bin/models/no-such-model").display().to_string()) && err.contains("REARRANGE_MODELS"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
}
