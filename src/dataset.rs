//! Training examples: the data the pose model learns from (written by `gen-data`).
//!
//! An example holds the environment cloud, each object's cloud as observed in an initial
//! arrangement, and the object's target pose in a second valid arrangement. The target is
//! expressed by the transform contract (docs/architecture.md) relative to the observed
//! centred cloud:
//! target points = `target_rotation · (p - centroid(p)) + target_center`.

use crate::geometry::Point;
use nalgebra::Rotation3;

/// One object of a training example.
#[derive(Clone, Debug, PartialEq)]
pub struct ExampleObject {
    /// Catalog name (e.g. `mustard_bottle`).
    pub label: String,
    /// Observed cloud in the world frame (initial arrangement, single view).
    pub points: Vec<Point>,
    /// Rotation applied to the centred observed cloud to reach the target arrangement.
    pub target_rotation: Rotation3<f32>,
    /// Where the observed centroid lands in the target arrangement (world frame).
    pub target_center: Point,
    /// Moved objects are generated; fixed objects keep their pose (rotation = I, centre = centroid).
    pub moved: bool,
    /// The perceived whole object: the vertices of its collision proxy
    /// ([`crate::perception::ObjectProxy::proxy_points`], completed from the single view the way
    /// plans complete theirs, from the dataset camera's cloud), relative to the centroid of
    /// `points` (metres). Empty in version-1 and -2 files, and when the scene's proxies could
    /// not be built.
    pub completed: Vec<Point>,
}

/// One training scene.
#[derive(Clone, Debug, PartialEq)]
pub struct Example {
    /// Generator seed of the scene (train/validation split is by seed).
    pub seed: u64,
    /// Environment (shelf) cloud, world frame.
    pub env_points: Vec<Point>,
    /// Top height (world z) of every board of the shelf, from the simulator (bottom first);
    /// empty in version-1 files, which did not store them. Training conditions the network
    /// on these exact tops; at planning time the perceived boards stand in for them.
    pub board_tops: Vec<f32>,
    /// 1-8 objects.
    pub objects: Vec<ExampleObject>,
}

// ---------------------------------------------------------------------------------------------
// Generation and the binary file format (docs/formats.md "Training dataset").

use crate::sim::camera::CameraConfig;
use crate::sim::place::{arrange, Placed};
use crate::sim::shelf::Shelf;
use crate::sim::{choose_objects, observe_arrangement, rng_for, SimError};
use byteorder::{LittleEndian, ReadBytesExt, WriteBytesExt};
use rand::seq::index::sample;
use rand::Rng;
use rayon::prelude::*;
use std::io::{BufReader, BufWriter, Read, Seek, SeekFrom, Write};
use std::path::Path;

/// Fewest objects per example.
pub const MIN_EXAMPLE_OBJECTS: usize = 1;
/// Most objects per example.
pub const MAX_EXAMPLE_OBJECTS: usize = 8;
/// Probability that an object is fixed (keeps its pose) in the target arrangement.
pub const FIXED_PROBABILITY: f64 = 0.3;
/// Most points stored per object cloud.
pub const MAX_OBJECT_POINTS: usize = 512;
/// Most points stored for the environment cloud.
pub const MAX_ENV_POINTS: usize = 2048;
/// Shelves tried per example before it is given up.
pub const EXAMPLE_SHELF_ATTEMPTS: usize = 4;
/// Scene seeds with `seed % VALIDATION_MODULUS == 0` go to the validation file.
pub const VALIDATION_MODULUS: u64 = 10;
/// File magic.
pub const DATASET_MAGIC: [u8; 4] = *b"RRDS";
/// File format version written (version 2 added the board tops, version 3 the completed
/// object shapes).
pub const DATASET_VERSION: u32 = 3;
/// Oldest version read (no board tops).
pub const DATASET_VERSION_MIN: u32 = 1;
/// Most board tops an example may claim (a corrupt-file guard; shelves have 2-4).
const MAX_STORED_BOARDS: u32 = 64;
/// Byte offset of the example count in the header.
const COUNT_OFFSET: u64 = 8;
/// Scenes generated in parallel before their examples are written (bounds memory).
const CHUNK: usize = 256;
/// Training file name.
pub const TRAIN_FILE: &str = "train.bin";
/// Validation file name.
pub const VAL_FILE: &str = "val.bin";

/// SplitMix64 finaliser: decorrelates consecutive integers into well-spread seeds.
fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Seed of scene `index` of a dataset generated with `seed`.
pub fn scene_seed(seed: u64, index: u64) -> u64 {
    splitmix64(splitmix64(seed) ^ index)
}

/// Whether a scene seed belongs to the validation split.
pub fn is_validation(scene_seed: u64) -> bool {
    scene_seed % VALIDATION_MODULUS == 0
}

/// Random subset of at most `max` points (order of the draw), deterministic by `rng`.
fn subsample<R: Rng + ?Sized>(rng: &mut R, pts: &[Point], max: usize) -> Vec<Point> {
    if pts.len() <= max {
        return pts.to_vec();
    }
    sample(rng, pts.len(), max).into_iter().map(|i| pts[i]).collect()
}

fn centroid(pts: &[Point]) -> Point {
    let sum = pts.iter().fold(crate::geometry::Vec3::zeros(), |a, p| a + p.coords);
    Point::from(sum / pts.len().max(1) as f32)
}

/// One training example for a scene seed (deterministic by seed).
pub fn generate_example(seed: u64) -> Result<Example, SimError> {
    let mut rng = rng_for(seed);
    let n = rng.random_range(MIN_EXAMPLE_OBJECTS..=MAX_EXAMPLE_OBJECTS);
    let objects = choose_objects(&mut rng, n);
    let cfg = CameraConfig::dataset();
    let mut last = None;
    for _ in 0..EXAMPLE_SHELF_ATTEMPTS {
        let shelf = Shelf::random(&mut rng);
        let obs = match observe_arrangement(&mut rng, &shelf, &objects, &cfg, seed) {
            Ok(o) => o,
            Err(e) => {
                last = Some(e);
                continue;
            }
        };
        let mut fixed: Vec<bool> = (0..n).map(|_| rng.random_bool(FIXED_PROBABILITY)).collect();
        if fixed.iter().all(|&f| f) {
            let k = rng.random_range(0..n);
            fixed[k] = false;
        }
        let targets = match target_arrangement(&mut rng, &shelf, &obs.placed, &fixed, seed) {
            Ok(t) => t,
            Err(e) => {
                // Too crowded around the fixed objects: let everything move instead.
                fixed.iter_mut().for_each(|f| *f = false);
                match target_arrangement(&mut rng, &shelf, &obs.placed, &fixed, seed) {
                    Ok(t) => t,
                    Err(_) => {
                        last = Some(e);
                        continue;
                    }
                }
            }
        };
        let completed = completed_proxies(&obs);
        let env_points = subsample(&mut rng, &obs.observation.env, MAX_ENV_POINTS);
        let labels = crate::sim::unique_labels(&objects);
        let mut out = Vec::with_capacity(n);
        for k in 0..n {
            let points = subsample(&mut rng, &obs.observation.objects[k], MAX_OBJECT_POINTS);
            let c = centroid(&points);
            // Target transform of the object: D = T_target · T_initial⁻¹ moves every observed
            // point to where it is in the target arrangement; R = rot(D), centre = D · c.
            let d = targets[k].pose * obs.placed[k].pose.inverse();
            let (target_rotation, target_center) = if fixed[k] { (Rotation3::identity(), c) } else { (d.rotation.to_rotation_matrix(), d * c) };
            let completed = completed.get(k).map(|proxy| proxy.proxy_points_relative_to(&c)).unwrap_or_default();
            out.push(ExampleObject { label: labels[k].clone(), points, target_rotation, target_center, moved: !fixed[k], completed });
        }
        let board_tops = shelf.boards.iter().map(|b| b.top_z).collect();
        return Ok(Example { seed, env_points, board_tops, objects: out });
    }
    Err(last.unwrap_or(SimError::PlacementFailed { objects: n, attempts: EXAMPLE_SHELF_ATTEMPTS, seed }))
}

/// Each object's collision proxy in the observed scene, built the way plans build theirs
/// ([`crate::perception::perceive`] on the whole segmented cloud of the dataset camera,
/// with that camera). Empty when the proxies cannot be built (the network then falls back to
/// the seen points).
fn completed_proxies(obs: &crate::sim::Observed) -> Vec<crate::perception::ObjectProxy> {
    crate::perception::perceive(&crate::sim::observed_scene(obs)).map(|p| p.objects).unwrap_or_default()
}

/// The target arrangement: fixed objects stay, the others are re-placed around them.
/// Returns one placement per input object, in order.
fn target_arrangement<R: Rng + ?Sized>(rng: &mut R, shelf: &Shelf, initial: &[Placed], fixed: &[bool], seed: u64) -> Result<Vec<Placed>, SimError> {
    let kept: Vec<Placed> = initial.iter().zip(fixed).filter(|(_, &f)| f).map(|(p, _)| p.clone()).collect();
    let moving: Vec<usize> = initial.iter().zip(fixed).filter(|(_, &f)| !f).map(|(p, _)| p.object).collect();
    let mut new = arrange(rng, shelf, &moving, &kept, seed)?.into_iter();
    let mut out = Vec::with_capacity(initial.len());
    for (p, &f) in initial.iter().zip(fixed) {
        if f {
            out.push(p.clone());
        } else {
            // Internal invariant: `arrange` returns one placement per moving object.
            out.push(new.next().expect("one placement per moving object")); // invariant: placement returns one pose per moving object
        }
    }
    Ok(out)
}

/// What `write_dataset` produced.
#[derive(Clone, Debug, PartialEq)]
pub struct DatasetStats {
    /// Examples written to `train.bin`.
    pub train: usize,
    /// Examples written to `val.bin`.
    pub val: usize,
    /// Scenes that could not be generated (skipped).
    pub failed: usize,
    /// Wall time (s).
    pub seconds: f64,
}

fn io_err(path: &Path) -> impl Fn(std::io::Error) -> SimError + '_ {
    move |source| SimError::Io { path: path.display().to_string(), source }
}

/// Appends one example in the binary format.
pub fn write_example<W: Write>(w: &mut W, ex: &Example) -> std::io::Result<()> {
    write_example_as(w, ex, DATASET_VERSION)
}

/// Appends one example in the binary format of `version` (older versions leave out the fields
/// they did not have; for tests of the reader).
pub(crate) fn write_example_as<W: Write>(w: &mut W, ex: &Example, version: u32) -> std::io::Result<()> {
    let write_points = |w: &mut W, pts: &[Point]| -> std::io::Result<()> {
        w.write_u32::<LittleEndian>(pts.len() as u32)?;
        for p in pts {
            w.write_f32::<LittleEndian>(p.x)?;
            w.write_f32::<LittleEndian>(p.y)?;
            w.write_f32::<LittleEndian>(p.z)?;
        }
        Ok(())
    };
    w.write_u64::<LittleEndian>(ex.seed)?;
    write_points(w, &ex.env_points)?;
    if version >= 2 {
        w.write_u32::<LittleEndian>(ex.board_tops.len() as u32)?;
        for &z in &ex.board_tops {
            w.write_f32::<LittleEndian>(z)?;
        }
    }
    w.write_u32::<LittleEndian>(ex.objects.len() as u32)?;
    for o in &ex.objects {
        let label = o.label.as_bytes();
        w.write_u16::<LittleEndian>(label.len().min(u16::MAX as usize) as u16)?;
        w.write_all(&label[..label.len().min(u16::MAX as usize)])?;
        w.write_u8(u8::from(o.moved))?;
        let m = o.target_rotation.matrix();
        for r in 0..3 {
            for c in 0..3 {
                w.write_f32::<LittleEndian>(m[(r, c)])?;
            }
        }
        for k in 0..3 {
            w.write_f32::<LittleEndian>(o.target_center[k])?;
        }
        write_points(w, &o.points)?;
        if version >= 3 {
            write_points(w, &o.completed)?;
        }
    }
    Ok(())
}

/// Streams examples into a dataset file; the file appears only on `finish`.
pub struct DatasetWriter {
    path: std::path::PathBuf,
    tmp: std::path::PathBuf,
    out: BufWriter<std::fs::File>,
    count: u64,
}

impl DatasetWriter {
    /// Starts a dataset file at `path`.
    pub fn create(path: &Path) -> Result<DatasetWriter, SimError> {
        let tmp = path.with_extension("bin.tmp");
        let file = std::fs::File::create(&tmp).map_err(io_err(&tmp))?;
        let mut out = BufWriter::new(file);
        out.write_all(&DATASET_MAGIC).map_err(io_err(&tmp))?;
        out.write_u32::<LittleEndian>(DATASET_VERSION).map_err(io_err(&tmp))?;
        out.write_u64::<LittleEndian>(0).map_err(io_err(&tmp))?;
        Ok(DatasetWriter { path: path.to_path_buf(), tmp, out, count: 0 })
    }

    /// Appends one example.
    pub fn push(&mut self, ex: &Example) -> Result<(), SimError> {
        write_example(&mut self.out, ex).map_err(io_err(&self.tmp))?;
        self.count += 1;
        Ok(())
    }

    /// Writes the example count into the header and moves the file into place.
    pub fn finish(mut self) -> Result<(), SimError> {
        let tmp = self.tmp.clone();
        let res = (|| -> std::io::Result<()> {
            self.out.flush()?;
            let f = self.out.get_mut();
            f.seek(SeekFrom::Start(COUNT_OFFSET))?;
            f.write_u64::<LittleEndian>(self.count)?;
            f.sync_all()?;
            Ok(())
        })();
        if let Err(e) = res {
            let _ = std::fs::remove_file(&tmp);
            return Err(io_err(&tmp)(e));
        }
        std::fs::rename(&tmp, &self.path).map_err(io_err(&self.path))
    }
}

/// Generates `n_scenes` examples from `seed` in parallel and writes `dir/train.bin` and
/// `dir/val.bin` (split by scene seed). Scenes that cannot be generated are skipped and counted.
pub fn write_dataset(dir: impl AsRef<Path>, n_scenes: usize, seed: u64, progress: bool) -> Result<DatasetStats, SimError> {
    let dir = dir.as_ref();
    let start = std::time::Instant::now();
    std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    let mut train = DatasetWriter::create(&dir.join(TRAIN_FILE))?;
    let mut val = DatasetWriter::create(&dir.join(VAL_FILE))?;
    let bar = if progress { indicatif::ProgressBar::new(n_scenes as u64) } else { indicatif::ProgressBar::hidden() };
    if let Ok(style) = indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} scenes [{elapsed_precise} < {eta_precise}] {per_sec}") {
        bar.set_style(style);
    }
    let mut failed = 0;
    for chunk_start in (0..n_scenes).step_by(CHUNK) {
        let end = (chunk_start + CHUNK).min(n_scenes);
        let results: Vec<(u64, Result<Example, SimError>)> = (chunk_start..end)
            .into_par_iter()
            .map(|i| {
                let s = scene_seed(seed, i as u64);
                let r = generate_example(s);
                bar.inc(1);
                (s, r)
            })
            .collect();
        for (s, r) in results {
            match r {
                Ok(ex) if is_validation(s) => val.push(&ex)?,
                Ok(ex) => train.push(&ex)?,
                Err(_) => failed += 1,
            }
        }
    }
    bar.finish_and_clear();
    let stats = DatasetStats { train: train.count as usize, val: val.count as usize, failed, seconds: start.elapsed().as_secs_f64() };
    train.finish()?;
    val.finish()?;
    Ok(stats)
}

/// Reads every example of a dataset file.
pub fn read_examples(path: impl AsRef<Path>) -> Result<Vec<Example>, SimError> {
    let path = path.as_ref();
    let p = || path.display().to_string();
    let file = std::fs::File::open(path).map_err(io_err(path))?;
    let total = file.metadata().map_err(io_err(path))?.len();
    let mut r = BufReader::new(file);
    let corrupt = |what: &str| SimError::Corrupt { path: p(), what: what.to_string() };
    let eof = |_e: std::io::Error| SimError::Corrupt { path: path.display().to_string(), what: "file ends early".into() };
    let mut magic = [0u8; 4];
    r.read_exact(&mut magic).map_err(eof)?;
    if magic != DATASET_MAGIC {
        return Err(SimError::BadMagic { path: p() });
    }
    let version = r.read_u32::<LittleEndian>().map_err(eof)?;
    if !(DATASET_VERSION_MIN..=DATASET_VERSION).contains(&version) {
        return Err(SimError::BadVersion { path: p(), version });
    }
    let count = r.read_u64::<LittleEndian>().map_err(eof)?;
    // Each example takes at least 16 bytes: refuse counts the file cannot hold.
    if count > total / 16 {
        return Err(corrupt(&format!("header claims {count} examples, more than the file can hold")));
    }
    let read_points = |r: &mut BufReader<std::fs::File>| -> Result<Vec<Point>, SimError> {
        let n = r.read_u32::<LittleEndian>().map_err(eof)? as u64;
        if n * 12 > total {
            return Err(corrupt(&format!("point count {n} exceeds the file size")));
        }
        let mut pts = Vec::with_capacity(n as usize);
        for _ in 0..n {
            let x = r.read_f32::<LittleEndian>().map_err(eof)?;
            let y = r.read_f32::<LittleEndian>().map_err(eof)?;
            let z = r.read_f32::<LittleEndian>().map_err(eof)?;
            pts.push(Point::new(x, y, z));
        }
        Ok(pts)
    };
    let mut out = Vec::with_capacity(count as usize);
    for _ in 0..count {
        let seed = r.read_u64::<LittleEndian>().map_err(eof)?;
        let env_points = read_points(&mut r)?;
        let mut board_tops = Vec::new();
        if version >= 2 {
            let n = r.read_u32::<LittleEndian>().map_err(eof)?;
            if n > MAX_STORED_BOARDS {
                return Err(corrupt(&format!("example {seed} claims {n} boards")));
            }
            for _ in 0..n {
                board_tops.push(r.read_f32::<LittleEndian>().map_err(eof)?);
            }
        }
        let n_obj = r.read_u32::<LittleEndian>().map_err(eof)?;
        if n_obj as usize > 4 * MAX_EXAMPLE_OBJECTS {
            return Err(corrupt(&format!("example {seed} claims {n_obj} objects")));
        }
        let mut objects = Vec::with_capacity(n_obj as usize);
        for _ in 0..n_obj {
            let len = r.read_u16::<LittleEndian>().map_err(eof)? as usize;
            let mut label = vec![0u8; len];
            r.read_exact(&mut label).map_err(eof)?;
            let label = String::from_utf8(label).map_err(|_| corrupt("label is not UTF-8"))?;
            let moved = r.read_u8().map_err(eof)? != 0;
            let mut m = [0f32; 9];
            for v in &mut m {
                *v = r.read_f32::<LittleEndian>().map_err(eof)?;
            }
            let target_rotation = Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_row_slice(&m));
            let mut c = [0f32; 3];
            for v in &mut c {
                *v = r.read_f32::<LittleEndian>().map_err(eof)?;
            }
            let points = read_points(&mut r)?;
            let completed = if version >= 3 { read_points(&mut r)? } else { Vec::new() };
            objects.push(ExampleObject { label, points, target_rotation, target_center: Point::from(c), moved, completed });
        }
        out.push(Example { seed, env_points, board_tops, objects });
    }
    let mut rest = [0u8; 1];
    if r.read(&mut rest).map_err(io_err(path))? != 0 {
        return Err(corrupt("data after the last example"));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::pose::observed_to_target;

    #[test]
    fn example_targets_follow_the_contract() {
        for seed in [1u64, 2, 3] {
            let ex = generate_example(seed).unwrap();
            assert_eq!(ex, generate_example(seed).unwrap(), "deterministic");
            assert!((1..=8).contains(&ex.objects.len()));
            assert!(!ex.env_points.is_empty() && ex.env_points.len() <= MAX_ENV_POINTS);
            assert!(ex.objects.iter().any(|o| o.moved));
            assert!((2..=4).contains(&ex.board_tops.len()), "the shelf's boards are stored: {:?}", ex.board_tops);
            assert!(ex.board_tops.windows(2).all(|w| w[0] < w[1]), "bottom first");
            for o in &ex.objects {
                assert!(o.points.len() >= crate::scene::MIN_OBJECT_POINTS && o.points.len() <= MAX_OBJECT_POINTS);
                let c = centroid(&o.points);
                let t = observed_to_target(&c, &o.target_rotation, &o.target_center);
                let moved_c = t.transform_point(&c);
                assert!((moved_c - o.target_center).norm() < 1e-5);
                if !o.moved {
                    assert_eq!(o.target_rotation, Rotation3::identity());
                    assert!((o.target_center - c).norm() < 1e-6);
                }
                // Target rotation keeps the object upright-ish on a board: a proper rotation.
                assert!((o.target_rotation.matrix().determinant() - 1.0).abs() < 1e-4);
            }
        }
    }

    #[test]
    fn dataset_round_trip_and_split() {
        let dir = std::env::temp_dir().join(format!("rearrange-ds-{}", std::process::id()));
        let stats = write_dataset(&dir, 24, 9, false).unwrap();
        assert_eq!(stats.train + stats.val + stats.failed, 24);
        let train = read_examples(dir.join(TRAIN_FILE)).unwrap();
        let val = read_examples(dir.join(VAL_FILE)).unwrap();
        assert_eq!(train.len(), stats.train);
        assert_eq!(val.len(), stats.val);
        assert!(train.iter().all(|e| !is_validation(e.seed)) && val.iter().all(|e| is_validation(e.seed)));
        // Bytes round trip exactly (f32 stored as is).
        let first = &train[0];
        assert_eq!(*first, generate_example(first.seed).unwrap());
        // Truncated and bad-magic files give errors, not panics.
        let bytes = std::fs::read(dir.join(TRAIN_FILE)).unwrap();
        std::fs::write(dir.join("cut.bin"), &bytes[..bytes.len() / 2]).unwrap();
        assert!(matches!(read_examples(dir.join("cut.bin")), Err(SimError::Corrupt { .. })));
        std::fs::write(dir.join("bad.bin"), b"nope nope nope nope").unwrap();
        assert!(matches!(read_examples(dir.join("bad.bin")), Err(SimError::BadMagic { .. })));
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn examples_store_the_completed_proxy_of_each_object() {
        let ex = generate_example(5).unwrap();
        for o in &ex.objects {
            assert!(o.completed.len() >= 4 && o.completed.len() <= crate::perception::proxy::PROXY_POINTS_MAX, "{} has {} completed points", o.label, o.completed.len());
            // Seen from one side, the completed shape covers the seen one across the floor plan
            // (relative to the same centroid, up to the proxy's voxel thinning; heights may
            // differ, as the proxy's bottom is laid on the board it stands on).
            let c = centroid(&o.points);
            let (lo, hi) = o.completed.iter().fold((Point::new(9.0, 9.0, 9.0), Point::new(-9.0, -9.0, -9.0)), |(lo, hi), p| (lo.inf(p), hi.sup(p)));
            for p in &o.points {
                let d = p - c;
                assert!((0..2).all(|a| d[a] >= lo[a] - 0.01 && d[a] <= hi[a] + 0.01), "{}: seen point {d:?} outside the completed box {lo:?}..{hi:?}", o.label);
            }
        }
    }

    #[test]
    fn older_versions_read_without_the_fields_they_lacked() {
        let dir = std::env::temp_dir().join(format!("rearrange-ds-v1-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let ex = generate_example(4).unwrap();
        let file_of = |version: u32| {
            let mut file = Vec::new();
            file.extend_from_slice(&DATASET_MAGIC);
            file.extend_from_slice(&version.to_le_bytes());
            file.extend_from_slice(&1u64.to_le_bytes());
            write_example_as(&mut file, &ex, version).unwrap();
            file
        };
        let no_completed = Example { objects: ex.objects.iter().map(|o| ExampleObject { completed: Vec::new(), ..o.clone() }).collect(), ..ex.clone() };
        std::fs::write(dir.join("v2.bin"), file_of(2)).unwrap();
        assert_eq!(read_examples(dir.join("v2.bin")).unwrap(), vec![no_completed.clone()]);
        let mut file = file_of(1);
        std::fs::write(dir.join("v1.bin"), &file).unwrap();
        let read = read_examples(dir.join("v1.bin")).unwrap();
        assert_eq!(read, vec![Example { board_tops: Vec::new(), ..no_completed }]);
        // A future version is refused.
        file[4..8].copy_from_slice(&(DATASET_VERSION + 1).to_le_bytes());
        std::fs::write(dir.join("v9.bin"), &file).unwrap();
        assert!(matches!(read_examples(dir.join("v9.bin")), Err(SimError::BadVersion { .. })));
        std::fs::remove_dir_all(&dir).ok();
    }
}
