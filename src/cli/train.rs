//! `rearrange train`: trains the pose model on a dataset written by `gen-data`.

use super::CliError;
use crate::diffusion::Objective;
use crate::training::{train, TrainConfig};
use crate::dataset::read_examples;
use std::path::PathBuf;

/// Flags of `rearrange train`.
#[derive(clap::Args, Debug)]
pub struct TrainArgs {
    /// Dataset folder holding train.bin and val.bin (from `rearrange gen-data`).
    #[arg(long)]
    pub data: PathBuf,
    /// Output folder for weights (model.bpk + model.json), loss curve and checkpoints.
    #[arg(long)]
    pub out: PathBuf,
    /// Training objective (default: `--init`'s model's, else ddpm).
    #[arg(long, value_enum)]
    pub objective: Option<ObjectiveArg>,
    /// Stop cleanly after this many minutes (the learning-rate decay ends there).
    #[arg(long)]
    pub minutes: Option<f64>,
    /// Passes over the training set (upper bound when --minutes is given).
    #[arg(long, default_value_t = 1000)]
    pub epochs: usize,
    /// Hard cap on optimiser steps.
    #[arg(long)]
    pub max_steps: Option<usize>,
    /// Scenes per optimiser step.
    #[arg(long)]
    pub batch_size: Option<usize>,
    /// Peak learning rate.
    #[arg(long)]
    pub lr: Option<f64>,
    /// Use the tiny test architecture (seconds to train; for smoke tests only). With `--init`,
    /// the config stored beside those weights decides the architecture instead.
    #[arg(long)]
    pub tiny: bool,
    /// Use at most this many training scenes.
    #[arg(long)]
    pub limit: Option<usize>,
    /// Seed of every random choice.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Start afresh even when the output folder holds a checkpoint.
    #[arg(long)]
    pub no_resume: bool,
    /// Start from these weights (a `model.bpk` of the same architecture) instead of a seeded
    /// initialisation: a fine-tune. The model's config starts as the one stored beside them
    /// (`model.json`: architecture, objective and feature switches), so a flag left out keeps
    /// that model's setting rather than the default. Feature branches the flags add to it
    /// (e.g. `--wall-features true` on a model without) start with a zero output layer, so the
    /// fine-tune starts at that model's function. A resumed checkpoint takes precedence.
    #[arg(long)]
    pub init: Option<PathBuf>,
    /// DDPM's number of noise levels T (default: the config's, 100). The network reads the
    /// level as t/T, so a model trained at one T can be fine-tuned at a finer one.
    #[arg(long)]
    pub train_steps: Option<usize>,
    /// Give each object token its box gaps to the other objects
    /// (`InputFeatures::pair_features`; default: the config's default).
    #[arg(long)]
    pub pair_features: Option<bool>,
    /// Read the board-gap (and pair-gap) features' object extents from the completed proxy shapes stored in
    /// version-3 datasets (`InputFeatures::completed_extents`; default: the config's default).
    #[arg(long)]
    pub completed_extents: Option<bool>,
    /// Read each object's cloud and pose in its footprint frame (`InputFeatures::footprint_frames`;
    /// default: the config's default, off).
    #[arg(long)]
    pub footprint_frames: Option<bool>,
    /// Give each object token its box gaps to the shelf's back and side walls
    /// (`InputFeatures::wall_features`; default: the config's default, off).
    #[arg(long)]
    pub wall_features: Option<bool>,
    /// Condition each object token on its segment label, among the simulator catalogue's
    /// object names (`InputFeatures::labels`; other labels read "unknown"; default off).
    #[arg(long)]
    pub label_conditioning: Option<bool>,
    /// Weight of the overlap loss (objects' boxes overlapping more than in the data, on the
    /// network's clean-pose estimates; docs/architecture.md) added to the denoising loss;
    /// 0 (the default) trains without it.
    #[arg(long)]
    pub overlap_weight: Option<f64>,
    /// Power p of the overlap loss's weight per noise level, ᾱ^p: 1 (the default) is the
    /// shipped prior's; larger leaves out all but the nearly clean levels.
    #[arg(long)]
    pub overlap_power: Option<f64>,
    /// Weight of the support loss (objects' box bottoms farther from a board or object top
    /// than in the data, on the network's clean-pose estimates; docs/architecture.md) added to
    /// the denoising loss; 0 (the default) trains without it.
    #[arg(long)]
    pub support_weight: Option<f64>,
    /// Power p of the support loss's weight per noise level, ᾱ^p: 1 (the default) weighs the
    /// levels as the overlap loss does; larger leaves out all but the nearly clean ones.
    #[arg(long)]
    pub support_power: Option<f64>,
    /// Weight of the tilt loss (objects' resting faces tilted off the data's, on the network's
    /// clean-pose estimates; docs/architecture.md) added to the denoising loss; 0 (the
    /// default) trains without it.
    #[arg(long)]
    pub tilt_weight: Option<f64>,
    /// Power p of the tilt loss's weight per noise level, ᾱ^p (default 8: only the nearly
    /// clean levels).
    #[arg(long)]
    pub tilt_power: Option<f64>,
    /// Weight of the wall loss (objects' boxes reaching deeper into the shelf's back or side
    /// walls than in the data, on the network's clean-pose estimates; docs/architecture.md)
    /// added to the denoising loss; needs `--wall-features true`. 0 (the default) trains
    /// without it.
    #[arg(long)]
    pub wall_weight: Option<f64>,
    /// Power p of the wall loss's weight per noise level, ᾱ^p (default 8: only the nearly
    /// clean levels).
    #[arg(long)]
    pub wall_power: Option<f64>,
}

/// The config stored beside `--init`'s weights, the fine-tune's starting config; `None` for
/// weights without one (they then load strictly into the flags' architecture).
fn base_config(init: &std::path::Path) -> Result<Option<crate::model::ModelConfig>, CliError> {
    match crate::model::io::load_config(init) {
        Ok(base) => Ok(Some(base)),
        Err(crate::model::ModelError::MissingFile(_)) => Ok(None),
        Err(e) => Err(CliError::input(e.to_string())),
    }
}

/// `--objective` values.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum ObjectiveArg {
    Ddpm,
    Flow,
}

/// Runs training and prints the report's headline.
pub fn run(args: &TrainArgs) -> Result<i32, CliError> {
    let read = |name: &str| {
        let path = args.data.join(name);
        read_examples(&path).map_err(|e| CliError::input(format!("{}: {e}", path.display())))
    };
    let mut train_set = read("train.bin")?;
    let val_set = read("val.bin")?;
    if let Some(n) = args.limit {
        train_set.truncate(n);
    }
    let mut config = TrainConfig::default();
    if args.tiny {
        config.model = crate::model::ModelConfig::tiny();
    }
    if let Some(init) = &args.init {
        if let Some(base) = base_config(init)? {
            if args.tiny && base != config.model {
                eprintln!("note: --tiny is ignored: {}'s model.json decides the architecture", init.display());
            }
            config.model = base;
        }
    }
    if let Some(objective) = args.objective {
        config.model.objective = match objective {
            ObjectiveArg::Ddpm => Objective::Ddpm,
            ObjectiveArg::Flow => Objective::Flow,
        };
    }
    if let Some(t) = args.train_steps {
        config.model.train_steps = t;
    }
    if let Some(p) = args.pair_features {
        config.model.inputs.pair_features = p;
    }
    if let Some(c) = args.completed_extents {
        config.model.inputs.completed_extents = c;
    }
    if let Some(f) = args.footprint_frames {
        config.model.inputs.footprint_frames = f;
    }
    if let Some(w) = args.wall_features {
        config.model.inputs.wall_features = w;
    }
    if let Some(l) = args.label_conditioning {
        config.model.inputs.labels = if l { crate::catalog::catalog().iter().map(|o| o.name.to_string()).collect() } else { Vec::new() };
    }
    if let Some(w) = args.overlap_weight {
        config.overlap_weight = w;
    }
    if let Some(p) = args.overlap_power {
        config.overlap_power = p;
    }
    if let Some(w) = args.support_weight {
        config.support_weight = w;
    }
    if let Some(p) = args.support_power {
        config.support_power = p;
    }
    if let Some(w) = args.tilt_weight {
        config.tilt_weight = w;
    }
    if let Some(p) = args.tilt_power {
        config.tilt_power = p;
    }
    if let Some(w) = args.wall_weight {
        config.wall_weight = w;
    }
    if let Some(p) = args.wall_power {
        config.wall_power = p;
    }
    if config.model.inputs.completed_extents {
        // Objects whose scene's proxies could not be built read their seen points instead.
        let objects = || train_set.iter().chain(&val_set).flat_map(|e| &e.objects);
        let missing = objects().filter(|o| o.completed.is_empty()).count();
        let total = objects().count();
        if missing == total {
            return Err(CliError::input(format!(
                "--completed-extents needs a dataset with completed shapes (version 3); {} has none: regenerate it with `rearrange gen-data`",
                args.data.display()
            )));
        }
        if missing > 0 {
            eprintln!("note: {missing} of {total} objects have no completed shape (their scene's proxies could not be built); they read their seen points");
        }
    }
    config.epochs = args.epochs;
    config.time_budget_minutes = args.minutes;
    config.max_steps = args.max_steps;
    if let Some(b) = args.batch_size {
        config.batch_size = b;
    }
    if let Some(lr) = args.lr {
        config.lr = lr;
    }
    config.seed = args.seed;
    config.resume = !args.no_resume;
    config.init_weights = args.init.clone();
    config.progress = true;
    eprintln!("training on {} scenes, validating on {}", train_set.len(), val_set.len());
    let report = train(&config, &train_set, &val_set, &args.out).map_err(|e| CliError::input(e.to_string()))?;
    println!("{}", serde_json::to_string_pretty(&report).map_err(|e| CliError::input(e.to_string()))?);
    Ok(0)
}
