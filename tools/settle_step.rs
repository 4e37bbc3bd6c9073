//! Diagnostic: does the truth settle's verdict depend on its integration step? For held-out
//! scenes, every object is released `LIFT` above its true resting pose (0 = as generated) and
//! settled at several step rates; prints the share judged unstable at each rate.
//!
//! `cargo run --release --example settle_step -- [SCENES] [LIFT_MM...]`
use rearrange::eval::{scene_objects, GeneratedScene, HELD_OUT_SEED_BASE};
use rearrange::sim::place::settle_placements;

const RATES_HZ: [f32; 4] = [60.0, 120.0, 240.0, 480.0];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let n: u64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(200);
    let lifts: Vec<f32> = args.map(|s| s.parse::<f32>().map(|mm| mm / 1000.0)).collect::<Result<_, _>>()?;
    let lifts = if lifts.is_empty() { vec![0.0, 0.002, 0.004] } else { lifts };
    let scenes: Vec<GeneratedScene> = (0..n).map(|k| GeneratedScene::generate(HELD_OUT_SEED_BASE + k, scene_objects(HELD_OUT_SEED_BASE + k))).collect::<Result<_, _>>()?;
    println!("lift_mm,rate_hz,unstable,scenes,median_max_shift_mm");
    for &lift in &lifts {
        for &hz in &RATES_HZ {
            let mut unstable = 0;
            let mut shifts = Vec::new();
            for g in &scenes {
                let mut placed = g.judge.placed.clone();
                for p in &mut placed {
                    p.pose.translation.vector.z += lift;
                }
                let r = settle_placements(&g.judge.shelf, &placed, 1.0 / hz);
                unstable += (!r.stable) as usize;
                shifts.push(r.max_shift);
            }
            shifts.sort_by(f32::total_cmp);
            println!("{:.0},{hz:.0},{unstable},{},{:.2}", lift * 1e3, scenes.len(), 1e3 * shifts[shifts.len() / 2]);
        }
    }
    Ok(())
}
