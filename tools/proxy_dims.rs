//! Diagnostic: per label, how the collision proxies' world-axis extents differ from the true
//! meshes' over generated scenes (negative: the proxy is too small).
//! `cargo run --release --example proxy_dims -- [SCENES] [FIRST_SEED]` (default 100 from the
//! first held-out seed).
use rearrange::eval::{judge::placed_geometry, scene_objects, GeneratedScene, HELD_OUT_SEED_BASE};
use rearrange::physics::SceneModel;
use std::collections::BTreeMap;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let n: u64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(100);
    let first: u64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(HELD_OUT_SEED_BASE);
    let mut per_label: BTreeMap<String, Vec<[f32; 4]>> = BTreeMap::new();
    for seed in first..first + n {
        let g = GeneratedScene::generate(seed, scene_objects(seed))?;
        let m = SceneModel::build(&g.scene, &[])?;
        for (i, placed) in g.judge.placed.iter().enumerate() {
            let t = placed_geometry(placed).aabb;
            let Some(p) = m.objects.iter().find(|o| o.segment == g.judge.segments[i]) else { continue };
            let e = p.local_bounds.max - p.local_bounds.min;
            let te = t.max - t.min;
            per_label.entry(p.label.clone()).or_default().push([e.x - te.x, e.y - te.y, e.z - te.z, p.depth_from_prior as u8 as f32]);
        }
    }
    println!("{:18} {:>4} | median error mm (x depth, y width, z height) | share > 10 mm too small (x, y, z) | depth prior", "label", "n");
    for (label, v) in &per_label {
        let med = |k: usize| {
            let mut a: Vec<f32> = v.iter().map(|r| r[k]).collect();
            a.sort_by(f32::total_cmp);
            a[a.len() / 2] * 1e3
        };
        let small = |k: usize| 100.0 * v.iter().filter(|r| r[k] < -0.01).count() as f32 / v.len() as f32;
        let prior = 100.0 * v.iter().filter(|r| r[3] > 0.5).count() as f32 / v.len() as f32;
        println!(
            "{:18} {:4} | {:+6.1} {:+6.1} {:+6.1} | {:5.1}% {:5.1}% {:5.1}% | {:5.1}%",
            label, v.len(), med(0), med(1), med(2), small(0), small(1), small(2), prior
        );
    }
    Ok(())
}
