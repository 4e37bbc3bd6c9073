//! End-to-end tests of the planning command on the shipped model and example scene.

use rearrange::geometry::pose::matrix_from_rows;
use rearrange::plan::PlanOutput;
use rearrange::sim::truth::Truth;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn rearrange(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_rearrange")).current_dir(root()).args(args).output().unwrap()
}

fn plan_json(args: &[&str]) -> (i32, PlanOutput) {
    let out = rearrange(args);
    let code = out.status.code().unwrap_or(-1);
    let text = String::from_utf8_lossy(&out.stdout);
    let plan: PlanOutput = serde_json::from_str(&text).unwrap_or_else(|e| panic!("bad JSON ({e}): {text}\nstderr: {}", String::from_utf8_lossy(&out.stderr)));
    (code, plan)
}

/// World-frame y-interval of a true mesh after the plan's transform.
fn true_y_interval(truth: &Truth, label: &str, plan: &PlanOutput) -> (f32, f32) {
    let obj = truth.object(label).unwrap();
    let pose = matrix_from_rows(&obj.pose);
    let t = matrix_from_rows(&plan.objects.iter().find(|o| o.label == label).unwrap().transform);
    let m = t * pose;
    let ys: Vec<f32> = obj.mesh.vertices.iter().map(|v| m.transform_point(&nalgebra::Point3::new(v[0], v[1], v[2])).y).collect();
    (ys.iter().copied().fold(f32::INFINITY, f32::min), ys.iter().copied().fold(f32::NEG_INFINITY, f32::max))
}

#[test]
fn readme_command_puts_mustard_left_of_can_on_true_meshes() {
    let (code, plan) = plan_json(&["--scene", "scenes/shelf.ply", "--goal", "mustard left of can", "--json"]);
    assert_eq!(code, 0, "planner reported infeasible: {:?}", plan.candidates);
    assert!(plan.feasible);
    assert_eq!(plan.candidates.sampled, 32 * plan.candidates.rounds, "rounds of --samples 32");
    assert_eq!(plan.relations.len(), 1);
    assert!(plan.relations[0].satisfied);
    // Every object of the scene appears; only the goal's subject moves: the can it is placed
    // against stays where it is, like the objects the goal does not name.
    assert_eq!(plan.objects.len(), 4);
    let moved: Vec<&str> = plan.objects.iter().filter(|o| o.moved).map(|o| o.label.as_str()).collect();
    assert_eq!(moved, ["mustard_bottle"]);
    assert!(plan.moved_references.is_empty(), "{:?}", plan.moved_references);
    for o in plan.objects.iter().filter(|o| !o.moved) {
        assert_eq!(matrix_from_rows(&o.transform), nalgebra::Matrix4::identity());
    }
    // Judged on the truth sidecar: mustard's y-interval wholly above the can's.
    let truth = Truth::read_json(root().join("scenes/shelf.truth.json")).unwrap();
    let (m_lo, _) = true_y_interval(&truth, "mustard_bottle", &plan);
    let (_, c_hi) = true_y_interval(&truth, "tomato_soup_can", &plan);
    assert!(m_lo > c_hi, "mustard y from {m_lo} is not left of can up to {c_hi}");
}

#[test]
fn an_infeasible_plan_draws_another_round_and_says_so() {
    // Two sampler steps give unusable poses, and a mustard bottle on an apple cannot stand:
    // every round is infeasible, so the planner draws --retries more rounds of --samples.
    let args = ["--scene", "scenes/shelf.ply", "--goal", "mustard on top of apple", "--json", "--samples", "2", "--steps", "2"];
    let (code, plan) = plan_json(&args);
    assert_eq!(code, 3, "{:?}", plan.candidates);
    assert!(!plan.feasible);
    let rounds = 1 + rearrange::plan::DEFAULT_RETRY_ROUNDS;
    assert_eq!((plan.candidates.rounds, plan.candidates.sampled), (rounds, 2 * rounds), "every default retry round");
    let (code, plan) = plan_json(&[&args[..], &["--retries", "0"]].concat());
    assert_eq!(code, 3);
    assert_eq!((plan.candidates.rounds, plan.candidates.sampled), (1, 2));
    assert_eq!(plan.config["retry_rounds"], 0);
}

#[test]
fn same_seed_gives_identical_bytes() {
    let run = || rearrange(&["--scene", "scenes/shelf.ply", "--goal", "apple right of cracker box", "--json", "--seed", "7", "--samples", "8"]);
    let (a, b) = (run(), run());
    let strip = |o: &std::process::Output| {
        // Timing is the only field allowed to differ.
        let mut v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        v["timing_ms"] = serde_json::Value::Null;
        v.to_string()
    };
    assert_eq!(strip(&a), strip(&b));
}

#[test]
fn unknown_object_is_one_clear_line_listing_the_scene() {
    let out = rearrange(&["--scene", "scenes/shelf.ply", "--goal", "banana left of can"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    for label in ["mustard_bottle", "tomato_soup_can", "cracker_box", "apple"] {
        assert!(err.contains(label), "{err}");
    }
}

#[test]
fn outputs_are_written_and_ply_moves_the_objects() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("plan.json");
    let ply = dir.path().join("after.ply");
    let out = rearrange(&[
        "--scene", "scenes/shelf.ply", "--goal", "mustard left of can", "--out", json.to_str().unwrap(), "--out-ply", ply.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let plan: PlanOutput = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let before = rearrange::scene::read_ply(root().join("scenes/shelf.ply")).unwrap();
    let after = rearrange::scene::read_ply(&ply).unwrap();
    let mustard = plan.objects.iter().find(|o| o.label == "mustard_bottle").unwrap();
    let t = matrix_from_rows(&mustard.transform);
    let b = before.by_label("mustard_bottle").unwrap();
    let a = after.by_label("mustard_bottle").unwrap();
    for (p, q) in b.points.iter().zip(&a.points) {
        assert!((t.transform_point(p) - q).norm() < 1e-5);
    }
    assert_eq!(before.by_label("shelf").unwrap().points, after.by_label("shelf").unwrap().points);
}

#[test]
fn unwritable_output_leaves_no_file_and_fails_cleanly() {
    let target = Path::new("/nonexistent-dir/plan.json");
    let out = rearrange(&["--scene", "scenes/shelf.ply", "--goal", "mustard left of can", "--out", target.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(!target.exists());
    assert!(String::from_utf8_lossy(&out.stderr).starts_with("error: /nonexistent-dir/plan.json"));
}

#[test]
fn missing_weights_name_the_file() {
    let out = rearrange(&["--scene", "scenes/shelf.ply", "--goal", "mustard left of can", "--model", "models/none/model.bpk"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("models/none/model"), "{err}");
}

#[test]
fn guidance_flags_reach_the_config_and_bad_values_are_one_line() {
    // Default: forward guidance only.
    let (_, plan) = plan_json(&["--scene", "scenes/shelf.ply", "--goal", "mustard left of can", "--json", "--samples", "4", "--steps", "3", "--no-settle"]);
    let g = &plan.config["guidance_config"];
    assert_eq!((g["backward_steps"].as_u64(), g["recurrence"].as_u64()), (Some(0), Some(1)), "{g}");
    // Full Universal Guidance, as the research code runs it.
    let args = ["--scene", "scenes/shelf.ply", "--goal", "mustard left of can", "--json", "--samples", "4", "--steps", "3", "--no-settle", "--backward-steps", "5", "--recurrence", "2", "--guidance-scale", "2"];
    let (_, plan) = plan_json(&args);
    let g = &plan.config["guidance_config"];
    assert_eq!((g["backward_steps"].as_u64(), g["recurrence"].as_u64(), g["forward_scale"].as_f64()), (Some(5), Some(2), Some(2.0)), "{g}");
    let out = rearrange(&["--scene", "scenes/shelf.ply", "--goal", "mustard left of can", "--recurrence", "0"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("recurrence must be at least 1") && err.lines().count() == 1, "{err}");
}

#[test]
fn prior_samples_move_every_object_and_rest_many_on_boards() {
    let out = rearrange(&["sample", "--scene", "scenes/shelf.ply", "--samples", "32", "--steps", "16", "--seed", "2"]);
    assert!(out.status.success(), "stderr: {}", String::from_utf8_lossy(&out.stderr));
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(doc["config"]["sampler"]["spacing"], "quadratic", "unguided samples default to quadratic spacing");
    assert_eq!(doc["config"]["sampler"]["recurrence"], rearrange::prior::PRIOR_RECURRENCE, "unguided samples default to self-recurrence");
    assert_eq!(doc["config"]["sampler"]["eta"], rearrange::prior::PRIOR_ETA, "unguided samples default to the prior's DDIM η");
    assert_eq!(doc["config"]["sampler"]["last_step_mean"], rearrange::prior::PRIOR_LAST_STEP_MEAN, "unguided samples default to the last-step mean");
    assert_eq!(doc["config"]["sampler"]["recurrence_max_level"], rearrange::prior::PRIOR_RECURRENCE_MAX_LEVEL, "unguided samples repeat the low steps");
    assert_eq!(doc["config"]["model"].as_str().unwrap(), rearrange::prior::DEFAULT_PRIOR_MODEL);
    assert!(doc["config"]["expert"]["model"].as_str().unwrap().contains("pose-ddpm-footprint"), "the footprint model is the default expert");
    assert_eq!(doc["config"]["expert"]["part"], "rotation");
    assert_eq!(doc["config"]["expert"]["below"], rearrange::prior::PRIOR_EXPERT_BELOW);
    let samples = doc["samples"].as_array().unwrap();
    assert_eq!(samples.len(), 32);
    let truth = Truth::read_json(root().join("scenes/shelf.truth.json")).unwrap();
    let mut gaps = Vec::new();
    for s in samples {
        let objects = s["objects"].as_array().unwrap();
        assert_eq!(objects.len(), truth.objects.len(), "every object of the scene appears");
        for o in objects {
            assert_eq!(o["moved"], true);
            let rows: Vec<Vec<f32>> = serde_json::from_value(o["transform"].clone()).unwrap();
            let rows: [[f32; 4]; 4] = std::array::from_fn(|r| std::array::from_fn(|c| rows[r][c]));
            let t = matrix_from_rows(&rows);
            let rot = t.fixed_view::<3, 3>(0, 0);
            assert!((rot.transpose() * rot - nalgebra::Matrix3::identity()).norm() < 1e-4, "rigid");
            // The true mesh's lowest point after the transform, against the nearest board top.
            let obj = truth.object(o["label"].as_str().unwrap()).unwrap();
            let m = t * matrix_from_rows(&obj.pose);
            let low = obj.mesh.vertices.iter().map(|v| m.transform_point(&nalgebra::Point3::new(v[0], v[1], v[2])).z).fold(f32::INFINITY, f32::min);
            gaps.push(truth.shelf.boards.iter().map(|b| (low - b.top_z).abs()).fold(f32::INFINITY, f32::min));
        }
    }
    // Heights drawn uniformly over this 1.75 m shelf would put about 5% of the objects within
    // 1 cm of one of its four board tops; the shipped prior (trained with the overlap and
    // support losses) puts 82% there with its default self-recurrence (lying objects and
    // unseen backs make the rest hard).
    let near = gaps.iter().filter(|&&g| g < 0.01).count() as f32 / gaps.len() as f32;
    assert!(near > 0.7, "only {:.0}% of sampled objects within 1 cm of a board top", 100.0 * near);
}

#[test]
fn sample_rejects_an_eta_outside_zero_to_one() {
    let out = rearrange(&["sample", "--scene", "scenes/shelf.ply", "--samples", "2", "--steps", "2", "--eta", "1.5"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("1.5") && err.lines().count() == 1, "one clear line naming the value: {err}");
}

#[test]
fn an_expert_is_recorded_and_the_same_model_as_its_own_expert_changes_nothing() {
    let base = ["sample", "--scene", "scenes/shelf.ply", "--model", "models/pose-ddpm-prior/model.bpk", "--samples", "2", "--steps", "4", "--recurrence", "2", "--seed", "3"];
    let json = |extra: &[&str]| -> serde_json::Value {
        let out = rearrange(&[&base[..], extra].concat());
        assert!(out.status.success(), "stderr: {}", String::from_utf8_lossy(&out.stderr));
        serde_json::from_slice(&out.stdout).unwrap()
    };
    let plain = json(&["--no-expert"]);
    let split = json(&["--expert-model", "models/pose-ddpm-prior/model.bpk", "--expert-below", "0.3", "--expert-part", "translation"]);
    assert!(plain["config"]["expert"].is_null());
    assert_eq!(split["config"]["expert"]["below"], 0.3);
    assert_eq!(split["config"]["expert"]["part"], "translation");
    assert_eq!(plain["samples"], split["samples"], "a model mixed with itself samples the same");
    // Another model as the expert does change the samples.
    let other = json(&["--expert-model", "models/pose-ddpm-footprint/model.bpk", "--expert-below", "0.3"]);
    assert_ne!(plain["samples"], other["samples"]);
}

#[test]
fn an_expert_of_another_objective_is_one_clear_error() {
    let out = rearrange(&["sample", "--scene", "scenes/shelf.ply", "--samples", "2", "--steps", "2", "--expert-model", "models/pose-flow/model.bpk"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("objective") && err.contains("pose-flow") && err.lines().count() == 1, "{err}");
}

#[test]
fn a_goal_that_already_holds_moves_nothing() {
    // On the shipped scene the mustard already rests on the bottom board, far from the can.
    let (code, plan) = plan_json(&["--scene", "scenes/shelf.ply", "--goal", "the mustard on the bottom shelf and far from the can", "--json"]);
    assert_eq!(code, 0);
    assert!(plan.feasible && plan.already_met, "{:?}", plan.candidates);
    assert_eq!((plan.candidates.sampled, plan.candidates.rounds), (0, 0), "no candidate is drawn");
    for o in &plan.objects {
        assert!(!o.moved && o.distance_m == 0.0 && o.rotation_deg == 0.0, "{o:?}");
        assert_eq!(matrix_from_rows(&o.transform), nalgebra::Matrix4::identity(), "{}", o.label);
    }
    let summary = String::from_utf8_lossy(&rearrange(&["--scene", "scenes/shelf.ply", "--goal", "the mustard on the bottom shelf and far from the can"]).stdout).to_string();
    assert!(summary.contains("the goal already holds: nothing moves"), "{summary}");
}

#[test]
fn an_object_the_goal_keeps_does_not_move_and_is_listed() {
    let (code, plan) = plan_json(&["--scene", "scenes/kitchen.ply", "--goal", "put the mug left of the bowl but do not move the bowl", "--json"]);
    assert!(code == 0 || code == 3, "exit {code}");
    assert_eq!(plan.kept_by_goal, ["bowl"]);
    let moved: Vec<&str> = plan.objects.iter().filter(|o| o.moved).map(|o| o.label.as_str()).collect();
    assert_eq!(moved, ["mug"]);
    let bowl = plan.objects.iter().find(|o| o.label == "bowl").unwrap();
    assert_eq!(matrix_from_rows(&bowl.transform), nalgebra::Matrix4::identity());
    // Asking to move what the goal keeps is a contradiction, refused with one line.
    let out = rearrange(&["--scene", "scenes/kitchen.ply", "--goal", "mug left of the bowl, leave the bowl alone", "--move", "mug", "bowl"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bowl is to be moved, but the goal says it stays where it is"), "{err}");
}

#[test]
fn an_infeasible_plan_says_which_checks_rejected_it() {
    let out = rearrange(&["--scene", "scenes/shelf.ply", "--goal", "put the soup can on top of the cracker box", "--retries", "0", "--json"]);
    assert_eq!(out.status.code(), Some(3));
    let plan: PlanOutput = serde_json::from_slice(&out.stdout).unwrap();
    assert!(!plan.feasible && !plan.rejected_by.is_empty());
    let checks = ["penetration", "support", "stability", "bounds", "settle", "goal", "malformed"];
    for r in &plan.rejected_by {
        assert!(checks.contains(&r.check.as_str()) && !r.detail.is_empty(), "{r:?}");
        if let (Some(m), Some(l)) = (r.measured, r.limit) {
            assert!(r.unit.is_some() && m.is_finite() && l > 0.0, "{r:?}");
        }
    }
    let failed_goal = plan.relations.iter().any(|r| !r.satisfied);
    assert_eq!(failed_goal, plan.rejected_by.iter().any(|r| r.check == "goal"), "an unmet relation is a rejection");
    let summary = String::from_utf8_lossy(&rearrange(&["--scene", "scenes/shelf.ply", "--goal", "put the soup can on top of the cracker box", "--retries", "0"]).stdout).to_string();
    assert!(summary.contains("rejected by "), "{summary}");
    assert!(summary.contains(", settle "), "the failure counts include the settle: {summary}");
}

#[test]
fn a_level_is_one_shape_in_parse_and_plan_and_must_exist_in_both() {
    let goal = "put the banana on the second shelf";
    let parsed = rearrange(&["parse", "--scene", "scenes/kitchen.ply", "--goal", goal]);
    assert_eq!(parsed.status.code(), Some(0));
    let parsed: serde_json::Value = serde_json::from_slice(&parsed.stdout).unwrap();
    let out = rearrange(&["--scene", "scenes/kitchen.ply", "--goal", goal, "--json"]);
    let plan: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in ["relation", "args", "level"] {
        assert_eq!(parsed["relations"][0][key], plan["relations"][0][key], "{key}");
    }
    assert_eq!(plan["relations"][0]["level"], serde_json::json!(2));
    for args in [vec!["parse", "--scene", "scenes/kitchen.ply", "--goal", "banana on the fifth shelf"], vec!["--scene", "scenes/kitchen.ply", "--goal", "banana on the fifth shelf"]] {
        let out = rearrange(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        assert!(String::from_utf8_lossy(&out.stderr).contains("shelf level 5 does not exist: the shelf has 4 boards"), "{args:?}");
    }
}

#[test]
fn a_scene_over_the_object_budget_is_one_line_that_names_the_limit() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("twelve.ply");
    let gen = rearrange(&["gen-scene", "--seed", "770901", "--objects", "12", "--out", scene.to_str().unwrap()]);
    assert!(gen.status.success(), "{}", String::from_utf8_lossy(&gen.stderr));
    let labels = rearrange::read_ply(&scene).unwrap().object_labels();
    let goal = format!("the {} on the top shelf", labels[0].replace('_', " "));
    let out = rearrange(&["--scene", scene.to_str().unwrap(), "--goal", &goal]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.trim(), "error: the scene has 12 object segments; the planner handles at most 8 (the network's object budget)");
}

#[test]
fn two_segments_with_one_label_are_told_apart_by_the_goal() {
    let dir = tempfile::tempdir().unwrap();
    let generated = dir.path().join("two.ply");
    let out = rearrange(&["gen-scene", "--with", "mug", "mug", "tomato_soup_can", "--seed", "5", "--out", generated.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    // Both mugs labelled `mug`, as a segmenter that only knows classes would write them.
    let mut bytes = std::fs::read(&generated).unwrap();
    let at = bytes.windows(22).position(|w| w == b"comment segment 2 mug_").unwrap();
    bytes.splice(at..at + 23, b"comment segment 2 mug".iter().copied());
    let scene_path = dir.path().join("same.ply");
    std::fs::write(&scene_path, &bytes).unwrap();
    let scene = rearrange::read_ply(&scene_path).unwrap();
    assert_eq!(scene.object_labels(), ["mug", "mug_2", "tomato_soup_can"]);
    let scene_arg = scene_path.to_str().unwrap();

    let out = rearrange(&["--scene", scene_arg, "--goal", "mug left of can"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    let error_lines: Vec<&str> = err.lines().filter(|l| l.starts_with("error:")).collect();
    assert_eq!(error_lines.len(), 1, "{err}");
    assert!(error_lines[0].contains("segment 1 at (") && error_lines[0].contains("segment 2 at ("), "{err}");

    let y = |label: &str| scene.by_label(label).unwrap().centroid().y;
    let left = if y("mug") > y("mug_2") { "mug" } else { "mug_2" };
    let (_, plan) = plan_json(&["--scene", scene_arg, "--goal", "the left mug right of the can", "--samples", "8", "--retries", "0", "--json"]);
    assert_eq!(plan.relations[0].relation.args, [left, "tomato_soup_can"]);
    let moved: Vec<&str> = plan.objects.iter().filter(|o| o.moved).map(|o| o.label.as_str()).collect();
    assert!(moved.first() == Some(&left), "{moved:?}");
}
