//! `rearrange serve --stdio` under load: requests from several concurrent writers, valid and
//! malformed mixed, each answered exactly once, the valid ones with the command line's plan.

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader, Write};
use std::process::{Command, Stdio};
use std::sync::{Arc, Mutex};

fn root() -> &'static str {
    env!("CARGO_MANIFEST_DIR")
}

/// The plan JSON without what differs between runs (timings) and between callers (the scene name).
fn comparable(mut plan: serde_json::Value) -> serde_json::Value {
    let o = plan.as_object_mut().unwrap();
    o.remove("timing_ms");
    o.remove("scene");
    plan
}

const CASES: [(&str, &str, u64); 4] = [
    ("scenes/shelf.ply", "mustard left of can", 0),
    ("scenes/shelf.ply", "the apple on the top shelf", 1),
    ("scenes/kitchen.ply", "put the mug left of the bowl but do not move the bowl", 2),
    ("scenes/five_objects.ply", "mug in front of cracker box", 3),
];

fn cli_plan(scene: &str, goal: &str, seed: u64) -> serde_json::Value {
    let seed = seed.to_string();
    let out = Command::new(env!("CARGO_BIN_EXE_rearrange")).current_dir(root()).args(["--scene", scene, "--goal", goal, "--json", "--samples", "8", "--retries", "0", "--seed", &seed]).output().unwrap();
    comparable(serde_json::from_slice(&out.stdout).unwrap())
}

#[test]
fn two_hundred_requests_from_four_writers_are_each_answered_once_with_the_cli_plan() {
    let mut child = Command::new(env!("CARGO_BIN_EXE_rearrange"))
        .current_dir(root())
        .args(["serve", "--stdio", "--workers", "2"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stdin = Arc::new(Mutex::new(child.stdin.take().unwrap()));
    // 4 writers × 50 requests: every fifth one valid (the four cases in turn), the rest
    // malformed in four ways.
    let writers: Vec<_> = (0..4)
        .map(|w| {
            let stdin = stdin.clone();
            std::thread::spawn(move || {
                for k in 0..50 {
                    let id = w * 50 + k;
                    let line = match k % 5 {
                        0 => {
                            let (scene, goal, seed) = CASES[(k / 5) % 4];
                            serde_json::json!({"id": id, "scene": scene, "goal": goal, "options": {"samples": 8, "retries": 0, "seed": seed}}).to_string()
                        }
                        1 => format!("{{\"id\": {id}, \"scene\": \"scenes/shelf.ply\""),
                        2 => serde_json::json!({"id": id, "scene": "scenes/shelf.ply", "goal": "the spaceship left of the can"}).to_string(),
                        3 => serde_json::json!({"id": id, "scene": "no/such.ply", "goal": "mustard left of can"}).to_string(),
                        _ => serde_json::json!({"id": id, "scene": "scenes/shelf.ply", "goal": "mustard left of can", "options": {"samples": 0}}).to_string(),
                    };
                    let mut s = stdin.lock().unwrap();
                    writeln!(s, "{line}").unwrap();
                }
            })
        })
        .collect();
    for w in writers {
        w.join().unwrap();
    }
    drop(stdin);
    let replies: Vec<serde_json::Value> = BufReader::new(child.stdout.take().unwrap()).lines().map(|l| serde_json::from_str(&l.unwrap()).unwrap()).collect();
    assert!(child.wait().unwrap().success());
    assert_eq!(replies.len(), 200, "one reply per request");
    let mut by_id: BTreeMap<i64, serde_json::Value> = BTreeMap::new();
    let mut unnamed = 0;
    for r in replies {
        match r["id"].as_i64() {
            Some(id) => assert!(by_id.insert(id, r).is_none(), "an id answered twice"),
            None => unnamed += 1,
        }
    }
    // The truncated JSON lines cannot give their id back; all others do.
    assert_eq!(unnamed, 40);
    assert_eq!(by_id.len(), 160);
    let expected: Vec<serde_json::Value> = CASES.iter().map(|(s, g, seed)| cli_plan(s, g, *seed)).collect();
    for (id, r) in &by_id {
        let k = id % 50;
        if k % 5 == 0 {
            let plan = r["plan"].clone();
            assert!(r.get("error").is_none(), "{r}");
            assert_eq!(comparable(plan), expected[((k / 5) % 4) as usize], "request {id}: the serve plan differs from the CLI's");
        } else {
            assert_eq!(r["error"]["kind"], "bad_input", "request {id}: {r}");
            assert!(!r["error"]["message"].as_str().unwrap().is_empty());
        }
    }
}

#[test]
fn an_inline_cloud_plans_like_its_file() {
    let scene = rearrange::read_ply(format!("{}/scenes/shelf.ply", root())).unwrap();
    let mut points = Vec::new();
    let mut segments = Vec::new();
    let mut labels = serde_json::Map::new();
    let mut env = Vec::new();
    for s in &scene.segments {
        for p in &s.points {
            points.push([p.x, p.y, p.z]);
            segments.push(s.id);
        }
        if s.is_env {
            env.push(s.id);
        } else {
            labels.insert(s.id.to_string(), s.label.clone().into());
        }
    }
    let camera = scene.camera.map(|c| [c.x, c.y, c.z]);
    let inline = serde_json::json!({"id": "inline", "scene": {"points": points, "segments": segments, "labels": labels, "env": env, "camera": camera}, "goal": "mustard left of can", "options": {"samples": 8, "retries": 0}});
    let file = serde_json::json!({"id": "file", "scene": "scenes/shelf.ply", "goal": "mustard left of can", "options": {"samples": 8, "retries": 0}});
    let mut child = Command::new(env!("CARGO_BIN_EXE_rearrange")).current_dir(root()).args(["serve", "--stdio", "--workers", "1"]).stdin(Stdio::piped()).stdout(Stdio::piped()).spawn().unwrap();
    {
        let mut stdin = child.stdin.take().unwrap();
        writeln!(stdin, "{inline}\n{file}").unwrap();
    }
    let out = child.wait_with_output().unwrap();
    let replies: Vec<serde_json::Value> = String::from_utf8_lossy(&out.stdout).lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(replies.len(), 2);
    let plan = |id: &str| comparable(replies.iter().find(|r| r["id"] == id).unwrap()["plan"].clone());
    assert_eq!(plan("inline"), plan("file"));
}

/// One HTTP/1.1 exchange on loopback: (status code, body).
fn http(port: u16, method: &str, path: &str, body: &str) -> (u16, String) {
    use std::io::Read;
    let mut s = std::net::TcpStream::connect(("127.0.0.1", port)).unwrap();
    write!(s, "{method} {path} HTTP/1.1\r\nHost: localhost\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}", body.len()).unwrap();
    let mut text = String::new();
    s.read_to_string(&mut text).unwrap();
    let status = text.split_whitespace().nth(1).and_then(|c| c.parse().ok()).unwrap_or(0);
    let body = text.split_once("\r\n\r\n").map(|(_, b)| b.to_string()).unwrap_or_default();
    (status, body)
}

#[test]
fn http_answers_concurrent_clients_and_stops_on_sigterm() {
    let mut child = Command::new(env!("CARGO_BIN_EXE_rearrange"))
        .current_dir(root())
        .args(["serve", "--http", "0", "--workers", "2"])
        .stderr(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let mut stderr = BufReader::new(child.stderr.take().unwrap());
    let mut line = String::new();
    stderr.read_line(&mut line).unwrap();
    let port: u16 = line.trim().rsplit(':').next().and_then(|p| p.parse().ok()).unwrap_or_else(|| panic!("no port in {line:?}"));
    assert!(line.contains("127.0.0.1"), "a bare port listens on loopback: {line}");
    assert_eq!(http(port, "GET", "/health", ""), (200, "{\"status\":\"ok\"}".to_string()));
    let expected = cli_plan(CASES[0].0, CASES[0].1, CASES[0].2);
    let clients: Vec<_> = (0..4)
        .map(|c| {
            std::thread::spawn(move || {
                (0..6)
                    .map(|k| {
                        let body = if k % 2 == 0 {
                            serde_json::json!({"id": c * 10 + k, "scene": CASES[0].0, "goal": CASES[0].1, "options": {"samples": 8, "retries": 0, "seed": CASES[0].2}}).to_string()
                        } else {
                            "{\"id\": 1, \"scene\": ".to_string()
                        };
                        (k, http(port, "POST", "/plan", &body))
                    })
                    .collect::<Vec<_>>()
            })
        })
        .collect();
    for c in clients {
        for (k, (status, body)) in c.join().unwrap() {
            let reply: serde_json::Value = serde_json::from_str(&body).unwrap_or_else(|e| panic!("{e}: {body}"));
            if k % 2 == 0 {
                assert_eq!(status, 200, "{body}");
                assert_eq!(comparable(reply["plan"].clone()), expected);
            } else {
                assert_eq!((status, reply["error"]["kind"].as_str()), (400, Some("bad_input")), "{body}");
            }
        }
    }
    let term = Command::new("kill").args(["-TERM", &child.id().to_string()]).status().unwrap();
    assert!(term.success());
    assert!(child.wait().unwrap().success(), "SIGTERM ends the server with exit 0");
}

#[test]
fn stdio_ends_on_sigterm_with_exit_zero() {
    let mut child = Command::new(env!("CARGO_BIN_EXE_rearrange")).current_dir(root()).args(["serve", "--stdio", "--workers", "1"]).stdin(Stdio::piped()).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    let mut stdin = child.stdin.take().unwrap();
    writeln!(stdin, "{}", serde_json::json!({"id": 7, "scene": "scenes/shelf.ply", "goal": "mustard left of can", "options": {"samples": 8, "retries": 0}})).unwrap();
    let mut out = BufReader::new(child.stdout.take().unwrap());
    let mut reply = String::new();
    out.read_line(&mut reply).unwrap();
    assert!(reply.contains("\"id\":7"), "{reply}");
    // stdin stays open: only the signal ends it.
    assert!(Command::new("kill").args(["-TERM", &child.id().to_string()]).status().unwrap().success());
    assert!(child.wait().unwrap().success());
    drop(stdin);
}
