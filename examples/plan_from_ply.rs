//! Plan a goal on a PLY scene from Rust: load the planner once, plan, print the transforms.
//!
//!     cargo run --release --example plan_from_ply -- scenes/shelf.ply "mustard left of can"

use rearrange::{read_ply, Planner, PlannerConfig};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let scene_path = args.next().unwrap_or_else(|| "scenes/shelf.ply".into());
    let goal = args.next().unwrap_or_else(|| "mustard left of can".into());

    // Loading reads the weights; keep the planner to plan again without reloading.
    let planner = Planner::load(&PlannerConfig::default())?;
    let scene = read_ply(&scene_path)?;
    let plan = planner.plan(&scene, &goal)?;

    let out = &plan.output;
    println!("{goal:?} on {scene_path}: {}", if out.feasible { "feasible" } else { "infeasible" });
    for r in &out.relations {
        println!("  {} {}", r.relation, if r.satisfied { "holds" } else { "fails" });
    }
    for o in out.objects.iter().filter(|o| o.moved) {
        // `transform` maps every observed point p of the object to T·p (row-major 4x4).
        println!("  {} (segment {}): translation {:?}, quaternion xyzw {:?}", o.label, o.segment, o.position, o.quaternion_xyzw);
    }
    Ok(())
}
