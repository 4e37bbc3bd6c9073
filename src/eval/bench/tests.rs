//! Unit tests of `bench`.

use super::*;
use crate::model::ModelConfig;

#[test]
fn tiny_bench_reports_every_row_with_finite_timings() {
    let cfg = ModelConfig { train_steps: 6, ..ModelConfig::tiny() };
    let (dir, path) = crate::model::io::tiny_model_file(&cfg, 3);
    let settings = BenchSettings {
        model: path,
        minilm: dir.path().join("no-minilm"),
        reps: 2,
        warmup: 1,
        runs: 1,
        samples: 4,
        sentences: 4,
        progress: false,
        ..BenchSettings::default()
    };
    let r = run_bench(&settings).unwrap();
    let names: Vec<&str> = r.timings.iter().map(|t| t.name.as_str()).collect();
    assert_eq!(names, HOT_PATHS[..7].to_vec(), "{:?}", r.notes);
    for t in &r.timings {
        assert!(t.median_ms.is_finite() && t.median_ms > 0.0 && t.p95_ms >= t.median_ms && t.min_ms > 0.0, "{t:?}");
    }
    assert!(r.notes.iter().any(|n| n.starts_with("MiniLM skipped")));
    assert_eq!(r.end_to_end.len(), 2);
    for e in &r.end_to_end {
        assert_eq!(e.runs, 1);
        assert!(e.p50_ms.is_some_and(|v| v.is_finite() && v > 0.0), "{e:?}");
        assert!(e.joint_success.is_some() && e.nfe_per_plan.is_some());
    }
    assert_eq!(r.end_to_end[1].nfe_per_batch, Some(6 * 2));
    assert!(r.speedup.is_some_and(|v| v.is_finite() && v > 0.0));
    assert_eq!(r.episodes.len(), 1);
    let md = bench_markdown(&r);
    assert!(md.contains("shape_encoding") && md.contains(RESEARCH_BASELINE_NAME));
    // The report serialises.
    assert!(serde_json::to_string(&r).is_ok());
}
