//! The project's PLY reader (`scene::read_ply_bytes`) against the ecosystem's `ply-rs-bw`
//! (the crate rerun already depends on): wall time on one large binary scene, and what each
//! does with the malformed corpus (tests/malformed) and the fuzzers' PLY regressions
//! (tests/fuzz_corpus/ply_reader). The `ply-rs-bw` path reads the header and the vertex
//! element with a typed element (its fast path, no per-vertex maps), then groups points by
//! segment and takes labels from the header comments, as the project's reader does. The
//! corpus table compares the readers alone; its last line counts the files each accepts once
//! the scene is also validated as a plan would (`Scene::validate`).
//!
//! `cargo run --release --example ply_compare -- [POINTS] [REPEATS]` (default 5000000, 3)

use ply_rs_bw::parser::Parser;
use ply_rs_bw::ply::{Property, PropertyAccess};
use rearrange::geometry::Point;
use rearrange::scene::{ply_bytes, read_ply_bytes, PlyEncoding, Scene, Segment};
use std::collections::BTreeMap;
use std::time::Instant;

/// One vertex as `ply-rs-bw` fills it.
#[derive(Default)]
struct Vertex {
    p: [f32; 3],
    segment: i64,
}

impl PropertyAccess for Vertex {
    fn new() -> Self {
        Vertex::default()
    }

    fn set_property(&mut self, name: &str, property: Property) {
        let value = match property {
            Property::Float(v) => v as f64,
            Property::Double(v) => v,
            Property::Int(v) => v as f64,
            Property::UInt(v) => v as f64,
            Property::Short(v) => v as f64,
            Property::UShort(v) => v as f64,
            Property::Char(v) => v as f64,
            Property::UChar(v) => v as f64,
            _ => return,
        };
        match name {
            "x" => self.p[0] = value as f32,
            "y" => self.p[1] = value as f32,
            "z" => self.p[2] = value as f32,
            "segment" => self.segment = value as i64,
            _ => {}
        }
    }
}

/// A scene read with `ply-rs-bw`: points grouped by segment, labels and `env` flags from the
/// `comment segment ID LABEL [env]` lines, the camera from `comment camera X Y Z`.
fn read_with_ply_rs(bytes: &[u8]) -> Result<Scene, String> {
    let parser = Parser::<Vertex>::new();
    let mut reader = std::io::BufReader::new(bytes);
    let header = parser.read_header(&mut reader).map_err(|e| e.to_string())?;
    let mut labels: BTreeMap<u32, (String, bool)> = BTreeMap::new();
    let mut camera = None;
    for c in &header.comments {
        let words: Vec<&str> = c.split_whitespace().collect();
        match words.as_slice() {
            ["segment", id, label, rest @ ..] => {
                let id: u32 = id.parse().map_err(|_| format!("bad segment id in comment {c:?}"))?;
                labels.insert(id, (label.to_string(), rest.contains(&"env")));
            }
            ["camera", x, y, z] => camera = Some(Point::new(x.parse().map_err(|_| "bad camera")?, y.parse().map_err(|_| "bad camera")?, z.parse().map_err(|_| "bad camera")?)),
            _ => {}
        }
    }
    let mut groups: BTreeMap<u32, Vec<Point>> = BTreeMap::new();
    for (name, def) in &header.elements {
        let elements = parser.read_payload_for_element(&mut reader, def, &header).map_err(|e| e.to_string())?;
        if name == "vertex" {
            for v in elements {
                let id = u32::try_from(v.segment).map_err(|_| format!("segment id {} out of range", v.segment))?;
                groups.entry(id).or_default().push(Point::new(v.p[0], v.p[1], v.p[2]));
            }
        }
    }
    let segments = groups
        .into_iter()
        .map(|(id, points)| {
            let (label, is_env) = labels.get(&id).cloned().unwrap_or_else(|| (format!("segment_{id}"), false));
            Segment { id, label, is_env, points, colors: None }
        })
        .collect();
    Ok(Scene { segments, camera, warnings: Vec::new() })
}

/// A synthetic scene of `n` points: a shelf segment and four objects.
fn big_scene(n: usize) -> Scene {
    let mut segments: Vec<Segment> = (0..5u32).map(|id| Segment { id, label: if id == 0 { "shelf".into() } else { format!("object_{id}") }, is_env: id == 0, points: Vec::new(), colors: None }).collect();
    for i in 0..n {
        let t = i as f32 / n as f32;
        segments[i % 5].points.push(Point::new(0.5 + 0.3 * t, (i % 977) as f32 * 1e-3 - 0.4, (i % 613) as f32 * 1e-3));
    }
    Scene { segments, camera: Some(Point::new(-1.0, 0.0, 1.0)), warnings: Vec::new() }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn first_line(s: &str) -> String {
    s.lines().next().unwrap_or("").chars().take(90).collect()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().map(|s| s.parse()).transpose()?.unwrap_or(5_000_000);
    let repeats: usize = args.next().map(|s| s.parse()).transpose()?.unwrap_or(3);
    let bytes = ply_bytes(&big_scene(n), PlyEncoding::BinaryLittleEndian);
    println!("binary little-endian scene: {n} points, {:.1} MB", bytes.len() as f64 / 1e6);
    let time = |f: &dyn Fn() -> Result<Scene, String>| -> Result<f64, String> {
        let mut ms = Vec::new();
        for _ in 0..repeats {
            let t0 = Instant::now();
            let scene = f()?;
            ms.push(t0.elapsed().as_secs_f64() * 1e3);
            assert_eq!(scene.segments.iter().map(|s| s.points.len()).sum::<usize>(), n);
        }
        Ok(median(ms))
    };
    let ours = time(&|| read_ply_bytes(&bytes).map_err(|e| e.to_string()))?;
    let theirs = time(&|| read_with_ply_rs(&bytes))?;
    println!("| reader | median of {repeats} (ms) |\n|---|---|\n| scene::read_ply_bytes | {ours:.0} |\n| ply-rs-bw 3.0 + grouping | {theirs:.0} |");

    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests");
    let mut files: Vec<std::path::PathBuf> = Vec::new();
    for dir in ["malformed", "fuzz_corpus/ply_reader"] {
        let mut found: Vec<_> = std::fs::read_dir(root.join(dir))?.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.is_file() && p.extension().is_none_or(|e| e != "md")).collect();
        found.sort();
        files.extend(found);
    }
    println!("\n| file | scene::read_ply_bytes | ply-rs-bw |\n|---|---|---|");
    let (mut both_reject, mut only_ours, mut only_theirs, mut panics, mut valid_ours, mut valid_theirs) = (0, 0, 0, 0, 0, 0);
    for f in &files {
        let data = std::fs::read(f)?;
        let ours = read_ply_bytes(&data).map_err(|e| e.to_string());
        let theirs_scene = std::panic::catch_unwind(|| read_with_ply_rs(&data)).unwrap_or_else(|_| Err("PANIC".to_string()));
        let valid = |r: &Result<Scene, String>| r.as_ref().is_ok_and(|s| s.validate().is_ok());
        valid_ours += valid(&ours) as usize;
        valid_theirs += valid(&theirs_scene) as usize;
        let ours = ours.map(|_| ());
        let theirs = theirs_scene.map(|_| ());
        panics += theirs.as_ref().err().is_some_and(|e| e == "PANIC") as usize;
        match (&ours, &theirs) {
            (Err(_), Err(_)) => both_reject += 1,
            (Err(_), Ok(())) => only_ours += 1,
            (Ok(()), Err(_)) => only_theirs += 1,
            _ => {}
        }
        let show = |r: &Result<(), String>| r.as_ref().map_or_else(|e| format!("error: {}", first_line(e)), |_| "accepted".to_string());
        println!("| {} | {} | {} |", f.strip_prefix(&root).unwrap_or(f).display(), show(&ours), show(&theirs));
    }
    println!("\n{} files: both readers reject {both_reject}, only ours rejects {only_ours}, only ply-rs-bw rejects {only_theirs}, ply-rs-bw panics on {panics}; valid scenes after Scene::validate: ours {valid_ours}, ply-rs-bw {valid_theirs}", files.len());
    Ok(())
}
