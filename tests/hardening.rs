//! Bad input through the binary: every case gives one clear `error:` line, a documented exit
//! status (2 = bad input) and no output file; results do not depend on the thread count.

use std::path::PathBuf;
use std::process::{Command, Output};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn rearrange(args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_rearrange"));
    c.current_dir(root()).args(args);
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().unwrap()
}

/// Asserts exit status 2 and exactly one stderr line starting with `error:`.
fn assert_one_line_error(out: &Output, what: &str) -> String {
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert_eq!(out.status.code(), Some(2), "{what}: status {:?}, stderr {err}", out.status);
    let lines: Vec<&str> = err.lines().filter(|l| !l.starts_with("warning:")).collect();
    assert_eq!(lines.len(), 1, "{what}: {err}");
    assert!(lines[0].starts_with("error: "), "{what}: {err}");
    err
}

#[test]
fn bad_goals_are_one_line_errors() {
    let long = "mustard ".repeat(12_800); // 100 KiB (argv caps one argument at 128 KiB)
    for goal in ["", "   ", long.as_str(), "moutarde à gauche de la boîte", "xyzzy plugh", "left of", "mustard left of mustard", "mustard left of can and can left of mustard", "\u{7}\u{1b}[2J"] {
        let out = rearrange(&["--scene", "scenes/shelf.ply", "--goal", goal], &[]);
        let err = assert_one_line_error(&out, &format!("goal {:?}", goal.chars().take(40).collect::<String>()));
        assert!(err.len() < 2000, "error line too long for goal of {} bytes", goal.len());
    }
}

#[test]
fn bad_scene_files_are_one_line_errors() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("image.ply");
    std::fs::write(&png, b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR").unwrap();
    let missing = dir.path().join("missing.ply");
    for (path, what) in [(&png, "non-PLY"), (&missing, "missing")] {
        let out = rearrange(&["--scene", path.to_str().unwrap(), "--goal", "mustard left of can"], &[]);
        let err = assert_one_line_error(&out, what);
        assert!(err.contains(path.to_str().unwrap()), "{what}: {err}");
    }
}

#[test]
fn bad_weights_are_one_line_errors_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let real = root().join("models/pose-ddpm-prior/model.bpk");
    let bytes = std::fs::read(&real).unwrap();
    let config = std::fs::read(root().join("models/pose-ddpm-prior/model.json")).unwrap();
    // Truncated weights.
    let truncated = dir.path().join("truncated.bpk");
    std::fs::write(&truncated, &bytes[..bytes.len() / 3]).unwrap();
    std::fs::write(dir.path().join("truncated.json"), &config).unwrap();
    // Wrong architecture: the tiny configuration beside the real weights.
    let wrong = dir.path().join("wrong.bpk");
    std::fs::write(&wrong, &bytes).unwrap();
    let mut tiny: serde_json::Value = serde_json::from_slice(&config).unwrap();
    tiny["d_model"] = serde_json::json!(32);
    tiny["heads"] = serde_json::json!(2);
    std::fs::write(dir.path().join("wrong.json"), serde_json::to_vec(&tiny).unwrap()).unwrap();
    // Garbage.
    let garbage = dir.path().join("garbage.bpk");
    std::fs::write(&garbage, b"not a model at all").unwrap();
    std::fs::write(dir.path().join("garbage.json"), &config).unwrap();
    for path in [&truncated, &wrong, &garbage] {
        let out = rearrange(&["--scene", "scenes/shelf.ply", "--goal", "mustard left of can", "--model", path.to_str().unwrap()], &[]);
        let err = assert_one_line_error(&out, &path.display().to_string());
        assert!(err.contains(path.file_stem().unwrap().to_str().unwrap()), "{err}");
    }
}

#[test]
fn failed_runs_leave_no_output_file() {
    let dir = tempfile::tempdir().unwrap();
    let out_json = dir.path().join("plan.json");
    let out = rearrange(&["--scene", "scenes/shelf.ply", "--goal", "banana left of can", "--out", out_json.to_str().unwrap()], &[]);
    assert_one_line_error(&out, "unknown object");
    assert!(!out_json.exists());
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0, "temporary files left behind");
}

#[test]
fn same_json_for_one_and_two_threads() {
    let args = ["--scene", "scenes/five_objects.ply", "--goal", "mug left of mustard", "--json", "--samples", "8", "--seed", "3"];
    let strip = |o: &Output| {
        let mut v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap_or_else(|_| panic!("{}", String::from_utf8_lossy(&o.stderr)));
        v["timing_ms"] = serde_json::Value::Null;
        v.to_string()
    };
    let one = rearrange(&args, &[("RAYON_NUM_THREADS", "1")]);
    let two = rearrange(&args, &[("RAYON_NUM_THREADS", "2")]);
    assert_eq!(strip(&one), strip(&two));
}

#[test]
fn a_one_megabyte_goal_is_refused_by_the_library() {
    let scene = rearrange::scene::read_ply(root().join("scenes/shelf.ply")).unwrap();
    let goal = "mustard left of can and ".repeat(45_000);
    let err = rearrange::plan::parse_goal(&scene, &goal).unwrap_err().to_string();
    assert!(err.contains("at most 4096"), "{err}");
}

#[test]
fn a_closed_stdout_pipe_ends_the_program_without_a_panic() {
    use rearrange::scene::{write_ply, PlyEncoding, Scene, Segment};
    use std::io::Read;
    use std::process::Stdio;
    // A scene with 4000 one-point segments: `inspect` prints a line each, far more than a
    // pipe buffer holds, so the writer meets the closed pipe (`rearrange inspect x.ply | head -1`).
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("many.ply");
    let mut segments = vec![Segment { id: 0, label: "shelf".into(), is_env: true, points: vec![rearrange::geometry::Point::new(0.0, 0.0, 0.0)], colors: None }];
    for i in 1..4000u32 {
        segments.push(Segment { id: i, label: format!("thing_{i}"), is_env: false, points: vec![rearrange::geometry::Point::new(i as f32 * 1e-3, 0.0, 0.0)], colors: None });
    }
    write_ply(&path, &Scene { segments, camera: None, warnings: Vec::new() }, PlyEncoding::BinaryLittleEndian).unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_rearrange"))
        .args(["inspect", path.to_str().unwrap()])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = [0u8; 1];
    child.stdout.take().unwrap().read_exact(&mut first).unwrap(); // read one byte, then close
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "stderr: {stderr}");
}
