//! CPU-side preparation of one scene into fixed-size network inputs, and batching of several
//! scenes into tensors.
//!
//! * Objects: each observed cloud is centred on its centroid `c` (the transform contract of
//!   docs/architecture.md), farthest-point subsampled to `points_per_object` points and scaled by
//!   [`LOCAL_SCALE`] (metres -> decimetres). No rotation normalisation: the observed
//!   orientation is what decides which rotations make the object stand. With
//!   [`InputFeatures::footprint_frames`](crate::model::InputFeatures::footprint_frames) each object also gets the yaw of its footprint
//!   ([`PreparedScene::footprint_yaws`]), which the network turns the cloud and pose by; the
//!   prepared clouds and poses stay in the observed frame.
//! * Environment: a seeded random subset of `env_points` points, `env_patches` FPS centres,
//!   and for each centre its `patch_size` nearest neighbours as offsets `(p - centre)·LOCAL_SCALE`;
//!   centres themselves are given in normalised coordinates (see [`PoseNormalizer`]).
//! * Observed poses: an object that does not move keeps the identity transform, i.e. its pose
//!   relative to its centred cloud is `(c, I)`, normalised.
//! * Supports (when [`InputFeatures::support_features`](crate::model::InputFeatures::support_features) is on): the tops of the shelf's boards as
//!   estimated by [`EnvModel::from_points`] from the environment cloud alone (no camera, so
//!   training scenes and user scenes are treated alike), at most [`MAX_SUPPORTS`], ascending.

use crate::geometry::pointcloud::{farthest_point_indices, farthest_point_indices_of_shape, nearest_indices, random_subset_indices};
use super::{ModelConfig, ModelError, PoseNormalizer};
use crate::geometry::footprint::footprint_yaw;
use crate::geometry::{Point, Pose9};
use crate::perception::env::{EnvModel, WallSide};
use burn::prelude::*;
use nalgebra::Rotation3;
use rand::SeedableRng;

/// Scale applied to local (centred) geometry: metres -> decimetres, so clouds are O(1).
pub const LOCAL_SCALE: f32 = 10.0;
/// Largest number of objects per scene the model is trained for.
pub const MAX_OBJECTS: usize = 8;
/// Additive attention bias for padded object slots (softmax weight ~ e^-1e4 = 0).
pub const PAD_BIAS: f32 = -1.0e4;
/// Board tops given to the network per scene (the simulator's shelves have 2 to 4 boards).
pub const MAX_SUPPORTS: usize = 8;
/// Points per object of the completed shape ([`PreparedScene::completed_points`]): the
/// proxies' vertex budget ([`crate::perception::proxy::PROXY_POINTS_MAX`]).
pub const COMPLETED_POINTS: usize = crate::perception::proxy::PROXY_POINTS_MAX;

/// Board-top heights (world z, ascending, at most [`MAX_SUPPORTS`], the lowest kept) of a
/// detected shelf, which the network conditions on.
fn detected_tops(model: &EnvModel) -> Vec<f32> {
    sorted_tops(model.board_tops().into_iter())
}

/// Walls given to the network per scene, in this order: back (its inner face's x), left
/// (max y side, inner face's y), right (min y side, inner face's y).
pub const WALL_SLOTS: [WallSide; 3] = [WallSide::Back, WallSide::Left, WallSide::Right];

/// Inner faces (world x for the back wall, y for the side walls) of the walls that
/// [`EnvModel::from_points`] finds in `env`, in [`WALL_SLOTS`] order; `None` for a wall it
/// does not find (an open back, say) or when it finds no shelf at all.
pub fn wall_faces(env: &[Point]) -> [Option<f32>; WALL_SLOTS.len()] {
    EnvModel::from_points(env).map_or([None; WALL_SLOTS.len()], |model| detected_wall_faces(&model))
}

/// [`wall_faces`] of an already detected shelf.
fn detected_wall_faces(model: &EnvModel) -> [Option<f32>; WALL_SLOTS.len()] {
    WALL_SLOTS.map(|side| model.walls.iter().find(|w| w.side == side).map(|w| w.inner).filter(|v| v.is_finite()))
}

/// Finite tops, ascending, the lowest [`MAX_SUPPORTS`] kept.
fn sorted_tops(tops: impl Iterator<Item = f32>) -> Vec<f32> {
    let mut tops: Vec<f32> = tops.filter(|z| z.is_finite()).collect();
    tops.sort_by(|a, b| a.total_cmp(b));
    tops.truncate(MAX_SUPPORTS);
    tops
}

/// One scene as fixed-size arrays, ready to be batched.
#[derive(Clone, Debug, PartialEq)]
pub struct PreparedScene {
    /// Environment bounds normaliser.
    pub normalizer: PoseNormalizer,
    /// Patch centres, normalised, `[env_patches * 3]`.
    pub env_centres: Vec<f32>,
    /// Patch neighbour offsets scaled by [`LOCAL_SCALE`], `[env_patches * patch_size * 3]`.
    pub env_offsets: Vec<f32>,
    /// Centred, subsampled object clouds scaled by [`LOCAL_SCALE`], `[N * points_per_object * 3]`.
    pub object_points: Vec<f32>,
    /// Centroid of each observed object cloud (world, metres).
    pub centroids: Vec<Point>,
    /// Normalised pose of each object as observed: `(centroid, I)`.
    pub observed_poses: Vec<[f32; 9]>,
    /// Board tops (world z, ascending; empty unless the config asks for support features).
    pub support_tops: Vec<f32>,
    /// With [`InputFeatures::completed_extents`](crate::model::InputFeatures::completed_extents): each object's completed shape, centred on its
    /// centroid and scaled like `object_points`, exactly [`COMPLETED_POINTS`] per object
    /// (farthest-point subsampled, or cycled when fewer), `[N * COMPLETED_POINTS * 3]`; the
    /// seen cloud stands in for an object whose completed shape is not known. Empty otherwise.
    pub completed_points: Vec<f32>,
    /// Yaw `ψ` (radians) of each object's footprint frame, from its subsampled seen cloud
    /// ([`footprint_yaw`]), with [`InputFeatures::footprint_frames`](crate::model::InputFeatures::footprint_frames); 0 for every object otherwise.
    pub footprint_yaws: Vec<f32>,
    /// With [`InputFeatures::wall_features`](crate::model::InputFeatures::wall_features): the walls' inner faces ([`wall_faces`], world
    /// metres, [`WALL_SLOTS`] order); all `None` otherwise.
    pub wall_faces: [Option<f32>; WALL_SLOTS.len()],
    /// Each object's label slot ([`ModelConfig::label_slot`]); every object "unknown"
    /// (`config.labels.len()`) until [`PreparedScene::with_labels`] names them.
    pub label_slots: Vec<usize>,
}

impl PreparedScene {
    /// Prepares an environment cloud and 1..=[`MAX_OBJECTS`] object clouds (world frame).
    /// `seed` drives the environment's random subset, so the result is deterministic. No
    /// board tops or completed shapes are given: boards are detected in `env`, and a model
    /// with [`InputFeatures::completed_extents`](crate::model::InputFeatures::completed_extents) reads the seen clouds instead (plans use
    /// [`PreparedScene::with_perception`]).
    pub fn new(env: &[Point], objects: &[&[Point]], config: &ModelConfig, seed: u64) -> Result<PreparedScene, ModelError> {
        PreparedScene::with_perception(env, objects, config, seed, &[], &[])
    }

    /// [`PreparedScene::new`] given what perception knows beyond the clouds. `tops`: known
    /// board tops (world z) instead of those detected in the environment cloud (the
    /// simulator's exact tops in training, the perceived shelf's camera-aware, refined boards
    /// at planning time); an empty list falls back to detection, and a model without support
    /// features ignores them. `completed`: each object's completed shape (points relative to
    /// the object cloud's centroid, metres: the simulator-side proxy in training, the plan's
    /// proxy at planning time), used with [`InputFeatures::completed_extents`](crate::model::InputFeatures::completed_extents); missing or empty
    /// entries fall back to the seen cloud.
    pub fn with_perception(env: &[Point], objects: &[&[Point]], config: &ModelConfig, seed: u64, tops: &[f32], completed: &[&[Point]]) -> Result<PreparedScene, ModelError> {
        if objects.is_empty() || objects.len() > MAX_OBJECTS {
            return Err(ModelError::InvalidInput(format!("a scene needs 1 to {MAX_OBJECTS} objects, got {}", objects.len())));
        }
        let normalizer = PoseNormalizer::from_env_points(env)?;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let subset = random_subset_indices(env.len(), config.env_points, &mut rng);
        let env_world: Vec<[f32; 3]> = subset.iter().map(|&i| [env[i].x, env[i].y, env[i].z]).collect();
        let centre_idx = farthest_point_indices(&env_world, config.env_patches);
        let mut env_centres = Vec::with_capacity(config.env_patches * 3);
        let mut env_offsets = Vec::with_capacity(config.env_patches * config.patch_size * 3);
        for &ci in &centre_idx {
            let c = env_world[ci];
            env_centres.extend_from_slice(&normalizer.point_to_normalized(&Point::new(c[0], c[1], c[2])));
            for ni in nearest_indices(&env_world, &c, config.patch_size) {
                let p = env_world[ni];
                env_offsets.extend((0..3).map(|a| (p[a] - c[a]) * LOCAL_SCALE));
            }
        }

        let mut object_points = Vec::with_capacity(objects.len() * config.points_per_object * 3);
        let mut centroids = Vec::with_capacity(objects.len());
        let mut observed_poses = Vec::with_capacity(objects.len());
        let mut completed_points = Vec::new();
        let mut footprint_yaws = Vec::with_capacity(objects.len());
        for (k, cloud) in objects.iter().enumerate() {
            if cloud.is_empty() {
                return Err(ModelError::InvalidInput(format!("object {k} has an empty cloud")));
            }
            if cloud.iter().any(|p| !p.coords.iter().all(|v| v.is_finite())) {
                return Err(ModelError::InvalidInput(format!("object {k} has non-finite coordinates")));
            }
            let sum = cloud.iter().fold(nalgebra::Vector3::zeros(), |acc, p| acc + p.coords);
            let centroid = Point::from(sum / cloud.len() as f32);
            let centred: Vec<[f32; 3]> = cloud
                .iter()
                .map(|p| {
                    let d = p - centroid;
                    [d.x * LOCAL_SCALE, d.y * LOCAL_SCALE, d.z * LOCAL_SCALE]
                })
                .collect();
            let subset = farthest_point_indices(&centred, config.points_per_object);
            if config.inputs.footprint_frames {
                let seen: Vec<[f32; 3]> = subset.iter().map(|&i| centred[i]).collect();
                footprint_yaws.push(footprint_yaw(&seen));
            } else {
                footprint_yaws.push(0.0);
            }
            for i in subset {
                object_points.extend_from_slice(&centred[i]);
            }
            if config.inputs.completed_extents {
                let whole: Vec<[f32; 3]> = match completed.get(k).filter(|c| !c.is_empty() && c.iter().all(|p| p.coords.iter().all(|v| v.is_finite()))) {
                    Some(c) => c.iter().map(|p| [p.x * LOCAL_SCALE, p.y * LOCAL_SCALE, p.z * LOCAL_SCALE]).collect(),
                    None => centred.clone(),
                };
                // Exactly COMPLETED_POINTS indices (cycled when the shape has fewer points).
                for i in farthest_point_indices_of_shape(&whole, COMPLETED_POINTS) {
                    completed_points.extend_from_slice(&whole[i]);
                }
            }
            observed_poses.push(normalizer.to_normalized(&Pose9::from_rt(&Rotation3::identity(), &centroid.coords)));
            centroids.push(centroid);
        }
        // One shelf detection serves the board tops (when none are given) and the walls.
        let detect_tops = config.inputs.support_features && tops.is_empty();
        let detected = (detect_tops || config.inputs.wall_features).then(|| EnvModel::from_points(env).ok()).flatten();
        let support_tops = match (config.inputs.support_features, tops.is_empty()) {
            (false, _) => Vec::new(),
            (true, true) => detected.as_ref().map_or_else(Vec::new, detected_tops),
            (true, false) => sorted_tops(tops.iter().copied()),
        };
        let wall_faces = match (&detected, config.inputs.wall_features) {
            (Some(model), true) => detected_wall_faces(model),
            _ => [None; WALL_SLOTS.len()],
        };
        let label_slots = vec![config.inputs.labels.len(); objects.len()];
        Ok(PreparedScene { normalizer, env_centres, env_offsets, object_points, centroids, observed_poses, support_tops, completed_points, footprint_yaws, wall_faces, label_slots })
    }

    /// This scene with its objects' segment labels (one per object, in order), which a model
    /// with [`InputFeatures::labels`](crate::model::InputFeatures::labels) is conditioned on; labels it does not know read "unknown".
    pub fn with_labels(mut self, labels: &[&str], config: &ModelConfig) -> Result<PreparedScene, ModelError> {
        if labels.len() != self.num_objects() {
            return Err(ModelError::InvalidInput(format!("{} labels for {} objects", labels.len(), self.num_objects())));
        }
        self.label_slots = labels.iter().map(|l| config.label_slot(l)).collect();
        Ok(self)
    }

    /// Number of objects.
    pub fn num_objects(&self) -> usize {
        self.centroids.len()
    }

}

/// Several prepared scenes as padded tensors: `S` scenes, `N` = most objects in any of them.
#[derive(Clone, Debug)]
pub struct SceneBatch {
    /// Real object clouds stacked, `[R, P, 3]` (R = total real objects).
    pub object_points: Tensor<3>,
    /// For every padded slot `s*N + n`, the row of `object_points` (or `R` for padding), `[S*N]`.
    pub slot_index: Tensor<1, Int>,
    /// Moved flag per slot (1 moved, 0 fixed or padding), `[S, N, 1]`.
    pub moved: Tensor<3>,
    /// Attention bias per slot (0 real, [`PAD_BIAS`] padding), `[S, N]`; `None` without padding.
    pub pad_bias: Option<Tensor<2>>,
    /// Patch neighbour offsets, `[S, M, K, 3]`.
    pub env_offsets: Tensor<4>,
    /// Patch centres, `[S, M, 3]`.
    pub env_centres: Tensor<3>,
    /// Board tops relative to the environment centre, `top - c_z` (metres), `[S, MAX_SUPPORTS]`
    /// (0 where there is no board).
    pub support_tops: Tensor<2>,
    /// 1 for a real board slot, 0 for padding, `[S, MAX_SUPPORTS]`.
    pub support_valid: Tensor<2>,
    /// Wall inner faces relative to the environment centre (metres; x − c_x for the back wall,
    /// y − c_y for the side walls), `[S, 3]` in [`WALL_SLOTS`] order (0 where there is none).
    pub wall_faces: Tensor<2>,
    /// 1 for a wall found, 0 otherwise, `[S, 3]`.
    pub wall_valid: Tensor<2>,
    /// Half-extents `h` of each scene's normaliser per axis (metres), `[S, 3]`: world
    /// `p - c = h ⊙ p_n`.
    pub half_extent: Tensor<2>,
    /// 1 for a real object slot, 0 for padding, `[S, N]`.
    pub slot_valid: Tensor<2>,
    /// Completed object shapes stacked like `object_points`, `[R, COMPLETED_POINTS, 3]`, with
    /// [`InputFeatures::completed_extents`](crate::model::InputFeatures::completed_extents).
    pub completed_points: Option<Tensor<3>>,
    /// With [`InputFeatures::footprint_frames`](crate::model::InputFeatures::footprint_frames): per real object, the matrix `R_z(ψ)` that turns
    /// its centred cloud's rows into its footprint frame (`q = R_z(−ψ) p`, i.e. `qᵀ = pᵀ R_z(ψ)`),
    /// `[R, 3, 3]`.
    pub footprint_turns: Option<Tensor<3>>,
    /// With [`InputFeatures::footprint_frames`](crate::model::InputFeatures::footprint_frames): `(cos ψ, sin ψ)` per slot, `(1, 0)` for padding,
    /// `[S, N, 2]`.
    pub footprint_cos_sin: Option<Tensor<3>>,
    /// With [`InputFeatures::labels`](crate::model::InputFeatures::labels): each slot's label one-hot over the labels and "unknown"
    /// ([`PreparedScene::label_slots`]; zeros for padding), `[S, N, L + 1]`.
    pub label_one_hot: Option<Tensor<3>>,
    /// Number of scenes S.
    pub scenes: usize,
    /// Padded object count N.
    pub objects: usize,
}

impl SceneBatch {
    /// Batches scenes with their moved masks (`moved[s].len()` must equal scene `s`'s objects).
    pub fn new(scenes: &[&PreparedScene], moved: &[&[bool]], config: &ModelConfig, device: &Device) -> Result<SceneBatch, ModelError> {
        if scenes.is_empty() || scenes.len() != moved.len() {
            return Err(ModelError::InvalidInput("batch needs one moved mask per scene and at least one scene".into()));
        }
        let s_count = scenes.len();
        let n_max = scenes.iter().map(|s| s.num_objects()).max().unwrap_or(1);
        let (p, m, k) = (config.points_per_object, config.env_patches, config.patch_size);
        let mut points = Vec::new();
        let mut whole = Vec::new();
        let mut slot = Vec::with_capacity(s_count * n_max);
        let mut moved_f = Vec::with_capacity(s_count * n_max);
        let mut pad = Vec::with_capacity(s_count * n_max);
        let mut offsets = Vec::with_capacity(s_count * m * k * 3);
        let mut centres = Vec::with_capacity(s_count * m * 3);
        let mut tops = vec![0.0f32; s_count * MAX_SUPPORTS];
        let mut valid = vec![0.0f32; s_count * MAX_SUPPORTS];
        let mut half = Vec::with_capacity(s_count * 3);
        let mut walls = Vec::with_capacity(s_count * WALL_SLOTS.len());
        let mut wall_valid = Vec::with_capacity(s_count * WALL_SLOTS.len());
        let mut turns = Vec::new();
        let mut cos_sin = Vec::new();
        let label_width = config.inputs.labels.len() + 1;
        let labelled = !config.inputs.labels.is_empty();
        let mut one_hot = vec![0.0f32; if labelled { s_count * n_max * label_width } else { 0 }];
        let total: usize = scenes.iter().map(|s| s.num_objects()).sum();
        let mut row = 0i64;
        for (scene, mv) in scenes.iter().zip(moved) {
            let n = scene.num_objects();
            if mv.len() != n {
                return Err(ModelError::InvalidInput(format!("moved mask has {} entries for {} objects", mv.len(), n)));
            }
            if scene.object_points.len() != n * p * 3 || scene.env_offsets.len() != m * k * 3 || scene.env_centres.len() != m * 3 {
                return Err(ModelError::InvalidInput("prepared scene does not match the model's input sizes".into()));
            }
            points.extend_from_slice(&scene.object_points);
            if config.inputs.completed_extents {
                if scene.completed_points.len() != n * COMPLETED_POINTS * 3 {
                    return Err(ModelError::InvalidInput("prepared scene lacks the completed shapes the model reads".into()));
                }
                whole.extend_from_slice(&scene.completed_points);
            }
            offsets.extend_from_slice(&scene.env_offsets);
            centres.extend_from_slice(&scene.env_centres);
            let si = half.len() / 3;
            for (b, &top) in scene.support_tops.iter().take(MAX_SUPPORTS).enumerate() {
                tops[si * MAX_SUPPORTS + b] = top - scene.normalizer.center[2];
                valid[si * MAX_SUPPORTS + b] = 1.0;
            }
            half.extend_from_slice(&scene.normalizer.half_extent);
            for (side, face) in WALL_SLOTS.iter().zip(scene.wall_faces) {
                let axis = if *side == WallSide::Back { 0 } else { 1 };
                walls.push(face.map_or(0.0, |v| v - scene.normalizer.center[axis]));
                wall_valid.push(if face.is_some() { 1.0f32 } else { 0.0 });
            }
            if config.inputs.footprint_frames && scene.footprint_yaws.len() != n {
                return Err(ModelError::InvalidInput("prepared scene lacks the footprint frames the model reads".into()));
            }
            if labelled && (scene.label_slots.len() != n || scene.label_slots.iter().any(|&l| l >= label_width)) {
                return Err(ModelError::InvalidInput("prepared scene's label slots do not match the model's labels".into()));
            }
            for i in 0..n_max {
                if labelled && i < n {
                    one_hot[(si * n_max + i) * label_width + scene.label_slots[i]] = 1.0;
                }
                if config.inputs.footprint_frames {
                    let (s, c) = scene.footprint_yaws.get(i).copied().unwrap_or(0.0).sin_cos();
                    cos_sin.extend_from_slice(&[c, s]);
                    if i < n {
                        turns.extend_from_slice(&[c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0]);
                    }
                }
                if i < n {
                    slot.push(row);
                    row += 1;
                    moved_f.push(if mv[i] { 1.0f32 } else { 0.0 });
                    pad.push(0.0f32);
                } else {
                    slot.push(total as i64);
                    moved_f.push(0.0);
                    pad.push(PAD_BIAS);
                }
            }
        }
        let padded = pad.iter().any(|&b| b != 0.0);
        let slot_valid: Vec<f32> = pad.iter().map(|&b| if b == 0.0 { 1.0 } else { 0.0 }).collect();
        Ok(SceneBatch {
            object_points: Tensor::from_data(TensorData::new(points, [total, p, 3]), device),
            slot_index: Tensor::from_data(TensorData::new(slot, [s_count * n_max]), device),
            moved: Tensor::from_data(TensorData::new(moved_f, [s_count, n_max, 1]), device),
            pad_bias: padded.then(|| Tensor::from_data(TensorData::new(pad, [s_count, n_max]), device)),
            env_offsets: Tensor::from_data(TensorData::new(offsets, [s_count, m, k, 3]), device),
            env_centres: Tensor::from_data(TensorData::new(centres, [s_count, m, 3]), device),
            support_tops: Tensor::from_data(TensorData::new(tops, [s_count, MAX_SUPPORTS]), device),
            support_valid: Tensor::from_data(TensorData::new(valid, [s_count, MAX_SUPPORTS]), device),
            wall_faces: Tensor::from_data(TensorData::new(walls, [s_count, WALL_SLOTS.len()]), device),
            wall_valid: Tensor::from_data(TensorData::new(wall_valid, [s_count, WALL_SLOTS.len()]), device),
            half_extent: Tensor::from_data(TensorData::new(half, [s_count, 3]), device),
            slot_valid: Tensor::from_data(TensorData::new(slot_valid, [s_count, n_max]), device),
            completed_points: config.inputs.completed_extents.then(|| Tensor::from_data(TensorData::new(whole, [total, COMPLETED_POINTS, 3]), device)),
            footprint_turns: config.inputs.footprint_frames.then(|| Tensor::from_data(TensorData::new(turns, [total, 3, 3]), device)),
            footprint_cos_sin: config.inputs.footprint_frames.then(|| Tensor::from_data(TensorData::new(cos_sin, [s_count, n_max, 2]), device)),
            label_one_hot: labelled.then(|| Tensor::from_data(TensorData::new(one_hot, [s_count, n_max, label_width]), device)),
            scenes: s_count,
            objects: n_max,
        })
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A small synthetic scene: a two-board shelf and `n` box-like clouds.
    pub(crate) fn synthetic_clouds(n: usize, seed: u64) -> (Vec<Point>, Vec<Vec<Point>>) {
        use rand::Rng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut env = Vec::new();
        for z in [0.0f32, 0.4] {
            for _ in 0..300 {
                env.push(Point::new(rng.random_range(0.0..0.4), rng.random_range(-0.5..0.5), z));
            }
        }
        let objects = (0..n)
            .map(|k| {
                let base = Point::new(0.2, -0.3 + 0.2 * k as f32, 0.05);
                let h = 0.05 + 0.03 * k as f32;
                (0..120)
                    .map(|_| base + nalgebra::Vector3::new(rng.random_range(-0.03..0.03), rng.random_range(-0.03..0.03), rng.random_range(-h..h)))
                    .collect()
            })
            .collect();
        (env, objects)
    }

    #[test]
    fn wall_faces_are_the_detected_inner_faces_in_slot_order() {
        let faces = wall_faces(&crate::perception::env::tests::synthetic_shelf());
        for (face, want) in faces.iter().zip([0.80, 0.40, -0.40]) {
            let face = face.expect("the synthetic shelf has all three walls");
            assert!((face - want).abs() < 0.011, "face {face}, want {want}");
        }
        let (open, _) = synthetic_clouds(1, 0);
        assert_eq!(wall_faces(&open), [None; 3], "two bare boards have no walls");
        // Only a model that reads the walls prepares them.
        let (env, objs) = (crate::perception::env::tests::synthetic_shelf(), synthetic_clouds(1, 0).1);
        let refs: Vec<&[Point]> = objs.iter().map(|o| o.as_slice()).collect();
        let cfg = ModelConfig::tiny();
        assert_eq!(PreparedScene::new(&env, &refs, &cfg, 0).unwrap().wall_faces, [None; 3]);
        let walls = PreparedScene::new(&env, &refs, &cfg.with_inputs(|i| i.wall_features = true), 0).unwrap();
        assert_eq!(walls.wall_faces, faces);
    }

    #[test]
    fn known_board_tops_replace_the_detected_ones() {
        let (env, objs) = synthetic_clouds(2, 3);
        let refs: Vec<&[Point]> = objs.iter().map(|o| o.as_slice()).collect();
        let cfg = ModelConfig::tiny();
        let detected = PreparedScene::new(&env, &refs, &cfg, 3).unwrap();
        assert_eq!(detected.support_tops.len(), 2, "the synthetic shelf's two boards are found");
        let known = PreparedScene::with_perception(&env, &refs, &cfg, 3, &[0.8, f32::NAN, 0.1, 0.45], &[]).unwrap();
        assert_eq!(known.support_tops, vec![0.1, 0.45, 0.8], "finite, ascending");
        assert_eq!(PreparedScene { support_tops: detected.support_tops.clone(), ..known }, detected, "only the tops differ");
        assert_eq!(PreparedScene::with_perception(&env, &refs, &cfg, 3, &[], &[]).unwrap(), detected, "no known tops: detected");
        let plain = cfg.clone().with_inputs(|i| i.support_features = false);
        assert!(PreparedScene::with_perception(&env, &refs, &plain, 3, &[0.2], &[]).unwrap().support_tops.is_empty(), "unused without the feature");
    }

    #[test]
    fn completed_shapes_are_resampled_to_a_fixed_count_or_fall_back_to_the_seen_cloud() {
        let (env, objs) = synthetic_clouds(2, 4);
        let refs: Vec<&[Point]> = objs.iter().map(|o| o.as_slice()).collect();
        let cfg = ModelConfig::tiny().with_inputs(|i| i.completed_extents = true);
        // Object 0: a 5-point shape (cycled up to COMPLETED_POINTS); object 1: none given.
        let small: Vec<Point> = (0..5).map(|i| Point::new(0.01 * i as f32, 0.0, -0.02)).collect();
        let s = PreparedScene::with_perception(&env, &refs, &cfg, 4, &[], &[small.as_slice(), &[]]).unwrap();
        let per = COMPLETED_POINTS * 3;
        assert_eq!(s.completed_points.len(), 2 * per);
        let first: Vec<[f32; 3]> = s.completed_points[..per].chunks(3).map(|q| [q[0], q[1], q[2]]).collect();
        for p in &small {
            assert!(first.contains(&[p.x * LOCAL_SCALE, p.y * LOCAL_SCALE, p.z * LOCAL_SCALE]), "every given point is used");
        }
        assert!(first.iter().all(|q| small.iter().any(|p| [p.x * LOCAL_SCALE, p.y * LOCAL_SCALE, p.z * LOCAL_SCALE] == *q)), "and only those");
        // The fallback draws from the seen cloud, centred and scaled like object_points.
        let c = objs[1].iter().fold(nalgebra::Vector3::zeros(), |a, p| a + p.coords) / objs[1].len() as f32;
        for q in s.completed_points[per..].chunks(3) {
            assert!(objs[1].iter().any(|p| ((p.coords - c) * LOCAL_SCALE - nalgebra::Vector3::new(q[0], q[1], q[2])).norm() < 1e-4), "{q:?} is a seen point");
        }
        // Without the option nothing is stored, and a batch refuses a scene that lacks shapes.
        let plain = PreparedScene::with_perception(&env, &refs, &ModelConfig::tiny(), 4, &[], &[small.as_slice(), &[]]).unwrap();
        assert!(plain.completed_points.is_empty());
        let device = Device::flex();
        assert!(SceneBatch::new(&[&plain], &[&[true, true]], &cfg, &device).is_err());
        assert!(SceneBatch::new(&[&s], &[&[true, true]], &cfg, &device).unwrap().completed_points.is_some());
    }

    #[test]
    fn prepared_scene_has_fixed_sizes_and_centred_clouds() {
        let cfg = ModelConfig::tiny();
        let (env, objs) = synthetic_clouds(3, 1);
        let refs: Vec<&[Point]> = objs.iter().map(|o| o.as_slice()).collect();
        let s = PreparedScene::new(&env, &refs, &cfg, 7).unwrap();
        assert_eq!(s.object_points.len(), 3 * cfg.points_per_object * 3);
        assert_eq!(s.env_centres.len(), cfg.env_patches * 3);
        assert_eq!(s.env_offsets.len(), cfg.env_patches * cfg.patch_size * 3);
        assert!(s.env_centres.iter().all(|v| v.abs() <= 1.0 + 1e-5));
        assert_eq!(s, PreparedScene::new(&env, &refs, &cfg, 7).unwrap());
        assert!(PreparedScene::new(&env, &[], &cfg, 7).is_err());
        assert!(PreparedScene::new(&[], &refs, &cfg, 7).is_err());
        let empty: &[Point] = &[];
        assert!(PreparedScene::new(&env, &[empty], &cfg, 7).is_err());
    }
}
