//! Scene PLY reading through the library and the binary: the malformed-input corpus under
//! tests/malformed/ with the exact message each case must give.

use rearrange::scene::{read_ply, read_ply_bytes};
use std::path::PathBuf;
use std::process::Command;

fn corpus(name: &str) -> Vec<(PathBuf, String)> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests");
    let text = std::fs::read_to_string(dir.join(name)).unwrap();
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            let (file, msg) = l.split_once(" | ").unwrap();
            (dir.join("malformed").join(file.trim()), msg.trim().to_string())
        })
        .collect()
}

#[test]
fn malformed_files_give_exact_errors() {
    for (path, expected) in corpus("malformed.txt") {
        let err = read_ply(&path).expect_err(&format!("{} should fail", path.display()));
        assert_eq!(err.to_string(), expected, "{}", path.display());
    }
}

#[test]
fn invalid_scenes_fail_validation_with_exact_errors() {
    for (path, expected) in corpus("validation.txt") {
        let scene = read_ply(&path).unwrap();
        let err = scene.validate().expect_err(&format!("{} should fail validation", path.display()));
        assert_eq!(err.to_string(), expected, "{}", path.display());
    }
}

#[test]
fn inspect_prints_one_error_line_and_exits_2() {
    for (path, expected) in corpus("malformed.txt") {
        let out = Command::new(env!("CARGO_BIN_EXE_rearrange")).arg("inspect").arg(&path).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{}", path.display());
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(stderr.trim_end(), format!("error: {}: {expected}", path.display()));
        assert!(out.stdout.is_empty());
    }
}

#[test]
fn ten_million_points_load_in_the_library_and_through_the_binary() {
    // Binary little endian, 10^7 points in two segments (issue 9): the reader copes with the
    // size, and `rearrange inspect` reads the file and reports both segments (no timing is
    // asserted; `scripts/bench-ply.sh` measures it).
    let n = 10_000_000usize;
    let mut bytes = format!(
        "ply\nformat binary_little_endian 1.0\ncomment segment 0 shelf env\ncomment segment 1 box\nelement vertex {n}\nproperty float x\nproperty float y\nproperty float z\nproperty int segment\nend_header\n"
    )
    .into_bytes();
    bytes.reserve(n * 16);
    for i in 0..n {
        let f = i as f32 * 1e-6;
        for v in [f, -f, 0.5 * f] {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
        bytes.extend_from_slice(&((i % 2) as i32).to_le_bytes());
    }
    let scene = read_ply_bytes(&bytes).unwrap();
    assert_eq!(scene.segments.len(), 2);
    assert_eq!(scene.segments[0].points.len() + scene.segments[1].points.len(), n);
    drop(scene);
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("big.ply");
    std::fs::write(&file, &bytes).unwrap();
    drop(bytes);
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_rearrange")).args(["inspect", file.to_str().unwrap()]).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("5000000"), "{stdout}");
}

/// `scenes/three_objects.ply` as another tool would export it: no segment names, the ids in a
/// property called `property`, and the names in a sidecar beside it.
fn exported(dir: &std::path::Path, property: &str) -> PathBuf {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("scenes/three_objects.ply")).unwrap();
    let body: Vec<&str> = text.lines().filter(|l| !l.starts_with("comment segment")).collect();
    let ply = body.join("\n").replace("property uint segment", &format!("property int {property}")) + "\n";
    let path = dir.join(format!("export_{property}.ply"));
    std::fs::write(&path, ply).unwrap();
    std::fs::write(path.with_extension("labels.json"), r#"{"segments": {"1": "wood_block", "2": "master_chef_can", "3": "foam_brick"}, "env": [0]}"#).unwrap();
    path
}

#[test]
fn instance_properties_of_common_tools_and_a_label_sidecar_read_as_the_named_scene() {
    let dir = tempfile::tempdir().unwrap();
    let original = read_ply(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes/three_objects.ply")).unwrap();
    for property in rearrange::scene::SEGMENT_PROPERTIES {
        let scene = read_ply(exported(dir.path(), property)).unwrap();
        assert!(scene.warnings.is_empty(), "{property}: {:?}", scene.warnings);
        let names = |s: &rearrange::Scene| s.segments.iter().map(|g| (g.id, g.is_env, g.points.len(), g.is_env || !g.label.is_empty())).collect::<Vec<_>>();
        assert_eq!(names(&scene), names(&original), "{property}");
        assert_eq!(scene.object_labels(), original.object_labels(), "{property}");
        scene.validate().unwrap();
    }
    // It plans like the named file.
    let plan = |path: &std::path::Path| {
        let out = Command::new(env!("CARGO_BIN_EXE_rearrange")).current_dir(env!("CARGO_MANIFEST_DIR")).arg("--scene").arg(path).args(["--goal", "foam brick left of wood block", "--json", "--samples", "8", "--retries", "0"]).output().unwrap();
        let mut v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&out.stderr)));
        v.as_object_mut().unwrap().remove("timing_ms");
        v.as_object_mut().unwrap().remove("scene");
        v
    };
    assert_eq!(plan(&exported(dir.path(), "instance_id")), plan(&PathBuf::from("scenes/three_objects.ply")));
}

#[test]
fn a_sidecar_beside_a_named_file_is_ignored_with_a_warning_and_a_bad_one_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let named = dir.path().join("named.ply");
    std::fs::copy(root.join("scenes/three_objects.ply"), &named).unwrap();
    std::fs::write(named.with_extension("labels.json"), r#"{"segments": {"1": "other"}, "env": [0]}"#).unwrap();
    let scene = read_ply(&named).unwrap();
    assert_eq!(scene.object_labels()[0], "wood_block");
    assert!(scene.warnings.iter().any(|w| w.contains("ignored")), "{:?}", scene.warnings);
    let path = exported(dir.path(), "instance");
    std::fs::write(path.with_extension("labels.json"), r#"{"segments": {"one": "mug"}}"#).unwrap();
    let e = read_ply(&path).unwrap_err().to_string();
    assert!(e.contains("label sidecar") && e.contains("\"one\" is not a segment id"), "{e}");
}
