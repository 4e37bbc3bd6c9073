//! End-to-end: `rearrange eval` on two held-out scenes with a tiny model trained on the spot.

use std::path::{Path, PathBuf};
use std::process::Command;

fn rearrange(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_rearrange")).current_dir(env!("CARGO_MANIFEST_DIR")).args(args).output().unwrap()
}

fn ok(out: &std::process::Output, what: &str) {
    assert!(out.status.success(), "{what} failed: {}", String::from_utf8_lossy(&out.stderr));
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn eval_default_suite_on_two_scenes_with_a_tiny_model() {
    let dir: PathBuf = std::env::temp_dir().join(format!("rearrange-eval-e2e-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let (data, model, out) = (dir.join("data"), dir.join("model"), dir.join("out"));
    ok(&rearrange(&["gen-data", "--scenes", "20", "--out", s(&data)]), "gen-data");
    ok(&rearrange(&["train", "--data", s(&data), "--out", s(&model), "--tiny", "--max-steps", "5", "--objective", "flow", "--overlap-weight", "0.5", "--overlap-power", "3", "--support-weight", "0.2", "--support-power", "4", "--tilt-weight", "0.3", "--tilt-power", "2", "--footprint-frames", "true", "--wall-features", "true", "--wall-weight", "0.4", "--wall-power", "5", "--label-conditioning", "true"]), "train");
    // The pose-term flags reach the training config, and every epoch records each term.
    let config: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(model.join("train_config.json")).unwrap()).unwrap();
    assert_eq!((&config["overlap_weight"], &config["support_weight"], &config["support_power"]), (&0.5.into(), &0.2.into(), &4.0.into()));
    assert_eq!((&config["overlap_power"], &config["tilt_weight"], &config["tilt_power"]), (&3.0.into(), &0.3.into(), &2.0.into()));
    assert_eq!((&config["wall_weight"], &config["wall_power"]), (&0.4.into(), &5.0.into()));
    // The model reads objects in their footprint frames, and says so beside its weights (the
    // evaluation below plans with it).
    let arch: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(model.join("model.json")).unwrap()).unwrap();
    assert_eq!(arch["footprint_frames"], true);
    assert!(arch["labels"].as_array().is_some_and(|l| l.iter().any(|l| l == "mustard_bottle")), "conditioned on the catalogue's labels: {arch}");
    let curve = std::fs::read_to_string(model.join("loss.csv")).unwrap();
    let header: Vec<&str> = curve.lines().next().unwrap().split(',').collect();
    for name in ["overlap_loss", "support_loss", "tilt_loss", "wall_loss"] {
        let column = header.iter().position(|h| *h == name).unwrap_or_else(|| panic!("a {name} column"));
        let rows: Vec<f64> = curve.lines().skip(1).map(|l| l.split(',').nth(column).unwrap().parse().unwrap()).collect();
        assert!(!rows.is_empty() && rows.iter().all(|v| v.is_finite() && *v >= 0.0), "{curve}");
    }
    let weights = model.join("model.bpk");
    // A fine-tune starts from those weights and from the config beside them: the switches it
    // leaves out (architecture, objective, frame, walls, labels) keep that model's settings.
    let tuned = dir.join("tuned");
    ok(&rearrange(&["train", "--data", s(&data), "--out", s(&tuned), "--max-steps", "2", "--init", s(&weights)]), "fine-tune");
    let config: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(tuned.join("train_config.json")).unwrap()).unwrap();
    assert_eq!(config["init_weights"], s(&weights));
    let tuned_arch: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(tuned.join("model.json")).unwrap()).unwrap();
    assert_eq!(tuned_arch, arch, "the fine-tune keeps its base's config");
    // A flag still overrides the base's setting.
    ok(&rearrange(&["train", "--data", s(&data), "--out", s(&dir.join("plain")), "--max-steps", "1", "--init", s(&weights), "--label-conditioning", "false"]), "fine-tune without labels");
    let plain: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("plain").join("model.json")).unwrap()).unwrap();
    assert!(plain["labels"].as_array().is_none_or(|l| l.is_empty()) && plain["footprint_frames"] == true, "{plain}");
    // Weights without their config load strictly into the flags' (default) architecture:
    // another architecture is one clear line.
    let bare = dir.join("bare");
    std::fs::create_dir_all(&bare).unwrap();
    std::fs::copy(&weights, bare.join("model.bpk")).unwrap();
    let res = rearrange(&["train", "--data", s(&data), "--out", s(&dir.join("wrong")), "--max-steps", "1", "--init", s(&bare.join("model.bpk"))]);
    assert!(!res.status.success());
    let err = String::from_utf8_lossy(&res.stderr);
    assert!(err.contains("model.bpk") && err.trim().lines().count() <= 3, "{err}");
    // Two models of one config average into a third with that config; another config is one
    // clear line.
    let soup = dir.join("soup");
    ok(&rearrange(&["average-weights", s(&weights), s(&tuned.join("model.bpk")), "--out", s(&soup)]), "average-weights");
    let soup_arch: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(soup.join("model.json")).unwrap()).unwrap();
    assert_eq!(soup_arch, arch);
    assert_ne!(std::fs::read(soup.join("model.bpk")).unwrap(), std::fs::read(&weights).unwrap(), "the fine-tune moved the weights, so their mean differs");
    let res = rearrange(&["average-weights", s(&weights), s(&dir.join("plain").join("model.bpk")), "--out", s(&dir.join("mixed"))]);
    assert!(!res.status.success());
    let err = String::from_utf8_lossy(&res.stderr);
    assert!(err.contains("config differs") && err.trim().lines().count() <= 3, "{err}");
    let res = rearrange(&[
        "eval", "--suite", "default", "--scenes", "2", "--samples", "4", "--steps", "2", "--model", s(&weights), "--flow-model", s(&weights), "--out", s(&out), "--no-progress",
        "--retries", "0",
    ]);
    ok(&res, "eval");
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("default.json")).unwrap()).unwrap();
    let summary = &v["summaries"][0];
    assert_eq!(summary["name"], "default");
    assert_eq!(summary["episodes"].as_u64().unwrap() + v["skipped"].as_array().unwrap().len() as u64, 2);
    for key in ["goal_success", "physical_validity", "joint_success", "latency_p50_ms"] {
        assert!(summary[key].is_number(), "{key}: {summary}");
    }
    assert_eq!(v["seeds"][0], 7_000_000);
    assert_eq!(v["configs"][0]["method"]["planner"]["retry_rounds"], 0, "--retries reaches the planner");
    assert!(std::fs::read_to_string(out.join("default.md")).unwrap().contains("| default |"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_held_suite_plans_goals_that_already_hold_with_the_shipped_model() {
    let out = tempfile::tempdir().unwrap();
    ok(&rearrange(&["eval", "--suite", "held", "--scenes", "3", "--no-progress", "--out", s(out.path())]), "eval --suite held");
    let r: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.path().join("held.json")).unwrap()).unwrap();
    let (goals, zero, moved) = (r["goals"].as_u64().unwrap(), r["zero_motion"].as_u64().unwrap(), r["moved"].as_array().unwrap().len() as u64);
    assert!(goals >= 1 && goals <= 3, "{r}");
    assert_eq!(zero + moved + r["errors"].as_u64().unwrap(), goals, "every goal is counted once: {r}");
    assert!(std::fs::read_to_string(out.path().join("held.md")).unwrap().contains("zero-motion plans"));
}
