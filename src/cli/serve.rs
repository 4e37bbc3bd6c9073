//! `rearrange serve --stdio | --http ADDR`: plans requests with the models loaded once (`serve`).

use super::plan::PlanArgs;
use super::CliError;
use crate::plan::Planner;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Flags of `rearrange serve`.
#[derive(clap::Args, Debug)]
pub struct ServeArgs {
    /// One JSON request per line on stdin, one JSON reply per line on stdout
    /// (docs/formats.md "Serve requests").
    #[arg(long, conflicts_with = "http")]
    pub stdio: bool,
    /// Serve HTTP on this address: `POST /plan`, `GET /health`. A bare port listens on
    /// 127.0.0.1 only; another interface must be written out (`0.0.0.0:8080`).
    #[arg(long, value_name = "PORT|ADDR:PORT")]
    pub http: Option<String>,
    /// Requests planned at a time (default: the machine's cores).
    #[arg(long)]
    pub workers: Option<usize>,
    /// The planner's configuration for every request (`options` of a request override seed,
    /// samples, top, retries, settle and move).
    #[command(flatten)]
    pub plan: PlanArgs,
}

/// Serves until stdin ends (stdio) or SIGTERM / Ctrl-C; exit 0 once the requests in flight
/// are answered.
pub fn run(args: &ServeArgs) -> Result<i32, CliError> {
    if !args.stdio && args.http.is_none() {
        return Err(CliError::input("serve needs --stdio (requests on stdin, replies on stdout) or --http PORT"));
    }
    if args.plan.scene.is_some() || args.plan.goal.is_some() {
        return Err(CliError::input("serve reads its scenes and goals from the requests; drop --scene and --goal"));
    }
    let addr = args.http.as_deref().map(crate::serve::http::listen_address).transpose().map_err(CliError::input)?;
    let workers = args.workers.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    if workers == 0 {
        return Err(CliError::input("--workers must be at least 1"));
    }
    let config = args.plan.config()?;
    let planner = Arc::new(Planner::load(&config).map_err(|e| CliError::input(e.to_string()))?);
    let runtime = tokio::runtime::Builder::new_multi_thread().worker_threads(1).enable_all().build().map_err(|e| CliError { code: super::EXIT_INTERNAL, message: format!("runtime: {e}") })?;
    match addr {
        Some(addr) => {
            let served = runtime.block_on(crate::serve::http::serve_http(planner, addr, workers, |bound| eprintln!("serve: listening on http://{bound}")));
            served.map_err(|e| CliError::input(format!("--http {addr}: {e}")))?;
            eprintln!("serve: stopped");
        }
        None => {
            let stop = Arc::new(AtomicBool::new(false));
            let on_signal = stop.clone();
            runtime.spawn(async move {
                crate::serve::http::shutdown().await;
                on_signal.store(true, Ordering::SeqCst);
            });
            let answered = crate::serve::serve_lines(&planner, std::io::BufReader::new(std::io::stdin()), std::io::stdout(), workers, &stop);
            eprintln!("serve: answered {answered} requests");
        }
    }
    Ok(0)
}
