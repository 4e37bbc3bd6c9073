//! `rearrange serve`: the models loaded once, plans answered per request.
//!
//! The protocol (docs/formats.md "Serve requests"): one JSON [`Request`] per line in, one
//! JSON [`Reply`] per line out, matched by `id` (replies of parallel workers may come out of
//! request order). A request names a PLY file or carries the cloud inline
//! ([`SceneInput`]); `options` are [`PlanOptions`]. A plan comes back as the plan JSON of the
//! command line, `"feasible": false` included; a request that cannot be planned gets an
//! [`ErrorReply`] and the server goes on.

pub mod bench;
pub mod http;

use crate::geometry::Point;
use crate::plan::{PlanError, PlanOptions, PlanOutput, Planner};
use crate::scene::{read_ply, Scene, Segment};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::io::{BufRead, Read, Write};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;

/// Longest request line accepted (bytes): a 500 000-point cloud inline fits.
pub const MAX_REQUEST_BYTES: usize = 32 << 20;

/// One planning request.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Request {
    /// Any JSON value; echoed in the reply.
    #[serde(default)]
    pub id: serde_json::Value,
    /// The scene: a PLY path or the cloud itself.
    pub scene: SceneInput,
    /// The goal in English.
    pub goal: String,
    /// Per-request planner settings.
    #[serde(default)]
    pub options: PlanOptions,
}

/// A scene by file or inline.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(untagged)]
pub enum SceneInput {
    /// Path of a scene PLY (docs/formats.md), read by the server.
    Path(String),
    /// The cloud inline.
    Inline(InlineScene),
}

/// A segmented cloud inline: per-point positions and segment ids, labels by segment id, the
/// environment's segment ids and the camera position (shelf frame, metres).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InlineScene {
    /// `[x, y, z]` per point.
    pub points: Vec<[f32; 3]>,
    /// Segment id per point.
    pub segments: Vec<u32>,
    /// Label per object segment id (`{"1": "mug"}`); an object id without one is `segment_<id>`.
    #[serde(default)]
    pub labels: BTreeMap<String, String>,
    /// Segment ids of the environment (shelf).
    pub env: Vec<u32>,
    /// Camera position, when known.
    #[serde(default)]
    pub camera: Option<[f32; 3]>,
}

/// One reply: the plan or the error, with the request's id.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Reply {
    /// The request's `id` (null when the request could not be read).
    pub id: serde_json::Value,
    /// The plan JSON, feasible or not.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plan: Option<Box<PlanOutput>>,
    /// Why there is no plan.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<ErrorReply>,
}

/// Why a request got no plan.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ErrorReply {
    /// `bad_input` (the request, scene or goal), `infeasible` (the goal cannot be met with what
    /// may move) or `internal`.
    pub kind: String,
    /// The library's message, one line.
    pub message: String,
}

impl Reply {
    pub(crate) fn error(id: serde_json::Value, kind: &str, message: impl Into<String>) -> Reply {
        Reply { id, plan: None, error: Some(ErrorReply { kind: kind.into(), message: message.into() }) }
    }
}

impl InlineScene {
    /// The scene: points grouped by segment id (ascending), labelled (repeated labels made
    /// unique, [`Scene::with_unique_labels`]), `env` ids as environment.
    pub fn to_scene(&self) -> Result<Scene, String> {
        if self.points.len() != self.segments.len() {
            return Err(format!("{} points but {} segment ids", self.points.len(), self.segments.len()));
        }
        if let Some(p) = self.points.iter().find(|p| p.iter().any(|v| !v.is_finite())) {
            return Err(format!("a point is not finite: {p:?}"));
        }
        if let Some(c) = self.camera.filter(|c| c.iter().any(|v| !v.is_finite())) {
            return Err(format!("the camera position is not finite: {c:?}"));
        }
        let mut by_id: BTreeMap<u32, Vec<Point>> = BTreeMap::new();
        for (p, &id) in self.points.iter().zip(&self.segments) {
            by_id.entry(id).or_default().push(Point::new(p[0], p[1], p[2]));
        }
        let mut labels: BTreeMap<u32, String> = BTreeMap::new();
        for (k, v) in &self.labels {
            let id: u32 = k.parse().map_err(|_| format!("label key {k:?} is not a segment id"))?;
            labels.insert(id, v.clone());
        }
        let segments = by_id
            .into_iter()
            .map(|(id, points)| {
                let is_env = self.env.contains(&id);
                let label = labels.get(&id).cloned().unwrap_or_else(|| if is_env { "shelf env".into() } else { format!("segment_{id}") });
                Segment { id, label, is_env, points, colors: None }
            })
            .collect();
        Ok(Scene { segments, camera: self.camera.map(|c| Point::new(c[0], c[1], c[2])), warnings: Vec::new() }.with_unique_labels())
    }
}

/// The reply kind of a planning error.
fn error_kind(e: &PlanError) -> &'static str {
    match e {
        PlanError::Model(_) | PlanError::Sampler(_) | PlanError::TextGuidance(_) => "internal",
        PlanError::NothingMayMove(_) => "infeasible",
        _ => "bad_input",
    }
}

/// Answers one request line.
pub fn answer(planner: &Planner, line: &str) -> Reply {
    let request: Request = match serde_json::from_str(line) {
        Ok(r) => r,
        Err(e) => {
            // Echo the id when the line is JSON with one.
            let id = serde_json::from_str::<serde_json::Value>(line).ok().and_then(|v| v.get("id").cloned()).unwrap_or_default();
            return Reply::error(id, "bad_input", format!("request: {e}"));
        }
    };
    let (scene, name) = match &request.scene {
        SceneInput::Path(p) => match read_ply(p) {
            Ok(s) => (s, p.clone()),
            Err(e) => return Reply::error(request.id, "bad_input", format!("{p}: {e}")),
        },
        SceneInput::Inline(s) => match s.to_scene() {
            Ok(s) => (s, "inline".to_string()),
            Err(e) => return Reply::error(request.id, "bad_input", format!("scene: {e}")),
        },
    };
    match planner.plan_with(&scene, &request.goal, &request.options) {
        Ok(mut p) => {
            p.output.scene = name;
            Reply { id: request.id, plan: Some(Box::new(p.output)), error: None }
        }
        Err(e) => Reply::error(request.id, error_kind(&e), e.to_string()),
    }
}

/// Reads request lines from `input` and writes one reply line per request to `output`, with
/// `workers` requests planned at a time. Returns the number of replies once the input has
/// ended and every request read is answered, or, once `stop` is set (SIGTERM), as soon as the
/// requests being planned are answered (requests read but not started get no reply). A line
/// over [`MAX_REQUEST_BYTES`] or not UTF-8 gets an error reply.
pub fn serve_lines<R, W>(planner: &Planner, input: R, output: W, workers: usize, stop: &AtomicBool) -> usize
where
    R: BufRead + Send + 'static,
    W: Write + Send,
{
    let (tx, rx) = std::sync::mpsc::sync_channel::<Result<String, Reply>>(workers.max(1));
    // The reader runs on its own thread: a stop must not wait for a blocked read of stdin.
    std::thread::spawn(move || read_requests(input, tx));
    let rx = Mutex::new(rx);
    let out = Mutex::new(output);
    let answered = AtomicUsize::new(0);
    std::thread::scope(|scope| {
        for _ in 0..workers.max(1) {
            scope.spawn(|| loop {
                if stop.load(Ordering::SeqCst) {
                    break;
                }
                let next = match rx.lock() {
                    Ok(r) => r.recv_timeout(std::time::Duration::from_millis(100)),
                    Err(_) => break,
                };
                let item = match next {
                    Ok(item) => item,
                    Err(std::sync::mpsc::RecvTimeoutError::Timeout) => continue,
                    Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break,
                };
                let reply = match item {
                    Ok(line) => answer(planner, &line),
                    Err(reply) => reply,
                };
                let text = serde_json::to_string(&reply).unwrap_or_else(|e| format!("{{\"id\":null,\"error\":{{\"kind\":\"internal\",\"message\":\"{e}\"}}}}"));
                if let Ok(mut w) = out.lock() {
                    let _ = writeln!(w, "{text}").and_then(|_| w.flush());
                }
                answered.fetch_add(1, Ordering::SeqCst);
            });
        }
    });
    answered.load(Ordering::SeqCst)
}

/// Sends each request line of `input` (or the error reply of a line that cannot be one) to
/// the workers, until the input ends, cannot be read, or nobody listens.
fn read_requests<R: BufRead>(mut reader: R, tx: std::sync::mpsc::SyncSender<Result<String, Reply>>) {
    let mut buf = Vec::new();
    loop {
        buf.clear();
        let Ok(n) = (&mut reader).take(MAX_REQUEST_BYTES as u64 + 1).read_until(b'\n', &mut buf) else { break };
        if n == 0 {
            break;
        }
        let item = if buf.len() > MAX_REQUEST_BYTES && buf.last() != Some(&b'\n') {
            // Skip the rest of the oversized line.
            let mut sink = Vec::new();
            if reader.read_until(b'\n', &mut sink).is_err() {
                break;
            }
            Err(Reply::error(serde_json::Value::Null, "bad_input", format!("request longer than {MAX_REQUEST_BYTES} bytes")))
        } else {
            match String::from_utf8(std::mem::take(&mut buf)) {
                Ok(line) if line.trim().is_empty() => continue,
                Ok(line) => Ok(line),
                Err(_) => Err(Reply::error(serde_json::Value::Null, "bad_input", "request is not UTF-8")),
            }
        };
        if tx.send(item).is_err() {
            break;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn planning_errors_map_to_reply_kinds() {
        assert_eq!(error_kind(&PlanError::NothingMayMove(vec!["mug".into()])), "infeasible");
        assert_eq!(error_kind(&PlanError::Config("the number of samples must be at least 1".into())), "bad_input");
        assert_eq!(error_kind(&PlanError::Sampler("nan".into())), "internal");
    }

    #[test]
    fn an_inline_scene_groups_points_by_segment_and_refuses_mismatched_lengths() {
        let inline = InlineScene { points: vec![[0.0; 3], [1.0; 3], [2.0; 3]], segments: vec![3, 0, 3], labels: BTreeMap::from([("3".into(), "mug".into())]), env: vec![0], camera: None };
        let scene = inline.to_scene().unwrap();
        assert_eq!(scene.segments.iter().map(|s| (s.id, s.is_env, s.points.len(), s.label.as_str())).collect::<Vec<_>>(), [(0, true, 1, "shelf env"), (3, false, 2, "mug")]);
        let bad = InlineScene { segments: vec![0], ..inline };
        assert!(bad.to_scene().unwrap_err().contains("3 points but 1 segment ids"));
    }
}
