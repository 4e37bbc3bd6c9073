//! The command-line front end: flag parsing, printing and exit codes only. Every piece of
//! logic a library user would need lives in the library modules.

mod average;
mod bench;
mod embed;
mod eval;
mod generate;
mod inspect;
mod parse;
mod plan;
mod sample;
mod serve;
mod train;
mod train_textmap;
mod view;

use clap::{Parser, Subcommand};
use std::path::PathBuf;

/// Exit status for a usage or input error (bad flags, unreadable or malformed files, bad goal).
pub const EXIT_INPUT: i32 = 2;
/// Exit status when planning ran but no candidate passed every check.
pub const EXIT_INFEASIBLE: i32 = 3;
/// Exit status for an internal failure (a bug or a failing dependency).
pub const EXIT_INTERNAL: i32 = 4;

/// Plans where to put objects on a shelf from a segmented point cloud and an English goal.
#[derive(Parser, Debug)]
#[command(name = "rearrange", version, about, args_conflicts_with_subcommands = true)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
    #[command(flatten)]
    pub plan: plan::PlanArgs,
}

/// Subcommands besides planning.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Print a scene's segments (id, label, env/object, points, extents) and camera.
    Inspect {
        /// Scene PLY file.
        file: PathBuf,
    },
    /// Train the pose model on a dataset from `gen-data`.
    Train(train::TrainArgs),
    /// Average the weights of several models of one config (fine-tunes of one base) into one.
    AverageWeights(average::AverageArgs),
    /// Print the relations a goal parses to, as JSON.
    Parse(parse::ParseArgs),
    /// Generate a simulated shelf scene (PLY + truth sidecar).
    GenScene(generate::GenSceneArgs),
    /// Generate a training dataset.
    GenData(generate::GenDataArgs),
    /// Draw unguided samples of the learned prior (every object moved, unchecked).
    Sample(sample::SampleArgs),
    /// Benchmark the planner on held-out generated scenes judged by ground truth.
    Eval(eval::EvalArgs),
    /// Log a scene (and, with --truth, its true meshes) to a rerun viewer or .rrd file.
    View(view::ViewArgs),
    /// Print Sentence-BERT (all-MiniLM-L6-v2) embeddings of texts as JSON.
    Embed(embed::EmbedArgs),
    /// Train the map from poses into Sentence-BERT space used by `--guidance sbert`.
    TrainTextmap(train_textmap::TrainTextMapArgs),
    /// Time the hot paths and whole plans (default vs full-T DDPM) against the targets.
    Bench(bench::BenchArgs),
    /// Keep the models loaded and plan JSON requests (one per line on stdin).
    Serve(serve::ServeArgs),
}

/// An error already phrased for the user, with the exit status it maps to.
#[derive(Debug)]
pub struct CliError {
    pub code: i32,
    pub message: String,
}

impl CliError {
    /// An input error (exit 2).
    pub fn input(e: impl std::fmt::Display) -> CliError {
        CliError { code: EXIT_INPUT, message: e.to_string() }
    }
}

/// A recording target's error, with the flags that fix it.
pub fn viz_error(e: crate::viz::VizError) -> CliError {
    match e {
        crate::viz::VizError::NoViewer => CliError::input(format!("--rerun-spawn: {e}; --rerun FILE.rrd saves one without a viewer")),
        other => CliError::input(other),
    }
}

/// Parses `std::env::args`, runs the command and returns the process exit status.
pub fn run() -> i32 {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { EXIT_INPUT } else { 0 };
            let _ = e.print();
            return code;
        }
    };
    let result = match cli.command {
        Some(Command::Inspect { file }) => inspect::run(&file),
        Some(Command::Train(args)) => train::run(&args),
        Some(Command::AverageWeights(args)) => average::run(&args),
        Some(Command::Parse(args)) => parse::run(&args),
        Some(Command::GenScene(args)) => generate::gen_scene(&args),
        Some(Command::GenData(args)) => generate::gen_data(&args),
        Some(Command::Sample(args)) => sample::run(&args),
        Some(Command::Eval(args)) => eval::run(&args),
        Some(Command::View(args)) => view::run(&args),
        Some(Command::Embed(args)) => embed::run(&args),
        Some(Command::TrainTextmap(args)) => train_textmap::run(&args),
        Some(Command::Bench(args)) => bench::run(&args),
        Some(Command::Serve(args)) => serve::run(&args),
        None if cli.plan.scene.is_none() && cli.plan.goal.is_none() => {
            Err(CliError::input("nothing to do: give --scene FILE --goal TEXT, or a subcommand (see --help)"))
        }
        None => plan::run(&cli.plan),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {}", e.message);
            e.code
        }
    }
}
