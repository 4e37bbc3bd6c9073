//! Diagnostic: why raw prior samples fail, per object. Draws unguided samples (every object
//! moved) on held-out scenes and tallies, over all sampled objects, how many sink into the
//! shelf or hit another object by more than 5 mm, how many rest within 1 cm of a support,
//! and the spread of their support gaps; then, per sample, which failure kinds occur.
//!
//! Shelf penetrations are also tallied by the shelf part (or object) hit deepest, and samples
//! that are collision-free and supported but fail the settle are counted, with the object that
//! moved most in each (by label) and which limit it broke (shift, turn or both). The settle
//! stops at the first limit broken, so its largest turn says little; instead the tilt of each
//! object's nearest resting face off level (the angle between its facet normal, under the
//! sampled pose, and straight down, least over the catalogue's stable facets) is tallied, for
//! every object and for the settle culprits. Last, per label, the share of objects sampled
//! upside down (catalogue z axis pointing down), and how the samples of a scene spread (boards
//! used, y spread; `eval::prior::scene_spread`, as `rearrange eval --suite prior` reports),
//! and each scene's valid count with the standard error of the valid share over scenes.
//!
//! `cargo run --release --example prior_failures -- MODEL.bpk [SCENES] [STEPS] [uniform|quadratic|cubic|full|flow] [RECURRENCE] [ETA] [last|mean] [MAX_REPEATED_LEVEL]`
//! (`FIRST_SCENE=k` starts at the k-th held-out scene, to split a run across cores.
//! `DUMP=1` prints every shelf-penetrating object, every object-object penetration and every
//! settle culprit (its catalogue z axis against world up, tilt, the settle's motion, support) to
//! stderr. `PROJECT=1` first puts every
//! sample through the planner's projection, `physics::rest_on_support`: not raw samples, but
//! how many would be valid if only the contact were exact.)
use rearrange::sampler::{SamplerConfig, SamplerKind, Spacing};
use rearrange::eval::judge::{judge_physics, GeneratedScene};
use rearrange::eval::prior::{centre_ys, scene_spread};
use rearrange::eval::{scene_objects, HELD_OUT_SEED_BASE};
use rearrange::plan::{GuidanceMode, PlannerConfig};
use rearrange::prior::sample_prior;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let model = std::path::PathBuf::from(&args[1]);
    let scenes: u64 = args.get(2).map(|s| s.parse()).transpose()?.unwrap_or(30);
    let steps: usize = args.get(3).map(|s| s.parse()).transpose()?.unwrap_or(16);
    let mode = args.get(4).map(String::as_str).unwrap_or("uniform");
    let recurrence: usize = args.get(5).map(|s| s.parse()).transpose()?.unwrap_or(1);
    let eta: f64 = args.get(6).map(|s| s.parse()).transpose()?.unwrap_or(0.0);
    // `mean`: the sample is the mean of the last step's clean estimates (`last_step_mean`).
    let last_step_mean = args.get(7).map(String::as_str) == Some("mean");
    // Highest unit level whose steps are repeated (`recurrence_max_level`, default 1).
    let recurrence_max_level: f64 = args.get(8).map(|s| s.parse()).transpose()?.unwrap_or(1.0);
    let (kind, spacing) = match mode {
        "full" => (SamplerKind::Ddpm, Spacing::Uniform),
        "flow" => (SamplerKind::FlowEuler, Spacing::Quadratic),
        "quadratic" => (SamplerKind::Ddim, Spacing::Quadratic),
        "cubic" => (SamplerKind::Ddim, Spacing::Cubic),
        _ => (SamplerKind::Ddim, Spacing::Uniform),
    };
    let config = PlannerConfig {
        model,
        samples: 32,
        sampler: SamplerConfig { kind, steps, spacing, recurrence, eta, last_step_mean, recurrence_max_level, ..SamplerConfig::default() },
        guidance: GuidanceMode::None,
        // EXPERT_MODEL=path [EXPERT_BELOW=unit level] [EXPERT_PART=all|translation|rotation]: a
        // second model mixed in (`plan::PoseExpert`); the defaults are `rearrange sample`'s
        // (`prior::PRIOR_EXPERT_BELOW`, `prior::PRIOR_EXPERT_PART`).
        expert: std::env::var_os("EXPERT_MODEL").map(|m| rearrange::plan::PoseExpert {
            model: m.into(),
            below: std::env::var("EXPERT_BELOW").ok().and_then(|b| b.parse().ok()).unwrap_or(rearrange::prior::PRIOR_EXPERT_BELOW),
            part: std::env::var("EXPERT_PART").ok().and_then(|p| clap::ValueEnum::from_str(&p, false).ok()).unwrap_or(rearrange::prior::PRIOR_EXPERT_PART),
        }),
        ..PlannerConfig::default()
    };
    let (mut objects, mut shelf_hit, mut object_hit, mut supported) = (0usize, 0usize, 0usize, 0usize);
    let (mut samples, mut any_shelf, mut any_object, mut any_unsupported) = (0usize, 0usize, 0usize, 0usize);
    let mut gaps: Vec<f32> = Vec::new();
    let mut partners: std::collections::BTreeMap<String, usize> = std::collections::BTreeMap::new();
    let mut unsettled = 0usize;
    let mut culprits: std::collections::BTreeMap<String, usize> = std::collections::BTreeMap::new();
    let (mut too_far, mut too_turned) = (0usize, 0usize);
    let (mut tilts, mut culprit_tilts): (Vec<f32>, Vec<f32>) = (Vec::new(), Vec::new());
    // Per label: objects, objects tilted > 5°, and of those how many are still judged clean.
    let mut tilted: std::collections::BTreeMap<String, [usize; 3]> = std::collections::BTreeMap::new();
    // Per label: objects, and objects upside down (`sim::place::UPRIGHT_COS`).
    let mut upside_down: std::collections::BTreeMap<String, [usize; 2]> = std::collections::BTreeMap::new();
    // Per scene: boards used, the shelf's boards, y spread (`eval::prior::scene_spread`).
    let (mut boards_used, mut shelf_boards, mut y_spreads): (Vec<f64>, Vec<f64>, Vec<f64>) = (Vec::new(), Vec::new(), Vec::new());
    // Per scene: valid samples (the scene, not the sample, is the unit of the standard error).
    let mut scene_valid: Vec<usize> = Vec::new();
    let dump = std::env::var_os("DUMP").is_some();
    let project = std::env::var_os("PROJECT").is_some();
    // FIRST_SCENE=k starts at the k-th held-out scene, so a long run can be split across cores.
    let first: u64 = std::env::var("FIRST_SCENE").ok().and_then(|k| k.parse().ok()).unwrap_or(0);
    for seed in HELD_OUT_SEED_BASE + first..HELD_OUT_SEED_BASE + first + scenes {
        let g = GeneratedScene::generate(seed, scene_objects(seed))?;
        let ids: Vec<u32> = g.scene.objects().map(|s| s.id).collect();
        let model = if project { Some(rearrange::physics::SceneModel::build(&g.scene, &ids)?) } else { None };
        let (mut scene_verdicts, mut scene_arrangements) = (Vec::new(), Vec::new());
        for mut outcome in sample_prior(&g.scene, &config)? {
            if let Some(m) = &model {
                let of = |segment: u32| outcome.iter().find(|o| o.segment == segment).map(|o| rearrange::geometry::pose::matrix_from_rows(&o.transform));
                let moved: Option<Vec<_>> = m.moved.iter().map(|&i| of(m.objects[i].segment)).collect();
                let projected = rearrange::physics::rest_on_support(m, &moved.ok_or("sample without an object")?);
                for (&i, t) in m.moved.iter().zip(&projected.transforms) {
                    if let Some(o) = outcome.iter_mut().find(|o| o.segment == m.objects[i].segment) {
                        *o = rearrange::plan::ObjectOutcome::new(o.segment, &o.label.clone(), true, t, &m.objects[i].centroid);
                    }
                }
            }
            let ts = g.judge.transforms_from_outcomes(&outcome);
            let v = judge_physics(&g.judge, &ts);
            let placed = g.judge.moved(&ts);
            let sample_tilts: Vec<f32> = placed.iter().map(|p| p.resting_face_tilt_deg()).collect();
            tilts.extend_from_slice(&sample_tilts);
            for ((o, &tilt), p) in v.objects.iter().zip(&sample_tilts).zip(&placed) {
                let flips = upside_down.entry(o.label.clone()).or_default();
                flips[0] += 1;
                flips[1] += (p.up_z() < -rearrange::sim::place::UPRIGHT_COS) as usize;
                let entry = tilted.entry(o.label.clone()).or_default();
                entry[0] += 1;
                if tilt > 5.0 {
                    entry[1] += 1;
                    entry[2] += (o.collision_free && o.supported) as usize;
                }
            }
            samples += 1;
            let clean = v.objects.iter().all(|o| o.collision_free && o.supported);
            if clean && !v.physically_valid {
                unsettled += 1;
                let culprit = v.settle_culprit();
                *culprits.entry(culprit.map_or_else(|| "?".to_string(), |o| o.label.clone())).or_default() += 1;
                too_far += (v.settle.max_shift_m > rearrange::sim::place::SETTLE_MAX_SHIFT) as usize;
                too_turned += (v.settle.max_turn_deg > rearrange::sim::place::SETTLE_MAX_TURN.to_degrees()) as usize;
                if let Some(k) = culprit.and_then(|c| g.judge.segments.iter().position(|&s| s == c.segment)) {
                    culprit_tilts.push(sample_tilts[k]);
                    if dump {
                        // `up`: the culprit's catalogue z axis against world up (a banana lies
                        // flat at 1, upside down at -1, on its side near 0).
                        let up = placed[k].up_z();
                        let c = &v.objects[k];
                        eprintln!("SETTLE {} up {up:.2} tilt {:.1} shift {:.1} mm turn {:.1} deg support {:?} gap {:?}", c.label, sample_tilts[k], 1e3 * v.settle.max_shift_m, v.settle.max_turn_deg, c.support, c.support_gap_m.map(|g| 1e3 * g));
                    }
                }
            }
            any_shelf += v.objects.iter().any(|o| o.shelf_penetration_m > 0.005) as usize;
            any_object += v.objects.iter().any(|o| o.object_penetration_m > 0.005) as usize;
            any_unsupported += v.objects.iter().any(|o| !o.supported) as usize;
            for o in &v.objects {
                objects += 1;
                shelf_hit += (o.shelf_penetration_m > 0.005) as usize;
                if o.shelf_penetration_m > 0.005 {
                    let name: String = o.deepest_partner.clone().unwrap_or_default().chars().filter(|c| !c.is_ascii_digit()).collect();
                    *partners.entry(name).or_default() += 1;
                    if dump {
                        eprintln!("PEN {} {:?} pen {:.1} gap {:?} sup {}", o.label, o.deepest_partner, 1e3 * o.shelf_penetration_m, o.support_gap_m.map(|g| 1e3 * g), o.supported);
                    }
                }
                object_hit += (o.object_penetration_m > 0.005) as usize;
                if o.object_penetration_m > 0.005 && dump {
                    eprintln!("OBJ {} {:?} pen {:.1} support {:?}", o.label, o.deepest_partner, 1e3 * o.object_penetration_m, o.support);
                }
                supported += o.supported as usize;
                if let Some(gap) = o.support_gap_m {
                    gaps.push(1e3 * gap);
                }
            }
            scene_verdicts.push(Some(v));
            scene_arrangements.push(ts);
        }
        scene_valid.push(scene_verdicts.iter().flatten().filter(|v| v.physically_valid).count());
        let spread = scene_spread(&scene_verdicts, &centre_ys(&g, &scene_arrangements));
        boards_used.push(spread.boards_used as f64);
        shelf_boards.push(g.judge.boards.len() as f64);
        y_spreads.extend(spread.y_spread_m);
    }
    gaps.sort_by(|a, b| a.total_cmp(b));
    tilts.sort_by(|a, b| a.total_cmp(b));
    culprit_tilts.sort_by(|a, b| a.total_cmp(b));
    let quantile = |v: &[f32], f: f64| v.get(((v.len().max(1) - 1) as f64 * f) as usize).copied().unwrap_or(f32::NAN);
    let q = |f: f64| quantile(&gaps, f);
    let pct = |a: usize, b: usize| 100.0 * a as f64 / b.max(1) as f64;
    let last = format!("{}{}", if last_step_mean { ", last-step mean" } else { "" }, if recurrence_max_level < 1.0 { format!(", repeats up to level {recurrence_max_level}") } else { String::new() });
    let expert = config.expert.as_ref().map_or_else(String::new, |e| format!(", expert {} ({:?}) at levels <= {}", e.model.display(), e.part, e.below));
    println!("{mode} {steps} steps, k = {recurrence}, eta = {eta}{last}{expert}, {scenes} scenes, {samples} samples, {objects} objects");
    println!("objects: shelf pen > 5 mm {:.1}%, object pen > 5 mm {:.1}%, supported {:.1}%", pct(shelf_hit, objects), pct(object_hit, objects), pct(supported, objects));
    println!("support gap mm: p10 {:.1} p25 {:.1} p50 {:.1} p75 {:.1} p90 {:.1}", q(0.1), q(0.25), q(0.5), q(0.75), q(0.9));
    println!(
        "samples: any shelf pen {:.1}%, any object pen {:.1}%, any unsupported {:.1}%, valid {:.1}%",
        pct(any_shelf, samples),
        pct(any_object, samples),
        pct(any_unsupported, samples),
        pct(scene_valid.iter().sum(), samples)
    );
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    // Samples of one scene fail together, so the valid share's uncertainty is over scenes:
    // SE = sd(per-scene valid share) / sqrt(scenes). The counts let two runs on the same
    // scenes be compared pair-wise.
    let shares: Vec<f64> = scene_valid.iter().map(|&v| 100.0 * v as f64 / config.samples as f64).collect();
    let share_mean = mean(&shares);
    let variance = shares.iter().map(|s| (s - share_mean).powi(2)).sum::<f64>() / (shares.len().max(2) - 1) as f64;
    println!("valid per scene: standard error {:.1} points over {} scenes; counts of {}: {}", (variance / shares.len().max(1) as f64).sqrt(), shares.len(), config.samples, scene_valid.iter().map(|v| v.to_string()).collect::<Vec<_>>().join(" "));
    println!("spread: boards used per scene {:.2} (of {:.2}), y spread {:.3} m", mean(&boards_used), mean(&shelf_boards), mean(&y_spreads));
    println!("shelf-penetrating objects by deepest part: {partners:?}");
    println!("samples collision-free and supported but failing the settle: {:.1}%", pct(unsettled, samples));
    println!("  of those, shifting > limit {:.1}%, turning > limit {:.1}%; moved most: {culprits:?}", pct(too_far, unsettled), pct(too_turned, unsettled));
    let tilt_line = |v: &[f32]| {
        let over = |deg: f32| pct(v.iter().filter(|&&t| t > deg).count(), v.len());
        let t = |f: f64| quantile(v, f);
        format!("p50 {:.1} p75 {:.1} p90 {:.1} p99 {:.1}; over 2° {:.1}%, over 5° {:.1}% (n {})", t(0.5), t(0.75), t(0.9), t(0.99), over(2.0), over(5.0), v.len())
    };
    println!("resting-face tilt, degrees, all objects: {}", tilt_line(&tilts));
    println!("  settle culprits: {}", tilt_line(&culprit_tilts));
    let by_label: Vec<String> = tilted.iter().map(|(l, [n, t, c])| format!("{l} {:.0}% ({c} of {t} clean)", pct(*t, *n))).collect();
    println!("  tilted > 5° by label: {}", by_label.join(", "));
    let flipped: Vec<String> = upside_down.iter().map(|(l, [n, d])| format!("{l} {:.1}% ({d} of {n})", pct(*d, *n))).collect();
    println!("catalogue z axis down, by label: {}", flipped.join(", "));
    Ok(())
}
