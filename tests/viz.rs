//! Rerun recordings: written by `--rerun` / `view`, read back with rerun's own decoder
//! (`rerun::ChunkStore::from_rrd_reader`), checked for entity paths, steps and candidates.

use rearrange::plan::{default_sampler_for, plan, PlannerConfig};
use rearrange::scene::read_ply;
use rearrange::viz::{record_plan, Target, TIMELINE};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Per entity path (without the leading `/`): the set of `diffusion_step` ticks it has data at
/// (empty for static-only entities).
fn read_back(path: &Path) -> BTreeMap<String, BTreeSet<i64>> {
    read_stores(path).0
}

/// The recording's entities (as [`read_back`]) and every chunk of its blueprint, printed.
fn read_stores(path: &Path) -> (BTreeMap<String, BTreeSet<i64>>, Option<String>) {
    let mut file = std::fs::File::open(path).unwrap();
    let stores = rerun::ChunkStore::from_rrd_reader(&rerun::ChunkStoreConfig::DEFAULT, &mut file).unwrap();
    let recordings: Vec<_> = stores.iter().filter(|(id, _)| id.kind() == rerun::StoreKind::Recording).collect();
    assert_eq!(recordings.len(), 1, "one recording per file");
    let mut out: BTreeMap<String, BTreeSet<i64>> = BTreeMap::new();
    for (_, store) in recordings {
        for chunk in store.iter_physical_chunks() {
            let entry = out.entry(chunk.entity_path().to_string().trim_start_matches('/').to_string()).or_default();
            for (name, col) in chunk.timelines() {
                if format!("{name}") == TIMELINE {
                    entry.extend(col.times_raw().iter().copied());
                }
            }
        }
    }
    let blueprint = stores.iter().find(|(id, _)| id.kind() == rerun::StoreKind::Blueprint).map(|(_, store)| store.iter_physical_chunks().map(|c| format!("{c}")).collect::<Vec<_>>().join("\n"));
    (out, blueprint)
}

fn config(samples: usize, steps: usize) -> PlannerConfig {
    // Full Universal Guidance, so the self-recurrence repeats are recorded too.
    let mut c = PlannerConfig { samples, trace: true, guidance_config: rearrange::guidance::GuidanceConfig::universal(), ..PlannerConfig::default() };
    c.sampler.steps = steps;
    let mc = rearrange::model::io::load_config(&c.model).unwrap();
    c.sampler.kind = default_sampler_for(mc.objective);
    c
}

#[test]
fn plan_recording_has_every_step_candidate_and_entity() {
    let dir = tempfile::tempdir().unwrap();
    let rrd = dir.path().join("plan.rrd");
    let scene = read_ply(root().join("scenes/shelf.ply")).unwrap();
    let mut cfg = config(4, 3);
    cfg.model = root().join(&cfg.model);
    // One round: a retry's candidates have no trace and are recorded only under plan/final.
    cfg.retry_rounds = 0;
    let p = plan(&scene, "shelf.ply", "mustard left of can", &cfg).unwrap();
    let trace = p.trace.as_ref().unwrap();
    let recurrence = cfg.guidance_config.recurrence;
    assert_eq!(recurrence, 2);
    assert_eq!(trace.steps.len(), 3 * recurrence, "every self-recurrence repeat is recorded");
    record_plan(&Target { file: Some(rrd.clone()), spawn: false }, &scene, &p).unwrap();
    let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(left, [std::ffi::OsString::from("plan.rrd")], "no partial file left");

    let (entities, blueprint) = read_stores(&rrd);
    // The default layout travels with the recording and names its views.
    let blueprint = blueprint.expect("a blueprint store in the recording");
    for name in rearrange::viz::blueprint::VIEW_NAMES {
        assert!(blueprint.contains(name), "the blueprint lacks the view {name:?}");
    }
    for query in ["+ /plan/chosen/**", "- /world/camera/**", "+ /plan/loss/**"] {
        assert!(blueprint.contains(query), "the blueprint lacks the query {query:?}");
    }
    let labels = scene.object_labels();
    for must in ["world", "world/camera", "plan/goal", "plan/noise_level", "plan/final/summary", "plan/relations/0_left_of", "plan/ghost/mustard_bottle", "plan/motion/mustard_bottle"] {
        assert!(entities.contains_key(must), "missing {must}: {:?}", entities.keys().collect::<Vec<_>>());
    }
    for s in scene.env() {
        assert!(entities.contains_key(&format!("world/env/{}", s.label)));
    }
    for l in &labels {
        assert!(entities.contains_key(&format!("world/objects/{l}")));
        assert!(entities.contains_key(&format!("plan/chosen/{l}")));
    }
    // Candidates: exactly c00..c03 under samples, loss and final.
    for prefix in ["plan/samples/", "plan/loss/", "plan/final/"] {
        let cands: BTreeSet<&str> = entities
            .keys()
            .filter_map(|k| k.strip_prefix(prefix))
            .map(|k| k.split('/').next().unwrap_or(""))
            .filter(|c| c.starts_with('c'))
            .collect();
        assert_eq!(cands, BTreeSet::from(["c00", "c01", "c02", "c03"]), "{prefix}");
    }
    // Steps: a moved object's pose and each candidate's loss at every recorded evaluation.
    let steps = trace.steps.len();
    let ticks: BTreeSet<i64> = (0..steps as i64).collect();
    for c in 0..4 {
        assert_eq!(entities[&format!("plan/samples/c{c:02}/mustard_bottle")], ticks);
        assert_eq!(entities[&format!("plan/loss/c{c:02}")], ticks);
        for l in &labels {
            assert_eq!(entities[&format!("plan/final/c{c:02}/{l}")], BTreeSet::from([steps as i64]));
        }
    }
    assert_eq!(entities["plan/noise_level"], ticks);
    // A fixed object is drawn but never moves.
    let fixed = labels.iter().find(|l| !["mustard_bottle", "tomato_soup_can"].contains(&l.as_str())).unwrap();
    assert!(entities[&format!("plan/samples/c00/{fixed}")].is_empty());
}

fn rearrange(args: &[&str], path_env: Option<&Path>) -> std::process::Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_rearrange"));
    cmd.current_dir(root()).args(args);
    if let Some(p) = path_env {
        cmd.env("PATH", p);
    }
    cmd.output().unwrap()
}

#[test]
fn cli_writes_recordings_and_explains_a_missing_viewer() {
    let dir = tempfile::tempdir().unwrap();
    let rrd = dir.path().join("x.rrd");
    let rrd_s = rrd.to_str().unwrap();
    let out = rearrange(&["--scene", "scenes/shelf.ply", "--goal", "mustard left of can", "--samples", "2", "--steps", "2", "--rerun", rrd_s], None);
    assert!(out.status.code() == Some(0) || out.status.code() == Some(3), "{}", String::from_utf8_lossy(&out.stderr));
    let entities = read_back(&rrd);
    assert!(entities.contains_key("plan/samples/c01/tomato_soup_can"));
    assert!(!entities.contains_key("plan/samples/c02/tomato_soup_can"));

    // No viewer on PATH: a clear message, exit 2, no planning done.
    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let out = rearrange(&["--scene", "scenes/shelf.ply", "--goal", "mustard left of can", "--rerun-spawn"], Some(&empty));
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("rerun-sdk==0.36") && err.contains("--rerun FILE.rrd"), "{err}");
    let out = rearrange(&["view", "scenes/shelf.ply"], Some(&empty));
    assert_eq!(out.status.code(), Some(2));

    // `view --truth` logs the scene and its true meshes.
    let view = dir.path().join("view.rrd");
    let out = rearrange(&["view", "scenes/shelf.ply", "--truth", "--rerun", view.to_str().unwrap()], None);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let entities = read_back(&view);
    for must in ["world/truth/shelf", "world/truth/camera", "world/truth/objects/mustard_bottle", "world/objects/mustard_bottle"] {
        assert!(entities.contains_key(must), "missing {must}: {:?}", entities.keys().collect::<Vec<_>>());
    }
    assert!(entities.keys().any(|k| k.starts_with("world/env/")));
    assert!(!entities.keys().any(|k| k.starts_with("plan/")));
    // A bad output folder is refused up front.
    let out = rearrange(&["view", "scenes/shelf.ply", "--rerun", "/nonexistent-dir/x.rrd"], None);
    assert_eq!(out.status.code(), Some(2));
}

/// Regenerates docs/visualization.md's picture and recording:
/// `cargo test --release --test viz -- --ignored docs_picture`.
#[test]
#[ignore]
fn docs_picture() {
    let scene = read_ply(root().join("scenes/shelf.ply")).unwrap();
    let mut cfg = config(32, rearrange::plan::DEFAULT_PLAN_STEPS);
    cfg.model = root().join(&cfg.model);
    let p = plan(&scene, "scenes/shelf.ply", "mustard left of can", &cfg).unwrap();
    record_plan(&Target { file: Some(PathBuf::from("/tmp/rearrange_docs.rrd")), spawn: false }, &scene, &p).unwrap();
    rearrange::viz::plot::plot_plan(&root().join("docs/visualization.png"), &scene, &p).unwrap();
}
