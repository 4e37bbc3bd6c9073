//! Diagnostic: the planner's proxy checks on the *true* arrangement of held-out scenes (every
//! object "moved" by the identity), printing each object the checks fail and why; a truly
//! valid arrangement failing here is a false alarm of the proxies.
//! `cargo run --release --example truth_checks -- SEED...`
use nalgebra::Matrix4;
use rearrange::eval::{scene_objects, GeneratedScene};
use rearrange::physics::{check_candidate, SceneModel};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    for seed in std::env::args().skip(1).map(|s| s.parse::<u64>()) {
        let seed = seed?;
        let g = GeneratedScene::generate(seed, scene_objects(seed))?;
        let ids: Vec<u32> = g.scene.objects().map(|s| s.id).collect();
        let model = SceneModel::build(&g.scene, &ids)?;
        let report = check_candidate(&model, &vec![Matrix4::identity(); ids.len()]);
        println!("seed {seed}: passed {} (max penetration {:.1} mm)", report.passed, 1000.0 * report.max_penetration_m);
        for o in &report.objects {
            if !o.failures.is_empty() {
                println!("  {}: {:?}", o.label, o.failures);
            }
        }
        for (i, b) in model.env.boards.iter().enumerate() {
            println!("  board {i}: top {:.3} x {:.3}..{:.3} y {:.3}..{:.3} clearance {:.3}", b.top_z, b.min_xy[0], b.max_xy[0], b.min_xy[1], b.max_xy[1], b.clearance);
        }
        for b in &g.judge.boards {
            println!("  true board: top {:.3} x {:.3}..{:.3} y {:.3}..{:.3}", b.top_z, b.min_xy[0], b.max_xy[0], b.min_xy[1], b.max_xy[1]);
        }
    }
    Ok(())
}
