//! Parity of the burn all-MiniLM-L6-v2 encoder with sentence-transformers
//! (fixture from `scripts/sbert_reference.py`), and its error paths on real files.
//!
//! The weights come from `scripts/fetch-models.sh` (run by `scripts/test.sh`). Without them
//! these tests say so and pass, unless `REARRANGE_REQUIRE_MINILM=1` (set by `scripts/test.sh`)
//! makes their absence a failure.

use rearrange::model::sentence::{cosine, SentenceEncoder, SentenceError, DEFAULT_MINILM_DIR, MINILM_FILES};
use std::path::{Path, PathBuf};

/// Lowest accepted cosine between our embedding and the reference (issue 7).
const PARITY_COSINE: f32 = 0.9999;

fn minilm_dir() -> Option<PathBuf> {
    let dir = rearrange::shipped::locate(Path::new(DEFAULT_MINILM_DIR));
    if MINILM_FILES.iter().all(|f| dir.join(f).is_file()) {
        return Some(dir);
    }
    assert!(std::env::var("REARRANGE_REQUIRE_MINILM").map_or(true, |v| v != "1"), "the sentence encoder is missing; run scripts/fetch-models.sh");
    eprintln!("skipping: {} not fetched (scripts/fetch-models.sh)", dir.display());
    None
}

#[derive(serde::Deserialize)]
struct Fixture {
    sentences: Vec<String>,
    embeddings: Vec<Vec<f32>>,
}

#[test]
fn embeddings_match_sentence_transformers() {
    let Some(dir) = minilm_dir() else { return };
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/sbert_reference.json")).unwrap();
    let fixture: Fixture = serde_json::from_str(&text).unwrap();
    assert!(fixture.sentences.len() >= 20);
    let encoder = SentenceEncoder::load(&dir).unwrap();
    let refs: Vec<&str> = fixture.sentences.iter().map(|s| s.as_str()).collect();
    let ours = encoder.encode(&refs).unwrap();
    assert_eq!(ours.len(), refs.len());
    for ((sentence, mine), reference) in refs.iter().zip(&ours).zip(&fixture.embeddings) {
        assert_eq!(mine.len(), 384);
        let c = cosine(mine, reference);
        assert!(c >= PARITY_COSINE, "cosine {c} for {sentence:?}");
    }
    // batching does not change a sentence's embedding
    let alone = encoder.encode_one(refs[2]).unwrap();
    assert!(cosine(&alone, &ours[2]) > 0.99999);
}

#[test]
fn damaged_weights_are_reported_not_panicked() {
    let Some(dir) = minilm_dir() else { return };
    let tmp = tempfile::tempdir().unwrap();
    for f in ["config.json", "tokenizer.json"] {
        std::fs::copy(dir.join(f), tmp.path().join(f)).unwrap();
    }
    let weights = std::fs::read(dir.join("model.safetensors")).unwrap();
    for len in [weights.len() / 3, 100, 0] {
        std::fs::write(tmp.path().join("model.safetensors"), &weights[..len]).unwrap();
        let err = SentenceEncoder::load(tmp.path()).unwrap_err();
        assert!(matches!(err, SentenceError::Weights { .. }), "len {len}: {err}");
    }
    // a config that claims another architecture
    std::fs::write(tmp.path().join("model.safetensors"), &weights).unwrap();
    let cfg = std::fs::read_to_string(dir.join("config.json")).unwrap().replace("\"num_hidden_layers\": 6", "\"num_hidden_layers\": 7");
    std::fs::write(tmp.path().join("config.json"), cfg).unwrap();
    assert!(matches!(SentenceEncoder::load(tmp.path()).unwrap_err(), SentenceError::Weights { .. }));
}

fn rearrange(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_rearrange")).current_dir(env!("CARGO_MANIFEST_DIR")).args(args).output().unwrap()
}

#[test]
fn embed_command_prints_reference_embeddings() {
    if minilm_dir().is_none() {
        return;
    }
    let out = rearrange(&["embed", "mustard left of can", "mustard right of can"]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let rows: Vec<Vec<f32>> = serde_json::from_value(v["embeddings"].clone()).unwrap();
    assert_eq!(rows.len(), 2);
    assert!(rows.iter().all(|r| r.len() == 384));
    let fixture: Fixture = serde_json::from_str(&std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/sbert_reference.json")).unwrap()).unwrap();
    assert!(cosine(&rows[0], &fixture.embeddings[0]) >= PARITY_COSINE);
    // a missing encoder folder is one clear line, exit 2
    let out = rearrange(&["embed", "x", "--model-dir", "/nonexistent/minilm"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("scripts/fetch-models.sh") && err.lines().count() == 1, "{err}");
}

#[test]
fn sbert_guidance_plans_with_the_shipped_map_and_a_freshly_trained_tiny_one() {
    if minilm_dir().is_none() {
        return;
    }
    // the shipped ψ: a plan comes out (feasible or not), guided and ranked by the sbert loss
    let out = rearrange(&["--scene", "scenes/shelf.ply", "--goal", "mustard left of can", "--guidance", "sbert", "--json", "--no-settle"]);
    let code = out.status.code();
    assert!(matches!(code, Some(0) | Some(3)), "exit {code:?}: {}", String::from_utf8_lossy(&out.stderr));
    let plan: rearrange::plan::PlanOutput = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(plan.config["guidance"], "sbert");
    assert_eq!(plan.objects.len(), 4);
    assert!(plan.timing_ms.contains_key("goal_embedding"));

    // a tiny ψ trained in seconds on a tiny generated dataset, then used for planning
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    let map = tmp.path().join("map");
    let (d, m) = (data.to_str().unwrap(), map.to_str().unwrap());
    let out = rearrange(&["gen-data", "--scenes", "80", "--seed", "5", "--out", d]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let out = rearrange(&["train-textmap", "--data", d, "--out", m, "--tiny", "--max-steps", "20", "--minutes", "1"]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(map.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["report"]["steps"], 20);
    assert!(report["report"]["validation"]["scenes"].as_u64().unwrap() > 0);
    let out = rearrange(&["--scene", "scenes/shelf.ply", "--goal", "mustard left of can", "--guidance", "sbert", "--textmap", m, "--json", "--no-settle"]);
    assert!(matches!(out.status.code(), Some(0) | Some(3)), "{}", String::from_utf8_lossy(&out.stderr));
    // ψ whose width does not fit the pose model's point count is refused with one line
    let out = rearrange(&["--scene", "scenes/shelf.ply", "--goal", "mustard left of can", "--guidance", "sbert", "--textmap", "/nonexistent", "--json"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("train-textmap"));
}
