//! What serving saves: the command line's process time per plan (weights loaded every time)
//! against the per-request time of a loaded planner, and the throughput of [`super::serve_lines`]
//! with 1 and 2 workers, on the same requests.

use super::{answer, serve_lines};
use crate::plan::{Planner, PlannerConfig};
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

/// The serve benchmark's figures (milliseconds, requests per second).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ServeBench {
    /// Requests timed in each mode.
    pub requests: usize,
    /// p50 of the command line's whole process per plan.
    pub cli_p50_ms: f64,
    /// p50 and p95 of one request to a loaded planner.
    pub serve_p50_ms: f64,
    /// See `serve_p50_ms`.
    pub serve_p95_ms: f64,
    /// Throughput of `serve_lines` with 1 and 2 workers.
    pub throughput_per_s: Vec<(usize, f64)>,
}

fn quantile(v: &[f64], q: f64) -> f64 {
    let mut v = v.to_vec();
    v.sort_by(|a, b| a.total_cmp(b));
    v.get(((q * v.len() as f64).ceil() as usize).clamp(1, v.len().max(1)) - 1).copied().unwrap_or(f64::NAN)
}

/// Times `requests` (request lines whose scenes are PLY paths) through the binary `bin` (one
/// process each, run in `dir`) and through a planner loaded with `config`.
pub fn bench_serve(bin: &Path, dir: &Path, config: &PlannerConfig, requests: &[String]) -> Result<ServeBench, String> {
    let mut cli = Vec::new();
    for line in requests {
        let r: super::Request = serde_json::from_str(line).map_err(|e| e.to_string())?;
        let super::SceneInput::Path(scene) = &r.scene else { return Err("the benchmark's requests name PLY files".into()) };
        let mut args = vec!["--scene".to_string(), scene.clone(), "--goal".into(), r.goal.clone(), "--json".into(), "--model".into(), config.model.display().to_string()];
        if let Some(s) = r.options.seed {
            args.extend(["--seed".into(), s.to_string()]);
        }
        let t = Instant::now();
        let out = std::process::Command::new(bin).current_dir(dir).args(&args).output().map_err(|e| e.to_string())?;
        cli.push(t.elapsed().as_secs_f64() * 1e3);
        if !matches!(out.status.code(), Some(0 | 3)) {
            return Err(format!("{args:?}: {}", String::from_utf8_lossy(&out.stderr)));
        }
    }
    let planner = Planner::load(config).map_err(|e| e.to_string())?;
    let mut serve = Vec::new();
    for line in requests {
        let t = Instant::now();
        let reply = answer(&planner, line);
        serve.push(t.elapsed().as_secs_f64() * 1e3);
        if let Some(e) = reply.error {
            return Err(e.message);
        }
    }
    let mut throughput = Vec::new();
    for workers in [1usize, 2] {
        let input = std::io::Cursor::new(requests.join("\n").into_bytes());
        let t = Instant::now();
        let n = serve_lines(&planner, input, std::io::sink(), workers, &AtomicBool::new(false));
        throughput.push((workers, n as f64 / t.elapsed().as_secs_f64()));
    }
    Ok(ServeBench { requests: requests.len(), cli_p50_ms: quantile(&cli, 0.5), serve_p50_ms: quantile(&serve, 0.5), serve_p95_ms: quantile(&serve, 0.95), throughput_per_s: throughput })
}

/// The Markdown table of [`bench_serve`].
pub fn serve_bench_markdown(b: &ServeBench) -> String {
    let mut s = format!(
        "| mode | requests | p50 ms | p95 ms |\n|---|---|---|---|\n| command line (one process per plan) | {} | {:.0} | |\n| serve (planner loaded once) | {} | {:.0} | {:.0} |\n\n| workers | requests / s |\n|---|---|\n",
        b.requests, b.cli_p50_ms, b.requests, b.serve_p50_ms, b.serve_p95_ms
    );
    for (w, t) in &b.throughput_per_s {
        s.push_str(&format!("| {w} | {t:.2} |\n"));
    }
    s
}
