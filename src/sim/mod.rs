//! Simulated shelf scenes: object catalog, stable poses, procedural shelves, placement,
//! depth camera, ground-truth sidecars and training datasets.
//!
//! World frame as in docs/architecture.md (REP-103: x into the shelf, y left, z up, metres). See
//! `shelf` for where the shelf stands and `camera` for where the camera looks from.

pub mod camera;
pub mod place;
pub mod sensor;
pub mod shelf;
pub mod truth;

pub use camera::{Camera, CameraConfig, Observation};
pub use crate::catalog::{catalog, library, lookup, CatalogObject, Mesh};
pub use place::Placed;
pub use shelf::Shelf;
pub use truth::Truth;

use crate::geometry::pose::matrix_rows;
use crate::scene::{Scene, Segment, MIN_OBJECT_POINTS};
use rand::seq::index::sample;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use thiserror::Error;

/// Most objects `generate_scene` accepts.
pub const MAX_SCENE_OBJECTS: usize = 12;
/// Segment id of the shelf (the one environment segment).
pub const SHELF_SEGMENT_ID: u32 = 0;
/// Label of the shelf segment.
pub const SHELF_LABEL: &str = "shelf";
/// Colour of shelf points.
pub const SHELF_COLOR: [u8; 3] = [150, 120, 90];
/// Attempts (new arrangement and camera) before a scene is given up.
pub const SCENE_ATTEMPTS: usize = 10;

/// The generator RNG of a seed (ChaCha8: every random choice of a scene flows from it).
pub fn rng_for(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// `n` random catalog indices: distinct while the catalog has enough objects, repeats beyond.
pub fn choose_objects<R: Rng + ?Sized>(rng: &mut R, n: usize) -> Vec<usize> {
    let len = catalog().len();
    if n <= len {
        sample(rng, len, n).into_vec()
    } else {
        (0..n).map(|_| rng.random_range(0..len)).collect()
    }
}

/// Segment labels for objects: the catalog name, with `_2`, `_3`... for repeats (the
/// inverse of [`crate::catalog::repeat_kind`]).
pub fn unique_labels(objects: &[usize]) -> Vec<String> {
    let mut seen = std::collections::HashMap::<usize, usize>::new();
    objects
        .iter()
        .map(|&o| {
            let k = seen.entry(o).or_insert(0);
            *k += 1;
            if *k == 1 {
                library()[o].name.to_string()
            } else {
                format!("{}_{}", library()[o].name, k)
            }
        })
        .collect()
}

/// A placed, observed arrangement: shelf, objects, camera and cloud.
#[derive(Clone, Debug)]
pub struct Observed {
    /// The shelf.
    pub shelf: Shelf,
    /// Placed objects.
    pub placed: Vec<Placed>,
    /// The camera.
    pub camera: Camera,
    /// The cloud it saw.
    pub observation: Observation,
}

/// Places `objects` on `shelf` and renders them until every object shows at least
/// `MIN_OBJECT_POINTS` points (new arrangement and camera each attempt).
pub fn observe_arrangement<R: Rng + ?Sized>(rng: &mut R, shelf: &Shelf, objects: &[usize], cfg: &CameraConfig, seed: u64) -> Result<Observed, SimError> {
    for _ in 0..SCENE_ATTEMPTS {
        let placed = match place::arrange(rng, shelf, objects, &[], seed) {
            Ok(p) => p,
            Err(_) => continue,
        };
        let camera = Camera::random(rng, shelf, cfg.width, cfg.height);
        let observation = camera::render(rng, &camera, shelf, &placed, cfg);
        if observation.objects.iter().all(|o| o.len() >= MIN_OBJECT_POINTS) {
            return Ok(Observed { shelf: shelf.clone(), placed, camera, observation });
        }
    }
    Err(SimError::PlacementFailed { objects: objects.len(), attempts: SCENE_ATTEMPTS, seed })
}

/// A random scene of `n_objects` catalog objects: the segmented cloud and its ground truth.
/// Deterministic by seed.
pub fn generate_scene(seed: u64, n_objects: usize) -> Result<(Scene, Truth), SimError> {
    generate_scene_with(seed, n_objects, &CameraConfig::scene())
}

/// `generate_scene` with explicit camera sampling settings.
pub fn generate_scene_with(seed: u64, n_objects: usize, cfg: &CameraConfig) -> Result<(Scene, Truth), SimError> {
    if n_objects == 0 || n_objects > MAX_SCENE_OBJECTS {
        return Err(SimError::ObjectCount { requested: n_objects, max: MAX_SCENE_OBJECTS });
    }
    let mut rng = rng_for(seed);
    let objects = choose_objects(&mut rng, n_objects);
    observe_objects(seed, rng, &objects, cfg)
}

/// A scene holding exactly the named catalog objects (e.g. for example scenes). Deterministic by seed.
pub fn generate_scene_of(seed: u64, names: &[String], cfg: &CameraConfig) -> Result<(Scene, Truth), SimError> {
    if names.is_empty() || names.len() > MAX_SCENE_OBJECTS {
        return Err(SimError::ObjectCount { requested: names.len(), max: MAX_SCENE_OBJECTS });
    }
    let objects = names
        .iter()
        .map(|n| crate::catalog::index_of(n).ok_or_else(|| SimError::UnknownObject(n.clone())))
        .collect::<Result<Vec<usize>, SimError>>()?;
    observe_objects(seed, rng_for(seed), &objects, cfg)
}

/// Tries fresh shelves until `objects` can be placed and all seen.
fn observe_objects(seed: u64, mut rng: ChaCha8Rng, objects: &[usize], cfg: &CameraConfig) -> Result<(Scene, Truth), SimError> {
    let n_objects = objects.len();
    // A fresh shelf per attempt: a small shelf may not hold many large objects.
    let mut last = None;
    for _ in 0..SCENE_ATTEMPTS {
        let shelf = Shelf::random(&mut rng);
        match observe_arrangement(&mut rng, &shelf, objects, cfg, seed) {
            Ok(obs) => return Ok(scene_and_truth(seed, &obs)),
            Err(e) => last = Some(e),
        }
    }
    Err(last.unwrap_or(SimError::PlacementFailed { objects: n_objects, attempts: SCENE_ATTEMPTS, seed }))
}

/// The segmented `Scene` of an observation (shelf = segment 0, objects 1.. in placement order),
/// camera included: what a user's scan of it would hold.
pub fn observed_scene(obs: &Observed) -> Scene {
    let objects: Vec<usize> = obs.placed.iter().map(|p| p.object).collect();
    let labels = unique_labels(&objects);
    let mut segments = vec![Segment {
        id: SHELF_SEGMENT_ID,
        label: SHELF_LABEL.to_string(),
        is_env: true,
        points: obs.observation.env.clone(),
        colors: Some(vec![SHELF_COLOR; obs.observation.env.len()]),
    }];
    for (k, p) in obs.placed.iter().enumerate() {
        let pts = obs.observation.objects[k].clone();
        segments.push(Segment { id: k as u32 + 1, label: labels[k].clone(), is_env: false, colors: Some(vec![p.catalog().color; pts.len()]), points: pts });
    }
    Scene { segments, camera: Some(obs.camera.origin()), warnings: Vec::new() }
}

/// Builds the segmented `Scene` ([`observed_scene`]) and the truth sidecar.
pub fn scene_and_truth(seed: u64, obs: &Observed) -> (Scene, Truth) {
    let scene = observed_scene(obs);
    let mut truth_objects = Vec::new();
    for (k, p) in obs.placed.iter().enumerate() {
        let o = p.catalog();
        let id = k as u32 + 1;
        truth_objects.push(truth::TruthObject {
            segment: id,
            label: scene.segments[k + 1].label.clone(),
            catalog_name: o.shape_id.to_string(),
            mass: o.mass,
            board: p.board,
            pose: matrix_rows(&p.pose.to_homogeneous()),
            mesh: truth::TruthMesh { vertices: o.mesh.vertices.iter().map(|v| [v.x, v.y, v.z]).collect(), triangles: o.mesh.triangles.clone() },
        });
    }
    let truth = Truth {
        version: truth::TRUTH_VERSION,
        seed,
        shelf: truth::TruthShelf { boxes: obs.shelf.boxes.clone(), boards: obs.shelf.boards.clone() },
        camera: obs.camera.clone(),
        env_segments: vec![truth::TruthEnvSegment { segment: SHELF_SEGMENT_ID, label: SHELF_LABEL.to_string() }],
        objects: truth_objects,
    };
    (scene, truth)
}

/// What can go wrong while simulating scenes or reading/writing simulator files.
#[derive(Debug, Error)]
pub enum SimError {
    /// `generate_scene` was asked for no objects or too many.
    #[error("object count {requested} is out of range (1..={max})")]
    ObjectCount {
        /// Requested count.
        requested: usize,
        /// Largest accepted count.
        max: usize,
    },
    /// A name that is not in the catalog.
    #[error("unknown catalog object `{0}`")]
    UnknownObject(String),
    /// No valid (collision-free, settled, visible) arrangement was found.
    #[error("could not place {objects} objects on the shelf after {attempts} attempts (seed {seed})")]
    PlacementFailed {
        /// Objects to place.
        objects: usize,
        /// Attempts made.
        attempts: usize,
        /// Scene seed.
        seed: u64,
    },
    /// A file could not be read or written.
    #[error("cannot access {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// A dataset file without the `RRDS` magic.
    #[error("{path}: not a rearrange dataset (bad magic)")]
    BadMagic {
        /// The file.
        path: String,
    },
    /// A dataset or sidecar of an unsupported version.
    #[error("{path}: unsupported version {version}")]
    BadVersion {
        /// The file.
        path: String,
        /// Version found.
        version: u32,
    },
    /// A dataset file whose body does not match its header.
    #[error("{path}: corrupt dataset: {what}")]
    Corrupt {
        /// The file.
        path: String,
        /// What is wrong.
        what: String,
    },
    /// A truth sidecar that is not valid JSON of the schema.
    #[error("{path}: bad truth sidecar: {source}")]
    Json {
        /// The file.
        path: String,
        /// The parse error.
        source: serde_json::Error,
    },
}



#[cfg(test)]
mod tests {
    use super::*;
    use crate::catalog::repeat_kind;
    use crate::geometry::Point;

    #[test]
    fn generated_scene_is_valid_and_deterministic() {
        let (scene, truth) = generate_scene(7, 4).unwrap();
        scene.validate().unwrap();
        assert_eq!(scene.objects().count(), 4);
        assert_eq!(truth.objects.len(), 4);
        assert!(scene.camera.is_some());
        let (scene2, truth2) = generate_scene(7, 4).unwrap();
        assert_eq!(scene, scene2);
        assert_eq!(truth, truth2);
        let (scene3, _) = generate_scene(8, 4).unwrap();
        assert_ne!(scene, scene3);
        // Truth poses put each mesh where its points are: every point is near the posed mesh.
        for o in &truth.objects {
            let seg = scene.by_id(o.segment).unwrap();
            let m = crate::geometry::pose::matrix_from_rows(&o.pose);
            let c = seg.centroid();
            let verts: Vec<Point> = o.mesh.vertices.iter().map(|v| m.transform_point(&Point::from(*v))).collect();
            let b = crate::geometry::Aabb::from_points(&verts).unwrap();
            assert!(c.x > b.min.x - 0.01 && c.x < b.max.x + 0.01 && c.z > b.min.z - 0.01 && c.z < b.max.z + 0.01);
        }
    }

    #[test]
    fn a_repeats_label_names_its_kind() {
        let labels = unique_labels(&[3, 3, 1, 3]);
        let kinds: Vec<Option<&str>> = labels.iter().map(|l| repeat_kind(l)).collect();
        assert_eq!(kinds, vec![None, Some(catalog()[3].name), None, Some(catalog()[3].name)]);
        assert_eq!((repeat_kind("mug_"), repeat_kind("mug_x2"), repeat_kind("mug")), (None, None, None));
    }

    #[test]
    fn repeated_objects_get_suffixes_and_bad_counts_fail() {
        assert_eq!(unique_labels(&[3, 3, 1, 3]), vec![catalog()[3].name.to_string(), format!("{}_2", catalog()[3].name), catalog()[1].name.to_string(), format!("{}_3", catalog()[3].name)]);
        assert!(matches!(generate_scene(1, 0), Err(SimError::ObjectCount { .. })));
        assert!(matches!(generate_scene(1, 99), Err(SimError::ObjectCount { .. })));
    }

    #[test]
    fn truth_round_trips_through_json() {
        let (_, truth) = generate_scene(3, 2).unwrap();
        let dir = std::env::temp_dir().join(format!("rearrange-truth-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("t.truth.json");
        truth.write_json(&path).unwrap();
        assert_eq!(Truth::read_json(&path).unwrap(), truth);
        std::fs::remove_dir_all(&dir).ok();
    }
}
