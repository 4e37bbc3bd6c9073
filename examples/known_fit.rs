//! Diagnostic: how well each object's known-shape fit ([`ObjectProxy::known_pose`]) matches
//! its true pose, and what the known-shape settle of the planner's chosen candidate reports
//! per moved object beside the proxy settle and the truth.
//!
//! `cargo run --release --example known_fit -- PLANNER_SEED SCENE_SEED...`
use rearrange::eval::harness::{default_config, episodes, EvalSettings};
use rearrange::eval::judge::judge;
use rearrange::physics::{settle, SceneModel};
use rearrange::plan::plan;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let seed: u64 = args.next().ok_or("PLANNER_SEED")?.parse()?;
    let settings = EvalSettings { progress: false, seed, ..EvalSettings::default() };
    let config = default_config(&settings);
    for scene_seed in args.map(|s| s.parse::<u64>()) {
        let (eps, _) = episodes(scene_seed?, 1, false);
        let Some(ep) = eps.first() else { continue };
        let p = plan(&ep.scene.scene, "diag", &ep.goal.text, &config)?;
        let moved: Vec<u32> = p.output.objects.iter().filter(|o| o.moved).map(|o| o.segment).collect();
        let model = SceneModel::build(&ep.scene.scene, &moved)?;
        let r = &p.reports[p.chosen];
        let ts = ep.scene.judge.transforms_from_outcomes(&p.output.objects);
        let v = judge(&ep.scene.judge, &ts, &ep.goal.relations);
        println!("scene {} \"{}\" feasible {} valid {}: {}", ep.scene.seed, ep.goal.text, p.output.feasible, v.physically_valid, rearrange::eval::harness::failures(&v).join("; "));
        let settled = settle(&model, &r.transforms)?;
        for o in &model.objects {
            let k = ep.scene.judge.index_of_segment(o.segment).ok_or("segment")?;
            let truth = ep.scene.judge.placed[k].pose;
            let fit = o.known_pose.map(|q| {
                let dq = q.rotation * truth.rotation.inverse();
                (1e3 * (q.translation.vector - truth.translation.vector).norm(), dq.angle().to_degrees(), 1e3 * (q.translation.vector.z - truth.translation.vector.z))
            });
            let s = settled.objects.iter().find(|s| s.segment == o.segment);
            println!(
                "  {:<20} {:<5} fit: {} | proxy settle {} | known settle {}",
                o.label,
                if moved.contains(&o.segment) { "moved" } else { "fixed" },
                fit.map_or("none".to_string(), |(d, a, dz)| format!("off {d:5.1} mm (z {dz:+5.1}) {a:5.1} deg")),
                s.map_or("-".to_string(), |s| format!("{:5.1} mm {:5.1} deg", 1e3 * s.displacement_m, s.rotation_deg)),
                s.and_then(|s| s.known_displacement_m.zip(s.known_rotation_deg)).map_or("-".to_string(), |(d, r)| format!("{:5.1} mm {:5.1} deg", 1e3 * d, r)),
            );
        }
    }
    Ok(())
}
