//! `rearrange serve --http ADDR`: the request protocol of [`super`] over HTTP/1.1 with axum
//! (tokio's own HTTP stack, the most used Rust server framework): `POST /plan` with a
//! [`super::Request`] body answers a [`super::Reply`], `GET /health` answers
//! `{"status": "ok"}`. Planning runs on blocking threads, at most `workers` at a time.

use super::{answer, Reply, MAX_REQUEST_BYTES};
use crate::plan::Planner;
use axum::extract::{DefaultBodyLimit, State};
use axum::http::StatusCode;
use axum::routing::{get, post};
use axum::{Json, Router};
use std::net::SocketAddr;
use std::sync::Arc;
use tokio::sync::Semaphore;

/// What every handler shares: the planner and the permits of the workers.
#[derive(Clone)]
struct Shared {
    planner: Arc<Planner>,
    workers: Arc<Semaphore>,
}

/// The address `--http` means: a bare port is on the loopback interface; any other
/// interface only when written out (`0.0.0.0:8080`).
pub fn listen_address(spec: &str) -> Result<SocketAddr, String> {
    if let Ok(port) = spec.parse::<u16>() {
        return Ok(SocketAddr::from(([127, 0, 0, 1], port)));
    }
    spec.parse().map_err(|_| format!("--http {spec:?}: give a port (loopback) or an address such as 127.0.0.1:8080"))
}

/// HTTP status of a reply: 200 with a plan (feasible or not), 400 bad input, 422 a goal that
/// cannot be met with what may move, 500 internal.
fn status(reply: &Reply) -> StatusCode {
    match reply.error.as_ref().map(|e| e.kind.as_str()) {
        None => StatusCode::OK,
        Some("bad_input") => StatusCode::BAD_REQUEST,
        Some("infeasible") => StatusCode::UNPROCESSABLE_ENTITY,
        Some(_) => StatusCode::INTERNAL_SERVER_ERROR,
    }
}

async fn plan(State(shared): State<Shared>, body: axum::body::Bytes) -> (StatusCode, Json<Reply>) {
    let Ok(_permit) = shared.workers.clone().acquire_owned().await else {
        return (StatusCode::SERVICE_UNAVAILABLE, Json(Reply::error(serde_json::Value::Null, "internal", "the server is shutting down")));
    };
    let reply = match String::from_utf8(body.to_vec()) {
        Ok(text) => {
            let planner = shared.planner.clone();
            tokio::task::spawn_blocking(move || answer(&planner, &text)).await.unwrap_or_else(|e| Reply::error(serde_json::Value::Null, "internal", format!("planning task: {e}")))
        }
        Err(_) => Reply::error(serde_json::Value::Null, "bad_input", "request is not UTF-8"),
    };
    (status(&reply), Json(reply))
}

/// Serves on `addr` until SIGTERM or Ctrl-C, then finishes the requests in flight.
pub async fn serve_http(planner: Arc<Planner>, addr: SocketAddr, workers: usize, ready: impl FnOnce(SocketAddr)) -> std::io::Result<()> {
    let shared = Shared { planner, workers: Arc::new(Semaphore::new(workers.max(1))) };
    let app = Router::new()
        .route("/plan", post(plan))
        .route("/health", get(|| async { Json(serde_json::json!({"status": "ok"})) }))
        .layer(DefaultBodyLimit::max(MAX_REQUEST_BYTES))
        .with_state(shared);
    let listener = tokio::net::TcpListener::bind(addr).await?;
    ready(listener.local_addr()?);
    axum::serve(listener, app).with_graceful_shutdown(shutdown()).await
}

/// Resolves on SIGTERM or Ctrl-C.
pub async fn shutdown() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! {
        _ = ctrl_c => {},
        _ = term => {},
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bare_port_listens_on_loopback_only() {
        assert_eq!(listen_address("8080").unwrap(), SocketAddr::from(([127, 0, 0, 1], 8080)));
        assert_eq!(listen_address("0.0.0.0:9000").unwrap(), SocketAddr::from(([0, 0, 0, 0], 9000)));
        assert!(listen_address("localhost:x").is_err());
    }
}
