//! Diagnostic: plans the held-out episodes of the given seeds with the default planner and,
//! for each, prints every object's truth verdict (support gap and kind, penetrations, the
//! settle) beside the proxy checks of the chosen candidate (gap, clearance, stability margin):
//! where a plan claimed feasible is not valid on the truth, this shows which object and how.
//!
//! `cargo run --release --example false_claims -- SEED...`
use rearrange::eval::harness::{default_config, episodes, EvalSettings};
use rearrange::eval::judge::judge;
use rearrange::plan::plan;
use nalgebra::{Matrix4, Vector3};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let settings = EvalSettings { progress: false, ..EvalSettings::default() };
    let config = default_config(&settings);
    for seed in std::env::args().skip(1).map(|s| s.parse::<u64>()) {
        let (eps, _) = episodes(seed?, 1, false);
        let Some(ep) = eps.first() else { continue };
        let p = plan(&ep.scene.scene, "diag", &ep.goal.text, &config)?;
        let ts = ep.scene.judge.transforms_from_outcomes(&p.output.objects);
        let v = judge(&ep.scene.judge, &ts, &ep.goal.relations);
        println!(
            "seed {}: \"{}\" feasible {} valid {} goal {} settle shift {:.1} mm turn {:.1} deg",
            ep.scene.seed, ep.goal.text, p.output.feasible, v.physically_valid, v.goal_met, 1e3 * v.settle.max_shift_m, v.settle.max_turn_deg
        );
        let report = &p.reports[p.chosen];
        for (o, t) in v.objects.iter().zip(&ts) {
            let proxy = report.objects.iter().find(|c| c.segment == o.segment);
            // Tilt: the angle the plan turns the object's observed "up" by (0 when it only yaws).
            let tilt_deg = t[(2, 2)].clamp(-1.0, 1.0).acos().to_degrees();
            println!(
                "  {:<20} moved {:<5} tilt {:>5.1} deg truth: gap {:>6.1} mm on {:<12} shelf pen {:>5.1} obj pen {:>5.1} | proxy: {}",
                o.label,
                o.moved,
                tilt_deg,
                o.support_gap_m.map_or(f32::NAN, |g| 1e3 * g),
                o.support.as_ref().map_or("-".to_string(), |k| format!("{k:?}")),
                1e3 * o.shelf_penetration_m,
                1e3 * o.object_penetration_m,
                proxy.map_or("fixed".to_string(), |c| format!(
                    "gap {:.1} mm snap {:.1} mm clearance {:.1} mm margin {:.1} mm on {:?}",
                    1e3 * c.gap_m.unwrap_or(f32::NAN),
                    1e3 * c.snap_dz_m,
                    1e3 * c.clearance_m,
                    1e3 * c.stability_margin_m,
                    c.support
                ))
            );
        }
        if !v.settle.stable {
            // Counterfactual: the same plan with every moved object lowered (or raised) onto
            // its true support, so the settle starts without a drop or a sink.
            let rested: Vec<Matrix4<f32>> = ts
                .iter()
                .zip(&v.objects)
                .map(|(t, o)| match o.support_gap_m {
                    Some(g) if o.moved && o.supported => Matrix4::new_translation(&Vector3::new(0.0, 0.0, -g)) * t,
                    _ => *t,
                })
                .collect();
            let r = judge(&ep.scene.judge, &rested, &ep.goal.relations);
            let who = |v: &rearrange::eval::judge::Verdict| v.settle_culprit().map_or("-".to_string(), |o| o.label.clone());
            println!(
                "  settle: {} moved most; resting exactly on the true supports: {:.1} mm / {:.1} deg ({} moved most), stable {}",
                who(&v),
                1e3 * r.settle.max_shift_m,
                r.settle.max_turn_deg,
                who(&r),
                r.settle.stable
            );
        }
    }
    Ok(())
}
