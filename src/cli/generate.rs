//! `rearrange gen-scene` and `rearrange gen-data`: simulated scenes and training sets.

use super::CliError;
use crate::scene::{write_ply, PlyEncoding};
use crate::dataset::write_dataset;
use crate::sim::{generate_scene, generate_scene_of, CameraConfig};
use std::path::PathBuf;

/// Flags of `rearrange gen-scene`.
#[derive(clap::Args, Debug)]
pub struct GenSceneArgs {
    /// Generator seed (same seed, same scene).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Number of objects on the shelf.
    #[arg(long, default_value_t = 4)]
    pub objects: usize,
    /// Place exactly these catalog objects (overrides --objects).
    #[arg(long = "with", num_args = 1..)]
    pub with: Vec<String>,
    /// Output PLY; the truth sidecar goes beside it as NAME.truth.json.
    #[arg(long)]
    pub out: PathBuf,
    /// Write the PLY body as ASCII instead of binary little endian.
    #[arg(long)]
    pub ascii: bool,
}

/// Flags of `rearrange gen-data`.
#[derive(clap::Args, Debug)]
pub struct GenDataArgs {
    /// Number of scenes (train + validation; validation is every seed ≡ 0 mod 10).
    #[arg(long)]
    pub scenes: usize,
    /// Base seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output folder (train.bin, val.bin).
    #[arg(long)]
    pub out: PathBuf,
}

/// The truth sidecar path of a scene path: `NAME.ply` → `NAME.truth.json`.
pub fn truth_path(scene: &std::path::Path) -> PathBuf {
    scene.with_extension("truth.json")
}

/// Writes one simulated scene and its truth.
pub fn gen_scene(args: &GenSceneArgs) -> Result<i32, CliError> {
    let generated = if args.with.is_empty() {
        generate_scene(args.seed, args.objects)
    } else {
        generate_scene_of(args.seed, &args.with, &CameraConfig::scene())
    };
    let (scene, truth) = generated.map_err(CliError::input)?;
    let enc = if args.ascii { PlyEncoding::Ascii } else { PlyEncoding::BinaryLittleEndian };
    write_ply(&args.out, &scene, enc).map_err(CliError::input)?;
    let tp = truth_path(&args.out);
    truth.write_json(&tp).map_err(CliError::input)?;
    println!("wrote {} ({} objects) and {}", args.out.display(), scene.objects().count(), tp.display());
    Ok(0)
}

/// Writes a training set.
pub fn gen_data(args: &GenDataArgs) -> Result<i32, CliError> {
    let t = std::time::Instant::now();
    let stats = write_dataset(&args.out, args.scenes, args.seed, true).map_err(CliError::input)?;
    let secs = t.elapsed().as_secs_f64();
    println!("{stats:?}");
    println!("{} scenes in {:.1} s ({:.1} scenes/s)", args.scenes, secs, args.scenes as f64 / secs.max(1e-9));
    Ok(0)
}
