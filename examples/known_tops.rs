//! Shelf-model diagnostic: how far below its board's true top the known-shape bound of each
//! fitted object lies (`check::known_bottom_bound`: its highest seen point less its catalogue
//! height at the fitted pose), by how the board was seen. The bound must not lie above the
//! truth by more than `check::KNOWN_TOP_SLACK_M` plus the placement clearance on boards seen
//! from below, where `SceneModel::build` raises the board to it.
//!
//! `cargo run --release --example known_tops -- [SCENES] [FIRST_SEED]` (default 200 from seed 7000000).
use rearrange::eval::{quantile, scene_objects, GeneratedScene, HELD_OUT_SEED_BASE};
use rearrange::physics::check::{known_bottom_bound, KNOWN_TOP_SLACK_M};
use rearrange::physics::SceneModel;

/// Truth boards further than this (m) from the fitted bottom are not the object's board.
const MATCH_M: f32 = 0.05;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let n: u64 = std::env::args().nth(1).map(|s| s.parse()).transpose()?.unwrap_or(200);
    let first: u64 = std::env::args().nth(2).map(|s| s.parse()).transpose()?.unwrap_or(HELD_OUT_SEED_BASE);
    let mut rows: Vec<(&str, f32)> = Vec::new();
    for seed in first..first + n {
        let g = GeneratedScene::generate(seed, scene_objects(seed))?;
        let model = SceneModel::build(&g.scene, &[])?;
        let cam_z = g.scene.camera.map(|c| c.z).unwrap_or(f32::NAN);
        for (o, seg) in model.objects.iter().zip(g.scene.objects()) {
            let Some(bound) = known_bottom_bound(o, &seg.points) else { continue };
            let bottom = o.centroid.z + o.local_bounds.min.z;
            let Some(truth) = g.judge.boards.iter().map(|b| b.top_z).filter(|t| (t - bottom).abs() < MATCH_M).min_by(|a, b| (a - bottom).abs().total_cmp(&(b - bottom).abs())) else {
                continue;
            };
            let inferred = model.env.boards.iter().zip(&model.env.inferred).any(|(b, &inf)| inf && (b.top_z - truth).abs() < MATCH_M);
            let kind = if inferred { "inferred" } else if cam_z > truth { "above" } else { "below" };
            let err = 1000.0 * (bound - truth);
            println!("{seed} {}: {kind:8} bound {err:+.1} mm from the true top", o.label);
            rows.push((kind, err));
        }
    }
    println!("\n| board seen | fitted objects | p5 mm | p50 mm | p95 mm | max mm | above the top by > {:.0} mm |", 1000.0 * KNOWN_TOP_SLACK_M);
    println!("|---|---|---|---|---|---|---|");
    for kind in ["above", "below", "inferred"] {
        let e: Vec<f64> = rows.iter().filter(|r| r.0 == kind).map(|r| r.1 as f64).collect();
        if e.is_empty() {
            continue;
        }
        let q = |p: f64| quantile(&e, p).unwrap_or(f64::NAN);
        let over = e.iter().filter(|x| **x > 1000.0 * KNOWN_TOP_SLACK_M as f64).count();
        println!("| {kind} | {} | {:+.1} | {:+.1} | {:+.1} | {:+.1} | {over} |", e.len(), q(0.05), q(0.5), q(0.95), q(1.0));
    }
    Ok(())
}
