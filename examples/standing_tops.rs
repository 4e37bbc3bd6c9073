//! Shelf-model diagnostic: for every true board of held-out generated scenes, how far the
//! lowest seen point of the objects standing on it (not on another object) lies from its true
//! top, beside the planner's estimate, by how the board was seen and the camera's height above
//! it. Where the camera sees those bottoms (from above), they give the top to a few mm:
//! `check::GRAZING_VIEW_M` and `check::STANDING_TOP_ABOVE_M` rest on this table. Objects are
//! assigned to the board by their truth-free seen points (lowest point within 2 cm below to
//! 3 cm above the true top), so a few from a neighbouring support can slip in.
//!
//! `cargo run --release --example standing_tops -- SCENES FIRST_SEED` (prints one line per board).
use rearrange::eval::{scene_objects, GeneratedScene};
use rearrange::physics::check::PLACEMENT_CLEARANCE_M;
use rearrange::physics::SceneModel;
fn main() -> Result<(), Box<dyn std::error::Error>> {
    let n: u64 = std::env::args().nth(1).unwrap().parse()?;
    let first: u64 = std::env::args().nth(2).unwrap().parse()?;
    for seed in first..first + n {
        let g = GeneratedScene::generate(seed, scene_objects(seed))?;
        let model = SceneModel::build(&g.scene, &[])?;
        let cam = g.scene.camera.unwrap();
        for (bi, tb) in g.judge.boards.iter().enumerate() {
            let t = tb.top_z;
            let Some((k, est)) = model.env.boards.iter().enumerate().map(|(k, b)| (k, b.top_z - PLACEMENT_CLEARANCE_M)).min_by(|a, b| (a.1 - t).abs().total_cmp(&(b.1 - t).abs())) else { continue };
            if (est - t).abs() > 0.05 { continue; }
            let kind = if model.env.inferred[k] { "inferred" } else if cam.z > t { "above" } else { "below" };
            // objects whose lowest seen point is within 3 cm above the true top and whose centroid is over the board
            let mut lows = Vec::new();
            for s in g.scene.objects() {
                let zmin = s.points.iter().map(|p| p.z).fold(f32::INFINITY, f32::min);
                let c = s.centroid();
                // skip stacked: any other object's point below zmin near the centroid
                let stacked = g.scene.objects().any(|o| o.id != s.id && o.points.iter().any(|p| (p.x - c.x).abs() < 0.05 && (p.y - c.y).abs() < 0.05 && p.z < zmin && p.z > zmin - 0.03));
                if !stacked && zmin > t - 0.02 && zmin < t + 0.03 { lows.push(zmin); }
            }
            let ub = lows.iter().copied().fold(f32::INFINITY, f32::min);
            println!("{seed} board {bi} {kind} cam {:+.3} est_err {:+.1} ub_err {:+.1} n {}", cam.z - t, 1e3 * (est - t), 1e3 * (ub - t), lows.len());
        }
    }
    Ok(())
}
