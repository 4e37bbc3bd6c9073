//! Draw unguided samples of the learned prior (every object moved, no goal, no checks) with
//! `rearrange sample`'s preset, and print where each sample puts each object.
//!
//!     cargo run --release --example sample_prior -- scenes/shelf.ply 4

use rearrange::sampler::SamplerKind;
use rearrange::plan::DEFAULT_PLAN_STEPS;
use rearrange::prior::{PriorPreset, PriorSampler};
use rearrange::read_ply;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let scene = read_ply(args.next().unwrap_or_else(|| "scenes/shelf.ply".into()))?;
    let samples: usize = args.next().map(|s| s.parse()).transpose()?.unwrap_or(4);
    let config = PriorPreset::default().config(SamplerKind::Ddim, DEFAULT_PLAN_STEPS, samples, 0);
    let sampler = PriorSampler::load(&config)?;
    for (k, sample) in sampler.sample(&scene)?.iter().enumerate() {
        let placed: Vec<String> = sample.iter().map(|o| format!("{} at ({:.2}, {:.2}, {:.2})", o.label, o.position[0], o.position[1], o.position[2])).collect();
        println!("sample {k}: {}", placed.join("; "));
    }
    Ok(())
}
