//! `rearrange bench`: hot-path and end-to-end timings (see `eval::bench`).

use super::generate::truth_path;
use super::{CliError, EXIT_INTERNAL};
use crate::eval::bench::{bench_markdown, run_bench, BenchSettings, DEFAULT_REPS, DEFAULT_RUNS, DEFAULT_SENTENCES};
use crate::eval::report::{write_json, write_text};
use crate::eval::{EvalError, HELD_OUT_SEED_BASE};
use crate::model::sentence::DEFAULT_MINILM_DIR;
use crate::plan::{PlannerConfig, DEFAULT_MODEL, DEFAULT_SAMPLES};
use std::path::PathBuf;

/// Flags of `rearrange bench`.
#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    /// Timed repetitions of each hot path (after the warm-up).
    #[arg(long, default_value_t = DEFAULT_REPS)]
    pub reps: usize,
    /// Untimed warm-up calls of each hot path.
    #[arg(long, default_value_t = 2)]
    pub warmup: usize,
    /// End-to-end plans per configuration (default and full-T DDPM).
    #[arg(long, default_value_t = DEFAULT_RUNS)]
    pub runs: usize,
    /// Candidates per plan and per hot-path call.
    #[arg(long, default_value_t = DEFAULT_SAMPLES)]
    pub samples: usize,
    /// Scene PLY to benchmark on (default: generated held-out scenes); NAME.truth.json beside
    /// it, when present, judges the plans.
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// Goal for --scene (default: a generated 2-relation goal, which needs the truth sidecar).
    #[arg(long, requires = "scene")]
    pub goal: Option<String>,
    /// Pose-model weights.
    #[arg(long, default_value = DEFAULT_MODEL)]
    pub model: PathBuf,
    /// Sentence-encoder folder (MiniLM rows are skipped when it is absent).
    #[arg(long, default_value = DEFAULT_MINILM_DIR)]
    pub minilm: PathBuf,
    /// Sentences of the batched MiniLM benchmark.
    #[arg(long, default_value_t = DEFAULT_SENTENCES)]
    pub sentences: usize,
    /// Skip the full-T DDPM comparison.
    #[arg(long)]
    pub no_full_ddpm: bool,
    /// Planner seed of the first end-to-end run (run i uses seed + i).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// First generated scene seed (held-out range).
    #[arg(long, default_value_t = HELD_OUT_SEED_BASE)]
    pub seed_base: u64,
    /// Also write the report as JSON.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Also write the report as Markdown.
    #[arg(long, value_name = "FILE")]
    pub out_md: Option<PathBuf>,
    /// Hide the progress bar.
    #[arg(long)]
    pub no_progress: bool,
    /// Instead: time serving against the command line on the shipped scenes (`--runs`
    /// requests per scene, seeds from `--seed`).
    #[arg(long)]
    pub serve: bool,
}

/// The serve benchmark's requests: each shipped scene's goal, `runs` seeds each.
const SERVE_CASES: [(&str, &str); 4] = [
    ("scenes/shelf.ply", "mustard left of can"),
    ("scenes/kitchen.ply", "put the banana on the top shelf and the mug right of the bowl"),
    ("scenes/five_objects.ply", "mug in front of cracker box"),
    ("scenes/three_objects.ply", "wood block between master chef can and foam brick"),
];

fn run_serve_bench(args: &BenchArgs) -> Result<i32, CliError> {
    let requests: Vec<String> = (0..args.runs as u64)
        .flat_map(|k| SERVE_CASES.iter().map(move |(scene, goal)| serde_json::json!({"scene": scene, "goal": goal, "options": {"seed": args.seed + k}}).to_string()))
        .collect();
    let bin = std::env::current_exe().map_err(CliError::input)?;
    let config = PlannerConfig { model: args.model.clone(), ..PlannerConfig::default() };
    let dir = std::env::current_dir().map_err(CliError::input)?;
    let b = crate::serve::bench::bench_serve(&bin, &dir, &config, &requests).map_err(CliError::input)?;
    let md = crate::serve::bench::serve_bench_markdown(&b);
    if let Some(path) = &args.json {
        write_json(path, &b).map_err(cli_error)?;
    }
    if let Some(path) = &args.out_md {
        write_text(path, &md).map_err(cli_error)?;
    }
    println!("{md}");
    Ok(0)
}

fn cli_error(e: EvalError) -> CliError {
    match e {
        EvalError::Physics(_) => CliError { code: EXIT_INTERNAL, message: e.to_string() },
        e => CliError::input(e),
    }
}

/// Runs the benchmark, prints the Markdown tables, writes `--json` / `--out-md`.
pub fn run(args: &BenchArgs) -> Result<i32, CliError> {
    if args.serve {
        return run_serve_bench(args);
    }
    if let Some(scene) = &args.scene {
        if !scene.is_file() {
            return Err(CliError::input(format!("{}: no such file", scene.display())));
        }
    }
    let settings = BenchSettings {
        model: args.model.clone(),
        minilm: args.minilm.clone(),
        reps: args.reps,
        warmup: args.warmup,
        runs: args.runs,
        samples: args.samples,
        sentences: args.sentences,
        full_ddpm: !args.no_full_ddpm,
        seed: args.seed,
        seed_base: args.seed_base,
        scene: args.scene.clone(),
        truth: args.scene.as_deref().map(truth_path).filter(|t| t.is_file()),
        goal: args.goal.clone(),
        progress: !args.no_progress,
    };
    let report = run_bench(&settings).map_err(cli_error)?;
    let md = bench_markdown(&report);
    if let Some(path) = &args.json {
        write_json(path, &report).map_err(cli_error)?;
    }
    if let Some(path) = &args.out_md {
        write_text(path, &md).map_err(cli_error)?;
    }
    println!("{md}");
    Ok(0)
}
