//! Diagnostic: how the objects of held-out scenes truly rest, per label. For every object of
//! the generated arrangement it tallies which way its catalogue z axis points (up, down or
//! sideways: a banana lies on its flat face with z up and on its curved back with z down) and
//! its tilt off the nearest stable facet; the whole true arrangement is then put through the
//! truth judge's settle, and its largest turn is reported per orientation of the object that
//! moved most. It answers whether a pose the prior keeps sampling (e.g. the upside-down banana
//! that rocks just past 5°) is one the data holds, and how near the limit it is there.
//!
//! `cargo run --release --example true_rest_poses -- [SCENES] [LABEL]` (default 200 scenes,
//! every label; `LABEL` also prints that label's objects one per line).
use rearrange::eval::judge::{judge_physics, GeneratedScene};
use rearrange::eval::{scene_objects, HELD_OUT_SEED_BASE};
use rearrange::sim::place::UPRIGHT_COS;
use std::collections::BTreeMap;

/// Which way an object's catalogue z axis points under its pose (`up`: its z component).
fn orientation(up: f32) -> &'static str {
    if up > UPRIGHT_COS {
        "z up"
    } else if up < -UPRIGHT_COS {
        "z down"
    } else {
        "z sideways"
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let scenes: u64 = args.get(1).map(|s| s.parse()).transpose()?.unwrap_or(200);
    let only = args.get(2).cloned();
    let mut counts: BTreeMap<(String, &'static str), usize> = BTreeMap::new();
    let mut turns: BTreeMap<(String, &'static str), Vec<f32>> = BTreeMap::new();
    for seed in HELD_OUT_SEED_BASE..HELD_OUT_SEED_BASE + scenes {
        let g = GeneratedScene::generate(seed, scene_objects(seed))?;
        let identity = vec![nalgebra::Matrix4::identity(); g.judge.segments.len()];
        let placed = g.judge.moved(&identity);
        let verdict = judge_physics(&g.judge, &identity);
        let culprit = verdict.settle.worst_segment;
        for (k, p) in placed.iter().enumerate() {
            let label = p.catalog().name.to_string();
            let up = p.up_z();
            let moved_most = culprit == Some(g.judge.segments[k]);
            if only.as_deref() == Some(label.as_str()) {
                println!("{seed} {label} up {up:.2} tilt {:.1} valid {} settle turn {:.1} deg (moved most: {moved_most})", p.resting_face_tilt_deg(), verdict.physically_valid, verdict.settle.max_turn_deg);
            }
            let key = (label, orientation(up));
            *counts.entry(key.clone()).or_default() += 1;
            if moved_most {
                turns.entry(key).or_default().push(verdict.settle.max_turn_deg);
            }
        }
    }
    println!("{scenes} held-out scenes, true arrangements: objects by label and orientation; largest settle turn where that object moved most");
    for (key, n) in &counts {
        let mut t = turns.get(key).cloned().unwrap_or_default();
        t.sort_by(|a, b| a.total_cmp(b));
        let q = |f: f64| t.get(((t.len().max(1) - 1) as f64 * f) as usize).copied().unwrap_or(f32::NAN);
        println!("{:<16} {:<10} {n:>5} objects; moved most in {:>4}, turn p50 {:.1} p90 {:.1} max {:.1} deg", key.0, key.1, t.len(), q(0.5), q(0.9), q(1.0));
    }
    Ok(())
}
