//! Read a plan JSON written by `rearrange --out plan.json` back into the library's types and
//! apply its transforms to the scene's points.
//!
//!     cargo run --release -- --scene scenes/shelf.ply --goal "mustard left of can" --out /tmp/plan.json
//!     cargo run --release --example read_plan_json -- /tmp/plan.json scenes/shelf.ply

use rearrange::geometry::pose::matrix_from_rows;
use rearrange::{read_ply, PlanOutput};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let (Some(plan_path), Some(scene_path)) = (args.next(), args.next()) else {
        return Err("usage: read_plan_json PLAN.json SCENE.ply".into());
    };
    let plan: PlanOutput = serde_json::from_str(&std::fs::read_to_string(&plan_path)?)?;
    let scene = read_ply(&scene_path)?;
    println!("plan v{} for {:?}: feasible {}", plan.version, plan.goal, plan.feasible);
    for o in plan.objects.iter().filter(|o| o.moved) {
        let Some(segment) = scene.by_id(o.segment) else { continue };
        let t = matrix_from_rows(&o.transform);
        let from = segment.centroid();
        let to = t.transform_point(&from);
        println!("  {}: centroid ({:.3}, {:.3}, {:.3}) -> ({:.3}, {:.3}, {:.3}) m", o.label, from.x, from.y, from.z, to.x, to.y, to.z);
    }
    Ok(())
}
