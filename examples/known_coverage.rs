//! Diagnostic: which objects of the held-out scenes get a trusted known-shape fit
//! ([`ObjectProxy::known_pose`]), per label, and how far the fitted pose is from the true one
//! (median and 90th percentile of the position error, in mm).
//!
//! `cargo run --release --example known_coverage -- [SCENES]`
use rearrange::eval::judge::GeneratedScene;
use rearrange::eval::{scene_objects, HELD_OUT_SEED_BASE};
use rearrange::physics::SceneModel;
use std::collections::BTreeMap;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let scenes: u64 = std::env::args().nth(1).map(|s| s.parse()).transpose()?.unwrap_or(200);
    // Per label: objects seen, and the position errors (mm) of those fitted.
    let mut by_label: BTreeMap<String, (usize, Vec<f32>)> = BTreeMap::new();
    for seed in HELD_OUT_SEED_BASE..HELD_OUT_SEED_BASE + scenes {
        let g = GeneratedScene::generate(seed, scene_objects(seed))?;
        let model = SceneModel::build(&g.scene, &[])?;
        for o in &model.objects {
            let k = g.judge.index_of_segment(o.segment).ok_or("segment")?;
            let truth = g.judge.placed[k].pose;
            let e = by_label.entry(o.label.clone()).or_default();
            e.0 += 1;
            if let Some(q) = o.known_pose {
                e.1.push(1e3 * (q.translation.vector - truth.translation.vector).norm());
            }
        }
    }
    println!("| label | objects | fitted | position error p50 / p90 (mm) |");
    println!("|---|---|---|---|");
    let (mut all, mut fitted) = (0, 0);
    for (label, (n, mut errs)) in by_label {
        errs.sort_by(|a, b| a.total_cmp(b));
        let q = |f: f32| errs.get(((errs.len().max(1) - 1) as f32 * f) as usize).copied().unwrap_or(f32::NAN);
        println!("| {label} | {n} | {:.0}% | {:.1} / {:.1} |", 100.0 * errs.len() as f32 / n as f32, q(0.5), q(0.9));
        all += n;
        fitted += errs.len();
    }
    println!("| all | {all} | {:.0}% | |", 100.0 * fitted as f32 / all.max(1) as f32);
    Ok(())
}
