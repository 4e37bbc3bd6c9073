//! Data diagnostic for `ModelConfig::footprint_frames`: how close each moved object's target
//! "up" direction lies to an axis of the frame the network reads it in.
//!
//! For a target rotation `R` (observed cloud → target), the direction of the object that ends
//! up pointing at world z is `u = Rᵀ e_z` in the observed frame and `u' = R_z(−ψ) u` in the
//! footprint frame (`ψ` from `geometry::footprint::footprint_yaw`, as the network computes it).
//! For a box turned onto another face, `u` is a horizontal direction set by the yaw it was
//! observed at, while `u'` should be one of `±x, ±y` of its footprint rectangle. The angle to
//! the nearest frame axis, `acos(max_i |u_i|)`, is printed per label for the objects the target
//! turns off their observed face (`u` more than [`TURNED_DEG`] from `±z`).
//!
//! `cargo run --release --example footprint_alignment -- DATA/val.bin [SCENES]`
use rearrange::diffusion::objective::prepare_examples;
use rearrange::model::ModelConfig;
use rearrange::sim::dataset::read_examples;
use std::collections::BTreeMap;

/// An object counts as turned onto another face when its up direction leaves `±z` by more.
const TURNED_DEG: f32 = 10.0;

fn axis_angle_deg(u: &nalgebra::Vector3<f32>) -> f32 {
    let m = u.x.abs().max(u.y.abs()).max(u.z.abs()) / u.norm().max(1e-9);
    m.min(1.0).acos().to_degrees()
}

/// Percentage of the angles `v` at most `d` degrees.
fn within(v: &[f32], d: f32) -> f32 {
    100.0 * v.iter().filter(|&&a| a <= d).count() as f32 / v.len().max(1) as f32
}

fn quantile(v: &mut [f32], q: f64) -> f32 {
    if v.is_empty() {
        return f32::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    v[((v.len() - 1) as f64 * q).round() as usize]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let path = args.get(1).ok_or("usage: footprint_alignment DATA/val.bin [SCENES]")?;
    let n: usize = args.get(2).map(|s| s.parse()).transpose()?.unwrap_or(500);
    let mut examples = read_examples(path)?;
    examples.truncate(n);
    let config = ModelConfig { footprint_frames: true, ..ModelConfig::default() };
    let scenes = prepare_examples(&examples, &config)?;
    // label -> (observed-frame angles, footprint-frame angles) of turned objects; and counts.
    let mut by_label: BTreeMap<String, (Vec<f32>, Vec<f32>, usize)> = BTreeMap::new();
    for (ex, sc) in examples.iter().zip(&scenes) {
        for (k, obj) in ex.objects.iter().enumerate() {
            if !obj.moved {
                continue;
            }
            let u = obj.target_rotation.inverse() * nalgebra::Vector3::z();
            let entry = by_label.entry(obj.label.clone()).or_default();
            entry.2 += 1;
            if u.z.abs().min(1.0).acos().to_degrees() <= TURNED_DEG {
                continue;
            }
            let framed = nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::z_axis(), -sc.scene.footprint_yaws[k]) * u;
            entry.0.push(axis_angle_deg(&u));
            entry.1.push(axis_angle_deg(&framed));
        }
    }
    println!("{} scenes; objects turned off their observed face (up > {TURNED_DEG}° from ±z): angle of the up direction to the nearest frame axis, degrees", scenes.len());
    println!("| label | moved | turned | observed p50 | observed p90 | footprint p50 | footprint p90 | footprint within 2° | footprint within 5° |");
    println!("|---|---|---|---|---|---|---|---|---|");
    let (mut all_obs, mut all_fp) = (Vec::new(), Vec::new());
    for (label, (obs, fp, moved)) in &mut by_label {
        let (w2, w5) = (within(fp, 2.0), within(fp, 5.0));
        all_obs.extend_from_slice(obs);
        all_fp.extend_from_slice(fp);
        let turned = obs.len();
        if turned == 0 {
            println!("| {label} | {moved} | 0 | – | – | – | – | – | – |");
            continue;
        }
        println!(
            "| {label} | {moved} | {turned} | {:.1} | {:.1} | {:.1} | {:.1} | {w2:.0}% | {w5:.0}% |",
            quantile(obs, 0.5),
            quantile(obs, 0.9),
            quantile(fp, 0.5),
            quantile(fp, 0.9)
        );
    }
    let (w2o, w2f) = (within(&all_obs, 2.0), within(&all_fp, 2.0));
    println!(
        "all turned: {} objects; observed p50 {:.1} p90 {:.1} (within 2°: {w2o:.0}%); footprint p50 {:.1} p90 {:.1} (within 2°: {w2f:.0}%, within 5°: {:.0}%)",
        all_obs.len(),
        quantile(&mut all_obs.clone(), 0.5),
        quantile(&mut all_obs, 0.9),
        quantile(&mut all_fp.clone(), 0.5),
        quantile(&mut all_fp.clone(), 0.9),
        within(&all_fp, 5.0)
    );
    Ok(())
}
