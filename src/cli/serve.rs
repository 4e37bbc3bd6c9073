//! `rearrange serve --stdio`: plans requests with the models loaded once (`serve`).

use super::plan::PlanArgs;
use super::CliError;
use crate::plan::Planner;

/// Flags of `rearrange serve`.
#[derive(clap::Args, Debug)]
pub struct ServeArgs {
    /// One JSON request per line on stdin, one JSON reply per line on stdout
    /// (docs/formats.md "Serve requests").
    #[arg(long)]
    pub stdio: bool,
    /// Requests planned at a time (default: the machine's cores).
    #[arg(long)]
    pub workers: Option<usize>,
    /// The planner's configuration for every request (`options` of a request override seed,
    /// samples, top, retries, settle and move).
    #[command(flatten)]
    pub plan: PlanArgs,
}

/// Serves until stdin ends; exit 0 once every request read is answered.
pub fn run(args: &ServeArgs) -> Result<i32, CliError> {
    if !args.stdio {
        return Err(CliError::input("serve needs --stdio (requests on stdin, replies on stdout)"));
    }
    if args.plan.scene.is_some() || args.plan.goal.is_some() {
        return Err(CliError::input("serve reads its scenes and goals from the requests; drop --scene and --goal"));
    }
    let config = args.plan.config()?;
    let planner = Planner::load(&config).map_err(|e| CliError::input(e.to_string()))?;
    let workers = args.workers.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    if workers == 0 {
        return Err(CliError::input("--workers must be at least 1"));
    }
    let stdin = std::io::stdin().lock();
    let stdout = std::io::stdout();
    let answered = crate::serve::serve_lines(&planner, stdin, stdout, workers).map_err(|e| CliError::input(format!("stdin: {e}")))?;
    eprintln!("serve: answered {answered} requests");
    Ok(0)
}
