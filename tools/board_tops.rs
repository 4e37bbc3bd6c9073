//! Shelf-model diagnostic: the board tops the planner's `SceneModel` estimates against the
//! truth boards of held-out generated scenes, by how the board was seen (top face from above,
//! underside from below, or only its front edge: "inferred"), with the estimate before the
//! planner's refinements (`EnvModel::from_points_seen_from`) alongside, and the boards it
//! estimates where there is none.
//!
//! `cargo run --release --example board_tops -- [SCENES] [FIRST_SEED] [real]` (default 200 from
//! seed 7000000; `real`: the real-scan suite's scenes, `eval::real::build_real_scene`).
use rearrange::eval::{quantile, scene_objects, GeneratedScene, HELD_OUT_SEED_BASE};
use rearrange::physics::check::PLACEMENT_CLEARANCE_M;
use rearrange::{perception::EnvModel, physics::SceneModel};

/// Estimates further than this (m) from every truth board count as missed.
const MATCH_M: f32 = 0.05;

fn nearest(tops: impl Iterator<Item = f32>, z: f32) -> Option<(usize, f32)> {
    tops.enumerate().min_by(|a, b| (a.1 - z).abs().total_cmp(&(b.1 - z).abs())).filter(|(_, t)| (t - z).abs() < MATCH_M)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let n: u64 = std::env::args().nth(1).map(|s| s.parse()).transpose()?.unwrap_or(200);
    let first: u64 = std::env::args().nth(2).map(|s| s.parse()).transpose()?.unwrap_or(HELD_OUT_SEED_BASE);
    let real = std::env::args().nth(3).as_deref() == Some("real");
    let mut rows: Vec<(&str, f32, f32)> = Vec::new();
    let (mut missed, mut phantom) = (0, 0);
    for seed in first..first + n {
        let g = if real { rearrange::eval::real::build_real_scene(seed)? } else { GeneratedScene::generate(seed, scene_objects(seed))? };
        let model = SceneModel::build(&g.scene, &[])?;
        let raw = EnvModel::from_points_seen_from(&g.scene.env_points(), g.scene.camera.as_ref())?;
        let cam_z = g.scene.camera.map(|c| c.z).unwrap_or(f32::NAN);
        for b in &model.env.boards {
            if nearest(g.judge.boards.iter().map(|t| t.top_z), b.top_z).is_none() {
                println!("{seed}: estimated board at {:.4} matches no true board", b.top_z);
                phantom += 1;
            }
        }
        for (i, truth) in g.judge.boards.iter().enumerate() {
            let (Some((k, est)), Some((_, before))) = (nearest(model.env.boards.iter().map(|b| b.top_z), truth.top_z), nearest(raw.boards.iter().map(|b| b.top_z), truth.top_z)) else {
                println!("{seed} board {i}: top {:.4} missed", truth.top_z);
                missed += 1;
                continue;
            };
            let kind = if model.env.inferred.get(k).copied().unwrap_or(false) { "inferred" } else if cam_z > truth.top_z { "above" } else { "below" };
            // The estimate, without the clearance objects are set down with.
            let est = est - PLACEMENT_CLEARANCE_M;
            let (err, err_before) = (1000.0 * (est - truth.top_z), 1000.0 * (before - truth.top_z));
            println!("{seed} board {i}: top {:.4} {kind:8} camera {:+.3} m, error {err:+.1} mm (before refinement {err_before:+.1})", truth.top_z, cam_z - truth.top_z);
            rows.push((kind, err, err_before));
        }
    }
    println!("\n| seen | boards | p5 mm | p50 mm | p95 mm | min mm | max mm | > 5 mm low | > 5 mm high | > 5 mm low before refinement |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for kind in ["above", "below", "inferred"] {
        let e: Vec<f64> = rows.iter().filter(|r| r.0 == kind).map(|r| r.1 as f64).collect();
        if e.is_empty() {
            continue;
        }
        let q = |p: f64| quantile(&e, p).unwrap_or(f64::NAN);
        let low_before = rows.iter().filter(|r| r.0 == kind && r.2 < -5.0).count();
        println!(
            "| {kind} | {} | {:+.1} | {:+.1} | {:+.1} | {:+.1} | {:+.1} | {} | {} | {low_before} |",
            e.len(), q(0.05), q(0.5), q(0.95), q(0.0), q(1.0),
            e.iter().filter(|x| **x < -5.0).count(), e.iter().filter(|x| **x > 5.0).count()
        );
    }
    println!("\nmissed boards: {missed}; estimated boards matching no true board: {phantom}");
    Ok(())
}
