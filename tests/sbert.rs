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
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join(DEFAULT_MINILM_DIR);
    if MINILM_FILES.iter().all(|f| dir.join(f).is_file()) {
        return Some(dir);
    }
    assert!(std::env::var("REARRANGE_REQUIRE_MINILM").map_or(true, |v| v != "1"), "models/minilm is missing; run scripts/fetch-models.sh");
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
