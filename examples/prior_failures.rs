//! Diagnostic: why raw prior samples fail, per object. Draws unguided samples (every object
//! moved) on held-out scenes and tallies, over all sampled objects, how many sink into the
//! shelf or hit another object by more than 5 mm, how many rest within 1 cm of a support,
//! and the spread of their support gaps; then, per sample, which failure kinds occur.
//!
//! `cargo run --release --example prior_failures -- MODEL.bpk [SCENES] [STEPS] [uniform|quadratic|full]`
use rearrange::diffusion::sampler::{SamplerConfig, SamplerKind, Spacing};
use rearrange::eval::judge::{judge_physics, GeneratedScene};
use rearrange::eval::{scene_objects, HELD_OUT_SEED_BASE};
use rearrange::plan::{sample_prior, GuidanceMode, PlanConfig};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let model = std::path::PathBuf::from(&args[1]);
    let scenes: u64 = args.get(2).map(|s| s.parse()).transpose()?.unwrap_or(30);
    let steps: usize = args.get(3).map(|s| s.parse()).transpose()?.unwrap_or(16);
    let mode = args.get(4).map(String::as_str).unwrap_or("uniform");
    let (kind, spacing) = match mode {
        "full" => (SamplerKind::Ddpm, Spacing::Uniform),
        "quadratic" => (SamplerKind::Ddim, Spacing::Quadratic),
        _ => (SamplerKind::Ddim, Spacing::Uniform),
    };
    let config = PlanConfig {
        model,
        samples: 32,
        sampler: SamplerConfig { kind, steps, spacing, ..SamplerConfig::default() },
        guidance: GuidanceMode::None,
        ..PlanConfig::default()
    };
    let (mut objects, mut shelf_hit, mut object_hit, mut supported) = (0usize, 0usize, 0usize, 0usize);
    let (mut samples, mut any_shelf, mut any_object, mut any_unsupported, mut valid) = (0usize, 0usize, 0usize, 0usize, 0usize);
    let mut gaps: Vec<f32> = Vec::new();
    for seed in HELD_OUT_SEED_BASE..HELD_OUT_SEED_BASE + scenes {
        let g = GeneratedScene::generate(seed, scene_objects(seed))?;
        for outcome in sample_prior(&g.scene, &config)? {
            let ts = g.judge.transforms_from_outcomes(&outcome);
            let v = judge_physics(&g.judge, &ts);
            samples += 1;
            valid += v.physically_valid as usize;
            any_shelf += v.objects.iter().any(|o| o.shelf_penetration_m > 0.005) as usize;
            any_object += v.objects.iter().any(|o| o.object_penetration_m > 0.005) as usize;
            any_unsupported += v.objects.iter().any(|o| !o.supported) as usize;
            for o in &v.objects {
                objects += 1;
                shelf_hit += (o.shelf_penetration_m > 0.005) as usize;
                object_hit += (o.object_penetration_m > 0.005) as usize;
                supported += o.supported as usize;
                if let Some(gap) = o.support_gap_m {
                    gaps.push(1e3 * gap);
                }
            }
        }
    }
    gaps.sort_by(|a, b| a.total_cmp(b));
    let q = |f: f64| gaps.get(((gaps.len().max(1) - 1) as f64 * f) as usize).copied().unwrap_or(f32::NAN);
    let pct = |a: usize, b: usize| 100.0 * a as f64 / b.max(1) as f64;
    println!("{mode} {steps} steps, {scenes} scenes, {samples} samples, {objects} objects");
    println!("objects: shelf pen > 5 mm {:.1}%, object pen > 5 mm {:.1}%, supported {:.1}%", pct(shelf_hit, objects), pct(object_hit, objects), pct(supported, objects));
    println!("support gap mm: p10 {:.1} p25 {:.1} p50 {:.1} p75 {:.1} p90 {:.1}", q(0.1), q(0.25), q(0.5), q(0.75), q(0.9));
    println!(
        "samples: any shelf pen {:.1}%, any object pen {:.1}%, any unsupported {:.1}%, valid {:.1}%",
        pct(any_shelf, samples),
        pct(any_object, samples),
        pct(any_unsupported, samples),
        pct(valid, samples)
    );
    Ok(())
}
