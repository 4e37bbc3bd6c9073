//! `rearrange sample --scene S --samples 32 --out FILE.json`: unguided samples of the prior.

use super::CliError;
use crate::plan::{PlannerConfig, PoseExpert};
use crate::prior::{sample_prior, DEFAULT_PRIOR_MODEL};
use crate::scene::{read_ply, write_atomically};
use std::path::PathBuf;

/// Flags of `rearrange sample`.
#[derive(clap::Args, Debug)]
pub struct SampleArgs {
    /// Scene PLY.
    #[arg(long)]
    pub scene: PathBuf,
    /// Number of samples.
    #[arg(long, default_value_t = 32)]
    pub samples: usize,
    /// Sampler steps (DDIM / flow); DDPM's full-T sampler with --sampler ddpm.
    #[arg(long)]
    pub steps: Option<usize>,
    /// Sampler.
    #[arg(long, value_enum)]
    pub sampler: Option<super::plan::SamplerArg>,
    /// Spacing of the DDIM / flow steps (default quadratic: `prior::PRIOR_SPACING`).
    #[arg(long, value_enum, default_value_t = crate::prior::PRIOR_SPACING)]
    pub spacing: crate::sampler::Spacing,
    /// Self-recurrence k per step: re-noise and repeat each step k times (default
    /// `prior::PRIOR_RECURRENCE`; 1 = plain DDIM / flow). Costs k network calls per step.
    #[arg(long, default_value_t = crate::prior::PRIOR_RECURRENCE)]
    pub recurrence: usize,
    /// DDIM η in [0, 1]: 0 deterministic, 1 fresh noise every step (default `prior::PRIOR_ETA`;
    /// flow samplers ignore it).
    #[arg(long, default_value_t = crate::prior::PRIOR_ETA)]
    pub eta: f64,
    /// Highest unit noise level (t / T) whose steps are repeated; steps above it run once
    /// (default `prior::PRIOR_RECURRENCE_MAX_LEVEL`; 1 repeats every step).
    #[arg(long, default_value_t = crate::prior::PRIOR_RECURRENCE_MAX_LEVEL)]
    pub recurrence_max_level: f64,
    /// Return the mean of the last step's clean estimates over its self-recurrence repeats
    /// (default `prior::PRIOR_LAST_STEP_MEAN`); false keeps the last repeat's.
    #[arg(long, default_value_t = crate::prior::PRIOR_LAST_STEP_MEAN, action = clap::ArgAction::Set)]
    pub last_step_mean: bool,
    /// Seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Model weights (default: the prior's DDPM model, `prior::DEFAULT_PRIOR_MODEL`); with an
    /// expert it predicts what `--expert-part` leaves (by default the translation).
    #[arg(long, default_value = DEFAULT_PRIOR_MODEL)]
    pub model: PathBuf,
    /// A second model that predicts `--expert-part` of the pose at the unit noise levels
    /// up to `--expert-below` (same objective and T as `--model`; `plan::PoseExpert`). The
    /// default is the footprint-frame model for the rotation at every level
    /// (`prior::DEFAULT_PRIOR_EXPERT`).
    #[arg(long, default_value = crate::prior::DEFAULT_PRIOR_EXPERT)]
    pub expert_model: PathBuf,
    /// Highest unit noise level (t / T) at which `--expert-model` predicts.
    #[arg(long, default_value_t = crate::prior::PRIOR_EXPERT_BELOW)]
    pub expert_below: f64,
    /// Which part of the pose `--expert-model` predicts (the rest comes from `--model`).
    #[arg(long, value_enum, default_value_t = crate::prior::PRIOR_EXPERT_PART)]
    pub expert_part: crate::diffusion::PosePart,
    /// Sample `--model` alone, without an expert.
    #[arg(long, conflicts_with_all = ["expert_model", "expert_below", "expert_part"])]
    pub no_expert: bool,
    /// Output JSON (`{"samples": [{"objects": [...]}]}`); stdout when absent.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Writes the samples.
pub fn run(args: &SampleArgs) -> Result<i32, CliError> {
    let plan_args = super::plan::PlanArgs {
        samples: args.samples,
        steps: args.steps,
        sampler: args.sampler,
        spacing: Some(args.spacing),
        seed: args.seed,
        model: args.model.clone(),
        ..Default::default()
    };
    let mut config: PlannerConfig = plan_args.config()?;
    config.sampler.recurrence = args.recurrence;
    config.sampler.eta = args.eta;
    config.sampler.last_step_mean = args.last_step_mean;
    config.sampler.recurrence_max_level = args.recurrence_max_level;
    config.expert = (!args.no_expert).then(|| PoseExpert { model: args.expert_model.clone(), below: args.expert_below, part: args.expert_part });
    // What the samples are: unguided, unchecked, one round, every object moved.
    config.guidance = crate::plan::GuidanceMode::None;
    config.settle = false;
    config.retry_rounds = 0;
    let scene = read_ply(&args.scene).map_err(|e| CliError::input(format!("{}: {e}", args.scene.display())))?;
    let samples = sample_prior(&scene, &config).map_err(CliError::input)?;
    let doc = serde_json::json!({
        "version": 1,
        "scene": args.scene.display().to_string(),
        "samples": samples.iter().map(|objects| serde_json::json!({ "objects": objects })).collect::<Vec<_>>(),
        "config": config,
    });
    let text = serde_json::to_string_pretty(&doc).map_err(CliError::input)? + "\n";
    match &args.out {
        Some(out) => write_atomically(out, text.as_bytes()).map_err(|e| CliError::input(format!("{}: {e}", out.display())))?,
        None => print!("{text}"),
    }
    Ok(0)
}
