//! Regression inputs of the fuzz targets (fuzz/, docs/fuzzing.md), replayed through the real
//! library on every test run.
//!
//! - every file in tests/fuzz_corpus/ply_reader/ goes through `scene::read_ply`, and a scene
//!   that reads is validated and must round-trip through `scene::ply_bytes` in all three
//!   encodings (same segments and camera);
//! - every file in tests/fuzz_corpus/goal_parser/ (bytes, lossily decoded as UTF-8, as the
//!   fuzz target does) goes through `plan::parse_goal`, the CLI's entry point, against a fixed
//!   scene; a goal that parses must name only scene objects, `arity()` of them per relation.
//!
//! `Ok` and `Err` are both fine; a panic, a hang (no answer within `LIMIT`) or a broken
//! property fails the test, naming the file. Files whose names start with `crash_`, `hang_`
//! or `roundtrip_` once failed; the others are coverage-diverse inputs of the fuzz corpora.

use rearrange::language::Goal;
use rearrange::plan::{parse_goal, PlanError};
use rearrange::scene::{ply_bytes, read_ply, read_ply_bytes, PlyEncoding, Scene, Segment};
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::Duration;

/// Longest time one input may take (unoptimised test build; every input is < 4 KB).
const LIMIT: Duration = Duration::from_secs(10);

/// The goal_parser fuzz target's scene: a shelf and these objects (fuzz/fuzz_targets/goal_parser.rs).
const LABELS: [&str; 11] = [
    "mustard_bottle",
    "tomato_soup_can",
    "cracker_box",
    "sugar_box",
    "banana",
    "mug",
    "potted_meat_can",
    "bleach_cleanser",
    "master_chef_can",
    "wood_block",
    "foam_brick",
];

fn corpus(target: &str) -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests").join("fuzz_corpus").join(target);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.expect("directory entry").path())
        .filter(|p| p.is_file() && !p.file_name().is_some_and(|n| n.to_string_lossy().starts_with('.')))
        .collect();
    files.sort();
    assert!(!files.is_empty(), "{} holds no regression inputs", dir.display());
    files
}

/// Runs `check` on its own thread: `Err` with the panic message if it panics, or if it gives
/// no answer within `LIMIT` (the thread is left behind; the test process ends it on exit).
fn guarded(check: impl FnOnce() -> Result<(), String> + Send + 'static) -> Result<(), String> {
    let (tx, rx) = mpsc::channel();
    let handle = std::thread::spawn(move || {
        let _ = tx.send(check());
    });
    match rx.recv_timeout(LIMIT) {
        Ok(result) => {
            let _ = handle.join();
            result
        }
        Err(mpsc::RecvTimeoutError::Timeout) => Err(format!("no answer within {LIMIT:?} (hang)")),
        Err(mpsc::RecvTimeoutError::Disconnected) => Err(match handle.join() {
            Err(payload) => {
                let msg = payload
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| payload.downcast_ref::<String>().cloned())
                    .unwrap_or_else(|| "(non-string panic payload)".into());
                format!("panicked: {msg}")
            }
            Ok(()) => "the check ended without a result".into(),
        }),
    }
}

fn check_ply(path: &Path) -> Result<(), String> {
    let Ok(scene) = read_ply(path) else {
        return Ok(());
    };
    let _ = scene.validate().map_err(|e| e.to_string());
    for s in &scene.segments {
        let _ = s.bounds();
        let _ = s.centroid();
    }
    for enc in [PlyEncoding::Ascii, PlyEncoding::BinaryLittleEndian, PlyEncoding::BinaryBigEndian] {
        let back = read_ply_bytes(&ply_bytes(&scene, enc))
            .map_err(|e| format!("{enc:?} round trip: the writer's output does not read back: {e}"))?;
        if back.segments != scene.segments || back.camera != scene.camera {
            return Err(format!("{enc:?} round trip changed the scene:\nread:  {scene:?}\nagain: {back:?}"));
        }
    }
    Ok(())
}

fn goal_scene() -> Scene {
    let mut segments = vec![Segment { id: 0, label: "shelf".into(), is_env: true, points: Vec::new(), colors: None }];
    for (i, label) in LABELS.iter().enumerate() {
        segments.push(Segment { id: i as u32 + 1, label: label.to_string(), is_env: false, points: Vec::new(), colors: None });
    }
    Scene { segments, camera: None, warnings: Vec::new() }
}

fn check_goal(bytes: &[u8]) -> Result<(), String> {
    let goal = String::from_utf8_lossy(bytes).into_owned();
    let scene = goal_scene();
    let parsed: Result<Goal, PlanError> = parse_goal(&scene, &goal);
    match parsed {
        Ok(g) => {
            let labels = scene.object_labels();
            for r in &g.relations {
                if r.args.len() != r.relation.arity() {
                    return Err(format!("{r:?} has {} arguments, not {}", r.args.len(), r.relation.arity()));
                }
                if let Some(a) = r.args.iter().find(|a| !labels.contains(a)) {
                    return Err(format!("{r:?} names `{a}`, which is not a scene object"));
                }
            }
        }
        Err(e) => {
            let _ = e.to_string();
        }
    }
    Ok(())
}

#[test]
fn ply_reader_regressions_read_without_panic_hang_or_lossy_round_trip() {
    let mut failures = Vec::new();
    for path in corpus("ply_reader") {
        let p = path.clone();
        if let Err(e) = guarded(move || check_ply(&p)) {
            failures.push(format!("{}: {e}", path.display()));
        }
    }
    assert!(failures.is_empty(), "{} PLY regression input(s) fail:\n{}", failures.len(), failures.join("\n"));
}

#[test]
fn goal_parser_regressions_parse_without_panic_or_hang() {
    let mut failures = Vec::new();
    for path in corpus("goal_parser") {
        let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        if let Err(e) = guarded(move || check_goal(&bytes)) {
            failures.push(format!("{}: {e}", path.display()));
        }
    }
    assert!(failures.is_empty(), "{} goal regression input(s) fail:\n{}", failures.len(), failures.join("\n"));
}
