//! Diagnostic: each object's collision proxy extent against its true mesh, per scene seed.
//! `cargo run --release --example proxy_extent -- SEED...`
use rearrange::eval::{judge::placed_geometry, scene_objects, GeneratedScene};
use rearrange::physics::SceneModel;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    for seed in std::env::args().skip(1).map(|s| s.parse::<u64>()) {
        let seed = seed?;
        let g = GeneratedScene::generate(seed, scene_objects(seed))?;
        let m = SceneModel::build(&g.scene, &[])?;
        println!("seed {seed} camera {:?}", g.scene.camera.map(|c| [c.x, c.y, c.z]));
        for (i, placed) in g.judge.placed.iter().enumerate() {
            let t = placed_geometry(placed).aabb;
            let Some(p) = m.objects.iter().find(|o| o.segment == g.judge.segments[i]) else { continue };
            let lo = p.hull_points.iter().fold([f32::INFINITY; 3], |a, q| [a[0].min(q.x), a[1].min(q.y), a[2].min(q.z)]);
            let hi = p.hull_points.iter().fold([f32::NEG_INFINITY; 3], |a, q| [a[0].max(q.x), a[1].max(q.y), a[2].max(q.z)]);
            let pts = g.scene.segments.iter().find(|s| s.id == p.segment).map(|s| s.points.len()).unwrap_or(0);
            println!(
                "  {:18} pts {:5} board {} | x {:+.3}..{:+.3} (true {:+.3}..{:+.3}) y {:+.3}..{:+.3} (true {:+.3}..{:+.3}) z {:+.3}..{:+.3} (true {:+.3}..{:+.3}) depth_prior {}",
                p.label, pts, placed.board, lo[0], hi[0], t.min.x, t.max.x, lo[1], hi[1], t.min.y, t.max.y, lo[2], hi[2], t.min.z, t.max.z, p.depth_from_prior
            );
        }
    }
    Ok(())
}
