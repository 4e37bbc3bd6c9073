//! Diagnostic: for the held-out episodes `BASE .. BASE + N`, every candidate the default
//! planner found passing (checks and goal, first 8 in rank order) with its proxy settle
//! motion, physics margin, unseen-side rests and its verdict on the truth, as CSV on stdout:
//! which proxy-side quantity tells the truly valid candidates from the rest. Each episode is
//! planned in two independent rounds (`round` 0 and 1: one round each, with the sampler seeds
//! of the planner's first round and its retry, `plan::round_seed`), so a replay can claim
//! from the retry where the first round has no accepted candidate (`scripts/claim_rules.py`).
//! The retry round prepares the scene with its own seed, so its candidates are drawn like the
//! planner's retry, not the same ones.
//!
//! `cargo run --release --example candidate_risk -- [N] [BASE] [PLANNER_SEED]`
use rearrange::eval::harness::{default_config, episodes, EvalSettings};
use rearrange::eval::judge::judge;
use rearrange::physics::settle;
use rearrange::plan::{plan, ObjectOutcome};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let n: usize = std::env::args().nth(1).map(|s| s.parse()).transpose()?.unwrap_or(200);
    let base: u64 = std::env::args().nth(2).map(|s| s.parse()).transpose()?.unwrap_or(rearrange::eval::HELD_OUT_SEED_BASE);
    let seed: u64 = std::env::args().nth(3).map(|s| s.parse()).transpose()?.unwrap_or(0);
    let settings = EvalSettings { progress: false, seed, ..EvalSettings::default() };
    let first = rearrange::plan::PlanConfig { retry_rounds: 0, ..default_config(&settings) };
    println!("seed,round,rank,chosen,settle_mm,settle_deg,settle_passed,margin_mm,unseen,turned,min_stab_mm,min_clear_mm,stacked,known_moved,known_mm,known_deg,true_valid,true_settle_mm,true_settle_deg,true_failure");
    let (eps, _) = episodes(base, n, false);
    for (ep, round) in eps.iter().flat_map(|ep| (0..2).map(move |r| (ep, r))) {
        let config = rearrange::plan::PlanConfig { seed: rearrange::plan::round_seed(seed, round), ..first.clone() };
        let p = plan(&ep.scene.scene, "diag", &ep.goal.text, &config)?;
        let model = rearrange::physics::SceneModel::build(&ep.scene.scene, &moved_ids(&p))?;
        let mut order: Vec<usize> = (0..p.reports.len()).filter(|&i| p.reports[i].passed && p.goal_met[i]).collect();
        order.sort_by(|&i, &j| p.reports[j].margin_m.total_cmp(&p.reports[i].margin_m).then(i.cmp(&j)));
        let objs: Vec<&rearrange::scene::Segment> = ep.scene.scene.objects().collect();
        let known_moved = model.moved.iter().filter(|&&k| model.objects[k].known_pose.is_some()).count();
        for (rank, &i) in order.iter().take(8).enumerate() {
            let r = &p.reports[i];
            let s = settle(&model, &r.transforms)?;
            // The two simulations apart: proxies, and known shapes where fitted.
            let largest = |f: &dyn Fn(&rearrange::physics::ObjectSettle) -> f32| s.objects.iter().map(f).fold(0.0, f32::max);
            let (proxy_m, proxy_deg) = (largest(&|o| o.displacement_m), largest(&|o| o.rotation_deg));
            let (known_m, known_deg) = (largest(&|o| o.known_displacement_m.unwrap_or(0.0)), largest(&|o| o.known_rotation_deg.unwrap_or(0.0)));
            let outcomes: Vec<ObjectOutcome> = objs.iter().zip(&p.moved).zip(&p.candidates[i]).map(|((s, m), t)| ObjectOutcome::new(s.id, &s.label, *m, t)).collect();
            let ts = ep.scene.judge.transforms_from_outcomes(&outcomes);
            let v = judge(&ep.scene.judge, &ts, &ep.goal.relations);
            let unseen = model
                .moved
                .iter()
                .filter(|&&k| {
                    let rot = rearrange::geometry::pose::iso_from_matrix(&p.candidates[i][k]).rotation.to_rotation_matrix();
                    !model.objects[k].rests_on_seen_side(&rot)
                })
                .count();
            // Moved objects not resting on the face they were seen standing on.
            let turned = r
                .transforms
                .iter()
                .filter(|t| {
                    let rot = rearrange::geometry::pose::iso_from_matrix(t).rotation.to_rotation_matrix();
                    !rearrange::physics::ObjectProxy::stood_on(&(rot.inverse() * -nalgebra::Vector3::z()))
                })
                .count();
            let min_stab = r.objects.iter().map(|o| o.stability_margin_m).fold(f32::INFINITY, f32::min);
            let min_clear = r.objects.iter().map(|o| o.clearance_m).fold(f32::INFINITY, f32::min);
            // Moved objects resting on another object rather than on a board.
            let stacked = r.objects.iter().filter(|o| matches!(o.support, Some(rearrange::physics::Support::Object(_)))).count();
            let failure = rearrange::eval::harness::failures(&v).join("; ").replace(',', " ");
            println!(
                "{},{},{},{},{:.2},{:.2},{},{:.1},{},{},{:.1},{:.1},{},{},{:.2},{:.2},{},{:.2},{:.2},{}",
                ep.scene.seed,
                round,
                rank,
                (i == p.chosen) as u8,
                1e3 * proxy_m,
                proxy_deg,
                s.passed as u8,
                1e3 * r.margin_m,
                unseen,
                turned,
                1e3 * min_stab,
                1e3 * min_clear,
                stacked,
                known_moved,
                1e3 * known_m,
                known_deg,
                v.physically_valid as u8,
                1e3 * v.settle.max_shift_m,
                v.settle.max_turn_deg,
                failure
            );
        }
    }
    Ok(())
}

fn moved_ids(p: &rearrange::plan::Plan) -> Vec<u32> {
    p.output.objects.iter().filter(|o| o.moved).map(|o| o.segment).collect()
}
