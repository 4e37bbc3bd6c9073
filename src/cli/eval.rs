//! `rearrange eval`: the benchmark harness on held-out generated scenes (see `eval`).

use super::CliError;
use crate::eval::agreement::run_agreement;
use crate::eval::harness::{default_config, run_suite, EvalSettings, Suite, DEFAULT_DDPM_MODEL, DEFAULT_FLOW_MODEL};
use crate::eval::prior::run_prior;
use crate::eval::report::{agreement_markdown, prior_markdown, prior_plots, push_plot_links, suite_markdown, suite_plots, write_json, write_text};
use crate::sampler::Spacing;
use crate::eval::HELD_OUT_SEED_BASE;
use std::path::PathBuf;

/// `--suite` values.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum SuiteArg {
    /// The default planner configuration.
    Default,
    /// DDIM / DDPM full T / flow at 1..32 steps.
    Samplers,
    /// Forward-only, +backward, +recurrence, unguided rejection at equal evaluations.
    Guidance,
    /// Default vs unguided rejection vs the optimisation-only baseline.
    Baseline,
    /// Relational vs sbert guidance, plus SBERT cosines of contrasting goals.
    Language,
    /// All planner comparisons.
    All,
    /// Prior-sample quality vs random stable-pose placement.
    Prior,
    /// Proxy-check agreement with the truth verdict.
    Agreement,
    /// Parse accuracy on the goal corpus, per style (no model, no scenes).
    Corpus,
    /// Goals that already hold on each scene: the share of zero-motion plans.
    Held,
    /// Shelves of real scanned objects (half with objects no catalogue holds), sensor noise,
    /// a builder apart from the training generator; seeds from 9000000.
    Real,
    /// The same scenes moved rigidly (random motions, the camera's optical frame): the share
    /// of plans equal to the original's, and joint success per frame.
    Frames,
}

/// Flags of `rearrange eval`.
#[derive(clap::Args, Debug)]
pub struct EvalArgs {
    /// Which comparison to run.
    #[arg(long, value_enum, default_value = "default")]
    pub suite: SuiteArg,
    /// Held-out scenes.
    #[arg(long, default_value_t = 50)]
    pub scenes: usize,
    /// First held-out scene seed (training uses dataset seeds from 1000000) [default: 7000000,
    /// 9000000 for the real suite].
    #[arg(long)]
    pub seed_base: Option<u64>,
    /// Candidates per plan (prior suite: samples per scene).
    #[arg(long, default_value_t = 32)]
    pub samples: usize,
    /// Sampler steps of the default configuration.
    #[arg(long, default_value_t = crate::plan::DEFAULT_PLAN_STEPS)]
    pub steps: usize,
    /// Planner seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Spacing of the DDIM / flow steps of every configuration (default: the planner's for
    /// planning suites, `rearrange sample`'s for the prior suite).
    #[arg(long, value_enum)]
    pub spacing: Option<Spacing>,
    /// Universal Guidance self-recurrence k of the guided configurations.
    #[arg(long, default_value_t = crate::guidance::DEFAULT_RECURRENCE)]
    pub recurrence: usize,
    /// Retry rounds of every planner configuration (the planner's --retries).
    #[arg(long, default_value_t = crate::plan::DEFAULT_RETRY_ROUNDS)]
    pub retries: usize,
    /// DDPM model weights (default: the planner's, `plan::DEFAULT_MODEL`, and for the prior
    /// suite `rearrange sample`'s, `prior::DEFAULT_PRIOR_MODEL`).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Expert of the prior suite's `-expert` rows, which sample like `rearrange sample`
    /// (the rotation from this model at every level; `prior::DEFAULT_PRIOR_EXPERT`).
    #[arg(long, default_value = crate::prior::DEFAULT_PRIOR_EXPERT)]
    pub prior_expert: PathBuf,
    /// Leave the prior suite's `-expert` rows out.
    #[arg(long, conflicts_with = "prior_expert")]
    pub no_prior_expert: bool,
    /// Prior suite only: the rows to run, by setting name or group, comma-separated (e.g.
    /// `ddpm,ddpm-full,flow` for the plain step sweep without the recurrence rows, which take
    /// hours); default all. The random-placement baseline always runs.
    #[arg(long, value_delimiter = ',')]
    pub prior_rows: Vec<String>,
    /// Flow-matching model weights.
    #[arg(long, default_value = DEFAULT_FLOW_MODEL)]
    pub flow_model: PathBuf,
    /// Unguided prior samples added per scene to the agreement study (0 = none).
    #[arg(long, default_value_t = 8)]
    pub agreement_prior: usize,
    /// Output folder (JSON, Markdown, PNG).
    #[arg(long, default_value = "runs/eval")]
    pub out: PathBuf,
    /// Hide the progress bars.
    #[arg(long)]
    pub no_progress: bool,
    /// Goal corpus of the corpus suite (JSONL: goal, style, relations).
    #[arg(long, default_value = crate::eval::corpus::GOAL_CORPUS)]
    pub corpus: PathBuf,
}

/// Runs the chosen comparison, writes `<out>/<suite>.{json,md}` and plots, prints the table.
pub fn run(args: &EvalArgs) -> Result<i32, CliError> {
    let seed_base = args.seed_base.unwrap_or(if matches!(args.suite, SuiteArg::Real) { crate::eval::real::REAL_SEED_BASE } else { HELD_OUT_SEED_BASE });
    let settings = EvalSettings {
        scenes: args.scenes,
        seed_base,
        ddpm_model: args.model.clone().unwrap_or_else(|| {
            PathBuf::from(if matches!(args.suite, SuiteArg::Prior) { crate::prior::DEFAULT_PRIOR_MODEL } else { DEFAULT_DDPM_MODEL })
        }),
        flow_model: args.flow_model.clone(),
        samples: args.samples,
        default_steps: args.steps,
        recurrence: args.recurrence,
        seed: args.seed,
        retries: args.retries,
        spacing: args.spacing,
        prior_expert: (!args.no_prior_expert).then(|| args.prior_expert.clone()),
        prior_rows: args.prior_rows.clone(),
        progress: !args.no_progress,
    };
    let out = &args.out;
    std::fs::create_dir_all(out).map_err(|e| CliError::input(format!("{}: {e}", out.display())))?;
    let fail = |e: crate::eval::EvalError| CliError::input(e.to_string());
    let (name, md) = match args.suite {
        SuiteArg::Prior => {
            let rows = run_prior(&settings).map_err(fail)?;
            write_json(&out.join("prior.json"), &rows).map_err(fail)?;
            let plots = prior_plots(out, &rows).map_err(fail)?;
            let mut md = prior_markdown(&rows);
            push_plot_links(&mut md, &plots);
            ("prior".to_string(), md)
        }
        SuiteArg::Corpus => {
            let goals = crate::eval::corpus::read_corpus(&args.corpus).map_err(fail)?;
            let r = crate::eval::corpus::corpus_accuracy(&goals);
            write_json(&out.join("corpus.json"), &r).map_err(fail)?;
            ("corpus".to_string(), crate::eval::corpus::corpus_markdown(&r))
        }
        SuiteArg::Held => {
            let r = crate::eval::intent::run_held_goals(&settings).map_err(fail)?;
            write_json(&out.join("held.json"), &r).map_err(fail)?;
            ("held".to_string(), crate::eval::intent::held_goal_markdown(&r, &settings))
        }
        SuiteArg::Frames => {
            let r = crate::eval::frames::run_frames(&settings).map_err(fail)?;
            write_json(&out.join("frames.json"), &r).map_err(fail)?;
            ("frames".to_string(), crate::eval::frames::frames_markdown(&r, &settings))
        }
        SuiteArg::Real => {
            let r = crate::eval::real::run_real(&settings).map_err(fail)?;
            write_json(&out.join("real.json"), &r).map_err(fail)?;
            ("real".to_string(), crate::eval::real::real_markdown(&r))
        }
        SuiteArg::Agreement => {
            let pc = default_config(&settings);
            let prior_cfg = crate::plan::PlannerConfig { sampler: crate::sampler::SamplerConfig { steps: 8, ..pc.sampler.clone() }, ..pc };
            let a = run_agreement(seed_base, args.scenes, args.agreement_prior, prior_cfg.model.exists().then_some(&prior_cfg), !args.no_progress).map_err(fail)?;
            write_json(&out.join("agreement.json"), &a).map_err(fail)?;
            ("agreement".to_string(), agreement_markdown(&a))
        }
        s => {
            let suite = match s {
                SuiteArg::Samplers => Suite::Samplers,
                SuiteArg::Guidance => Suite::Guidance,
                SuiteArg::Baseline => Suite::Baseline,
                SuiteArg::All => Suite::All,
                SuiteArg::Language => Suite::Language,
                _ => Suite::Default,
            };
            let r = run_suite(suite, &settings).map_err(fail)?;
            let name = format!("{suite:?}").to_lowercase();
            write_json(&out.join(format!("{name}.json")), &r).map_err(fail)?;
            let plots = suite_plots(out, &r).map_err(fail)?;
            let mut md = suite_markdown(&r);
            push_plot_links(&mut md, &plots);
            if suite == Suite::Language {
                let encoder = crate::model::SentenceEncoder::load(&default_config(&settings).sentence_encoder).map_err(CliError::input)?;
                let rows = crate::eval::language::contrast_cosines(&encoder).map_err(CliError::input)?;
                write_json(&out.join("contrast.json"), &rows).map_err(fail)?;
                md.push_str(&crate::eval::language::contrast_markdown(&rows));
            }
            (name, md)
        }
    };
    write_text(&out.join(format!("{name}.md")), &md).map_err(fail)?;
    println!("{md}");
    Ok(0)
}
