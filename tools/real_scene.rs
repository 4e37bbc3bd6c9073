//! Writes one real-suite scene (`eval::real::build_real_scene`) as a PLY with its truth
//! sidecar, and prints the goal the suite gives it, so a failure can be replayed with the CLI:
//! `rearrange --scene OUT.ply --goal "…" --json` and `rearrange eval`'s judge.
//!
//! `cargo run --release --example real_scene -- SEED OUT.ply [PLAN.json]`: with a plan (the
//! planner's `--out` JSON for that scene), also prints the truth judge's verdict on it.
use rearrange::eval::real::build_real_scene;
use rearrange::scene::{write_ply, PlyEncoding};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let seed: u64 = std::env::args().nth(1).ok_or("usage: real_scene SEED OUT.ply")?.parse()?;
    let out = std::path::PathBuf::from(std::env::args().nth(2).ok_or("usage: real_scene SEED OUT.ply")?);
    let g = build_real_scene(seed)?;
    write_ply(&out, &g.scene, PlyEncoding::BinaryLittleEndian)?;
    let truth = out.with_extension("truth.json");
    g.truth.write_json(&truth)?;
    let goal = rearrange::eval::real::suite_goal(seed, &g.judge)?;
    println!("{}\t{}\t{}", out.display(), truth.display(), goal.0.text);
    if let Some(plan) = std::env::args().nth(3) {
        #[derive(serde::Deserialize)]
        struct Plan {
            objects: Vec<rearrange::plan::ObjectOutcome>,
        }
        let plan: Plan = serde_json::from_str(&std::fs::read_to_string(plan)?)?;
        let transforms = g.judge.transforms_from_outcomes(&plan.objects);
        println!("{:#?}", rearrange::eval::judge(&g.judge, &transforms, &goal.0.relations));
    }
    Ok(())
}
