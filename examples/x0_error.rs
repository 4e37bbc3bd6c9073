//! Denoiser diagnostic: how well one network call recovers the true pose from a noised one,
//! by DDPM noise level, on validation scenes. For each `t`, every moved object's true
//! normalised pose is noised (`x_t = √ᾱ x0 + √(1-ᾱ) ε`), the network predicts `ε̂`, and
//! `x̂0 = (x_t - √(1-ᾱ) ε̂) / √ᾱ` is compared with `x0`: height error (mm) and the angle
//! between the true and predicted up axes (degrees). First it prints the board-gap feature
//! at the true poses (lowest point the feature reads, seen or completed, minus the nearest
//! board top the network is given):
//! the denoiser can only drive a gap to zero if the true pose has one near zero.
//!
//! `cargo run --release --example x0_error -- MODEL.bpk DATA/val.bin [SCENES]`
use burn::prelude::*;
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use rearrange::diffusion::objective::{prepare_examples, scene_batch, TrainingScene};
use rearrange::diffusion::CosineSchedule;
use rearrange::model::load_model;
use rearrange::sim::dataset::read_examples;

/// World up in the object frame, `Rᵀ e_z = (c1_z, c2_z, c3_z)`, from a normalised pose's two
/// rotation columns by Gram-Schmidt: two poses tilt the object alike when these agree.
fn up_axis(p: &[f32]) -> [f32; 3] {
    let n = |v: [f32; 3]| {
        let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt().max(1e-9);
        [v[0] / l, v[1] / l, v[2] / l]
    };
    let a = n([p[3], p[4], p[5]]);
    let d = a[0] * p[6] + a[1] * p[7] + a[2] * p[8];
    let b = n([p[6] - d * a[0], p[7] - d * a[1], p[8] - d * a[2]]);
    let c = [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
    [a[2], b[2], c[2]]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let (model, config) = load_model(std::path::Path::new(&args[1]))?;
    let n: usize = args.get(3).map(|s| s.parse()).transpose()?.unwrap_or(200);
    let mut examples = read_examples(&args[2])?;
    examples.truncate(n);
    let scenes: Vec<TrainingScene> = prepare_examples(&examples, &config)?;
    let schedule = CosineSchedule::new(config.train_steps);
    let device = model.device();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    // The gap feature at the true pose: lowest point (seen, or of the completed shape when the
    // model reads it) under the target pose minus the nearest board top.
    let mut gaps = Vec::new();
    for sc in &scenes {
        for (k, x0) in sc.target.iter().enumerate() {
            if !sc.moved[k] || sc.scene.support_tops.is_empty() {
                continue;
            }
            let u = up_axis(x0);
            // The points the feature reads: the completed shape when the model uses it.
            let (all, per) = sc.scene.feature_points();
            let pts = &all[k * per * 3..(k + 1) * per * 3];
            let low = pts.chunks(3).map(|p| (u[0] * p[0] + u[1] * p[1] + u[2] * p[2]) / 10.0).fold(f32::INFINITY, f32::min);
            let z = sc.scene.normalizer.center[2] + sc.scene.normalizer.half_extent[2] * x0[2] + low;
            let g = sc.scene.support_tops.iter().map(|t| z - t).min_by(|a, b| a.abs().total_cmp(&b.abs())).unwrap();
            gaps.push(g * 1000.0);
        }
    }
    gaps.sort_by(|a, b| a.total_cmp(b));
    let q = |f: f64| gaps[((gaps.len() - 1) as f64 * f) as usize];
    println!("gap at the true pose (mm): p10 {:.1} p25 {:.1} p50 {:.1} p75 {:.1} p90 {:.1} (n {})", q(0.1), q(0.25), q(0.5), q(0.75), q(0.9), gaps.len());
    println!("t\tsqrt(1-ab)\tdz_med_mm\tdz_p90_mm\ttilt_med_deg\ttilt_p90_deg\tnoise_z_med_mm");
    // Levels as fractions of T, so models trained at different T are compared at the same
    // noise: T = 100 gives t = 1, 2, 3, 6, 12, 25, 50; T = 1000 adds the finer 1, 2, 4, 10, 20.
    let mut levels: Vec<usize> = [0.001, 0.002, 0.004, 0.01, 0.02, 0.03, 0.06, 0.12, 0.25, 0.5]
        .iter()
        .map(|u: &f64| (u * config.train_steps as f64).round() as usize)
        .filter(|&t| t > 0)
        .collect();
    levels.dedup();
    for &t in &levels {
        let ab = schedule.alpha_bar(t);
        let (a, b) = (ab.sqrt() as f32, (1.0 - ab).sqrt() as f32);
        let (mut dz, mut tilt, mut nz) = (Vec::new(), Vec::new(), Vec::new());
        for chunk in scenes.chunks(16) {
            let refs: Vec<&TrainingScene> = chunk.iter().collect();
            let batch = scene_batch(&refs, &config, &device)?;
            let enc = model.encode(&batch);
            let n_max = refs.iter().map(|s| s.target.len()).max().unwrap();
            let mut x = vec![0f32; refs.len() * n_max * 9];
            for (s, sc) in refs.iter().enumerate() {
                for (k, x0) in sc.target.iter().enumerate() {
                    for c in 0..9 {
                        let e: f32 = if sc.moved[k] { StandardNormal.sample(&mut rng) } else { 0.0 };
                        x[(s * n_max + k) * 9 + c] = if sc.moved[k] { a * x0[c] + b * e } else { x0[c] };
                    }
                }
            }
            let xt = Tensor::<3>::from_data(TensorData::new(x.clone(), [refs.len(), n_max, 9]), &device);
            let tau = Tensor::<1>::from_data(TensorData::new(vec![t as f32 / config.train_steps as f32; refs.len()], [refs.len()]), &device);
            let eps: Vec<f32> = model.denoise(&enc, xt, tau).into_data().try_to_vec()?;
            for (s, sc) in refs.iter().enumerate() {
                for (k, x0) in sc.target.iter().enumerate() {
                    if !sc.moved[k] {
                        continue;
                    }
                    let o = (s * n_max + k) * 9;
                    let hat: Vec<f32> = (0..9).map(|c| (x[o + c] - b * eps[o + c]) / a).collect();
                    let h = sc.scene.normalizer.half_extent[2];
                    dz.push(((hat[2] - x0[2]) * h * 1000.0).abs());
                    nz.push(((x[o + 2] / a - x0[2]) * h * 1000.0).abs());
                    let (u, v) = (up_axis(&hat), up_axis(x0));
                    let dot = (u[0] * v[0] + u[1] * v[1] + u[2] * v[2]).clamp(-1.0, 1.0);
                    tilt.push(dot.acos().to_degrees());
                }
            }
        }
        let q = |v: &mut Vec<f32>, f: f64| {
            v.sort_by(|a, b| a.total_cmp(b));
            v[((v.len() - 1) as f64 * f) as usize]
        };
        println!(
            "{t}\t{b:.3}\t{:.1}\t{:.1}\t{:.2}\t{:.2}\t{:.1}",
            q(&mut dz, 0.5), q(&mut dz, 0.9), q(&mut tilt, 0.5), q(&mut tilt, 0.9), q(&mut nz, 0.5)
        );
    }
    Ok(())
}
