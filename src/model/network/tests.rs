//! Unit tests of `network`.

use super::*;
use crate::geometry::Point;
use crate::model::scene::tests::synthetic_clouds;
use crate::model::PreparedScene;

fn scene(n: usize, seed: u64, cfg: &ModelConfig) -> PreparedScene {
    let (env, objs) = synthetic_clouds(n, seed);
    let refs: Vec<&[Point]> = objs.iter().map(|o| o.as_slice()).collect();
    PreparedScene::new(&env, &refs, cfg, seed).unwrap()
}

#[test]
fn label_conditioning_reads_each_objects_label_and_starts_silent() {
    let cfg = ModelConfig::tiny().with_inputs(|i| i.labels = vec!["banana".into(), "mug".into()]);
    let device = Device::flex();
    let base = scene(2, 1, &cfg);
    assert_eq!(base.label_slots, vec![2, 2], "unnamed objects read unknown");
    assert!(matches!(base.clone().with_labels(&["banana"], &cfg), Err(crate::model::ModelError::InvalidInput(_))));
    let banana = base.clone().with_labels(&["banana", "screwdriver"], &cfg).unwrap();
    let mug = base.with_labels(&["mug", "screwdriver"], &cfg).unwrap();
    assert_eq!(banana.label_slots, vec![0, 2], "a label the model does not know reads unknown");
    let batch = |sc: &PreparedScene| SceneBatch::new(&[sc], &[&[true, true]], &cfg, &device).unwrap();
    let one_hot: Vec<f32> = batch(&banana).label_one_hot.expect("a labelled model's batch has one-hots").into_data().iter::<f32>().collect();
    assert_eq!(one_hot, vec![1.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
    assert!(SceneBatch::new(&[&banana], &[&[true, true]], &ModelConfig::tiny(), &device).unwrap().label_one_hot.is_none());
    let x = Tensor::<3>::from_data(TensorData::new((0..18).map(|i| (i as f32 * 0.3).sin()).collect::<Vec<f32>>(), [1, 2, 9]), &device);
    let tau = Tensor::<1>::from_floats([0.5], &device);
    let out = |m: &PoseModel, sc: &PreparedScene| -> Vec<f32> { m.denoise(&m.encode(&batch(sc)), x.clone(), tau.clone()).into_data().iter::<f32>().collect() };
    let model = PoseModel::seeded(&cfg, &device, 3);
    assert_ne!(out(&model, &banana), out(&model, &mug), "the label changes the prediction");
    assert_eq!(PoseModel::added_branches(&cfg, &ModelConfig::tiny()), vec!["label_mlp"]);
    let silent = model.with_silent_branches(&["label_mlp"]);
    assert_eq!(out(&silent, &banana), out(&silent, &mug), "a silenced label branch adds nothing");
}

#[test]
fn padding_does_not_change_real_outputs() {
    for pair_features in [false, true] {
        padding_leaves_real_outputs(ModelConfig::tiny().with_inputs(|i| i.pair_features = pair_features));
    }
}

fn padding_leaves_real_outputs(cfg: ModelConfig) {
    let device = Device::flex();
    device.seed(1);
    let model = PoseModel::new(&cfg, &device);
    let (a, b) = (scene(2, 1, &cfg), scene(4, 2, &cfg));
    let mv_a = [true, false];
    let mv_b = [true, true, false, true];
    let alone = SceneBatch::new(&[&a], &[&mv_a], &cfg, &device).unwrap();
    let both = SceneBatch::new(&[&a, &b], &[&mv_a, &mv_b], &cfg, &device).unwrap();
    assert!(alone.pad_bias.is_none() && both.pad_bias.is_some());
    let x: Vec<f32> = (0..2 * 4 * 9).map(|i| (i as f32 * 0.1).cos()).collect();
    let x_both = Tensor::<3>::from_data(TensorData::new(x.clone(), [2, 4, 9]), &device);
    let x_alone = x_both.clone().slice([0..1, 0..2, 0..9]);
    let tau = Tensor::<1>::from_floats([0.4, 0.4], &device);
    let out_both: Vec<f32> = model.denoise(&model.encode(&both), x_both, tau.clone()).into_data().iter::<f32>().collect();
    let out_alone: Vec<f32> = model.denoise(&model.encode(&alone), x_alone, tau.slice([0..1])).into_data().iter::<f32>().collect();
    for i in 0..18 {
        assert!((out_both[i] - out_alone[i]).abs() < 1e-4, "pairs {}: slot {i}: {} vs {}", cfg.inputs.pair_features, out_both[i], out_alone[i]);
    }
}

/// A box-shaped cloud (0.2 × 0.08 × 0.1 m, long side along its x) turned by `yaw` about z.
fn box_cloud(yaw: f32, seed: u64) -> Vec<Point> {
    use rand::Rng;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let turn = nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::z_axis(), yaw);
    let centre = Point::new(0.2, 0.1, 0.06);
    (0..200).map(|_| centre + turn * nalgebra::Vector3::new(rng.random_range(-0.1..0.1), rng.random_range(-0.04..0.04), rng.random_range(-0.05..0.05))).collect()
}

#[test]
fn footprint_frames_make_predictions_independent_of_the_observed_yaw() {
    // The same box observed at yaw 10° and at 35° (its cloud turned by α = 25° about its
    // centroid). The pose that sends the turned cloud where pose `x` sends the first one is
    // `R·R_z(−α)`, i.e. `to_footprint_frame(x, −α)`; noise transforms the same way. With
    // footprint frames the network's predictions for the two observations agree under that
    // map; without, they do not.
    let alpha = 25.0f32.to_radians();
    for (frames, completed_extents) in [(true, false), (true, true), (false, false)] {
        let cfg = ModelConfig::tiny().with_inputs(|i| { i.footprint_frames = frames; i.pair_features = true; i.completed_extents = completed_extents; });
        let device = Device::flex();
        device.seed(3);
        let model = PoseModel::new(&cfg, &device);
        let (env, others) = synthetic_clouds(2, 7);
        let a = box_cloud(10f32.to_radians(), 1);
        let centroid = a.iter().fold(nalgebra::Vector3::zeros(), |acc, p| acc + p.coords) / a.len() as f32;
        let turn = nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::z_axis(), alpha);
        let turned: Vec<Point> = a.iter().map(|p| Point::from(centroid + turn * (p.coords - centroid))).collect();
        let run = |cloud: &[Point], x: Tensor<3>| -> Tensor<3> {
            let scene = PreparedScene::new(&env, &[cloud, &others[1]], &cfg, 1).unwrap();
            let batch = SceneBatch::new(&[&scene], &[&[true, false]], &cfg, &device).unwrap();
            model.denoise(&model.encode(&batch), x, Tensor::from_floats([0.3], &device))
        };
        let x = Tensor::<3>::from_data(TensorData::new((0..18).map(|i| (i as f32 * 0.7).sin()).collect::<Vec<f32>>(), [1, 2, 9]), &device);
        let back = Tensor::<3>::from_data(TensorData::new(vec![alpha.cos(), -alpha.sin(), 1.0, 0.0], [1, 2, 2]), &device);
        let expected: Vec<f32> = to_footprint_frame(run(&a, x.clone()), back.clone()).into_data().iter::<f32>().collect();
        let got: Vec<f32> = run(&turned, to_footprint_frame(x, back)).into_data().iter::<f32>().collect();
        let gap = expected.iter().zip(&got).map(|(e, g)| (e - g).abs()).fold(0.0f32, f32::max);
        if frames {
            assert!(gap < 1e-4, "with footprint frames the predictions agree: gap {gap}");
        } else {
            assert!(gap > 1e-2, "without them the network sees a different cloud: gap {gap}");
        }
    }
}

#[test]
fn footprint_frame_maps_are_inverse_and_turn_the_rotation() {
    let device = Device::flex();
    let psi = 0.6f32;
    let cs = Tensor::<3>::from_data(TensorData::new(vec![psi.cos(), psi.sin()], [1, 1, 2]), &device);
    let rot = nalgebra::Rotation3::from_euler_angles(0.3f32, -0.2, 1.1);
    let pose = crate::geometry::Pose9::from_rt(&rot, &nalgebra::Vector3::new(0.1, 0.2, 0.3));
    let x = Tensor::<3>::from_data(TensorData::new(pose.0.to_vec(), [1, 1, 9]), &device);
    let framed: Vec<f32> = to_footprint_frame(x.clone(), cs.clone()).into_data().iter::<f32>().collect();
    let want = crate::geometry::Pose9::from_rt(&(rot * nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::z_axis(), psi)), &nalgebra::Vector3::new(0.1, 0.2, 0.3));
    for (g, w) in framed.iter().zip(want.0) {
        assert!((g - w).abs() < 1e-6, "R' = R·R_z(ψ): {framed:?} vs {:?}", want.0);
    }
    let round: Vec<f32> = from_footprint_frame(to_footprint_frame(x, cs.clone()), cs).into_data().iter::<f32>().collect();
    for (g, w) in round.iter().zip(pose.0) {
        assert!((g - w).abs() < 1e-6);
    }
}

#[test]
fn object_order_is_equivariant() {
    for pair_features in [false, true] {
        permuting_objects_permutes_outputs(ModelConfig::tiny().with_inputs(|i| i.pair_features = pair_features));
    }
}

/// No positional encoding: permuting objects permutes the outputs.
fn permuting_objects_permutes_outputs(cfg: ModelConfig) {
    let device = Device::flex();
    device.seed(2);
    let model = PoseModel::new(&cfg, &device);
    let (env, objs) = synthetic_clouds(3, 5);
    let fwd: Vec<&[Point]> = objs.iter().map(|o| o.as_slice()).collect();
    let rev: Vec<&[Point]> = objs.iter().rev().map(|o| o.as_slice()).collect();
    let sf = PreparedScene::new(&env, &fwd, &cfg, 1).unwrap();
    let sr = PreparedScene::new(&env, &rev, &cfg, 1).unwrap();
    let x: Vec<f32> = (0..27).map(|i| (i as f32 * 0.3).sin()).collect();
    let xr: Vec<f32> = (0..3).rev().flat_map(|n| x[n * 9..n * 9 + 9].to_vec()).collect();
    let run = |s: &PreparedScene, x: Vec<f32>| -> Vec<f32> {
        let batch = SceneBatch::new(&[s], &[&[true, true, true]], &cfg, &device).unwrap();
        let xt = Tensor::<3>::from_data(TensorData::new(x, [1, 3, 9]), &device);
        model.denoise(&model.encode(&batch), xt, Tensor::from_floats([0.5], &device)).into_data().iter::<f32>().collect()
    };
    let (of, or) = (run(&sf, x), run(&sr, xr));
    for n in 0..3 {
        for c in 0..9 {
            assert!((of[n * 9 + c] - or[(2 - n) * 9 + c]).abs() < 1e-4);
        }
    }
}

#[test]
fn support_features_match_the_lowest_point_over_each_board() {
    support_features_match_the_lowest_point(ModelConfig::tiny());
}

#[test]
fn support_features_read_the_completed_shape_when_configured() {
    support_features_match_the_lowest_point(ModelConfig::tiny().with_inputs(|i| i.completed_extents = true));
}

/// The board-gap features are the gaps of the lowest point of the cloud they read: the seen
/// one, or with `completed_extents` a completed shape that reaches 4 cm below and 6 cm
/// behind it.
fn support_features_match_the_lowest_point(cfg: ModelConfig) {
    use crate::geometry::Pose9;
    use nalgebra::{Rotation3, Vector3};
    let device = Device::flex();
    let (env, objs) = synthetic_clouds(2, 3);
    let refs: Vec<&[Point]> = objs.iter().map(|o| o.as_slice()).collect();
    let whole: Vec<Vec<Point>> = objs
        .iter()
        .map(|o| {
            let c = Point::from(o.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / o.len() as f32);
            let mut w: Vec<Point> = o.iter().map(|p| Point::from(p - c)).collect();
            w.push(Point::new(0.06, 0.0, -0.12));
            w
        })
        .collect();
    let whole_refs: Vec<&[Point]> = whole.iter().map(|o| o.as_slice()).collect();
    let sc = PreparedScene::with_perception(&env, &refs, &cfg, 3, &[], &whole_refs).unwrap();
    let (points, p) = if cfg.inputs.completed_extents {
        assert_eq!(sc.completed_points.len(), 2 * crate::model::scene::COMPLETED_POINTS * 3);
        let low = |k: usize| sc.completed_points[k * crate::model::scene::COMPLETED_POINTS * 3..(k + 1) * crate::model::scene::COMPLETED_POINTS * 3].chunks(3).map(|q| q[2]).fold(f32::INFINITY, f32::min);
        assert!((0..2).all(|k| (low(k) + 1.2).abs() < 1e-5), "the completed shape's extra point is kept (decimetres)");
        (&sc.completed_points, crate::model::scene::COMPLETED_POINTS)
    } else {
        assert!(sc.completed_points.is_empty());
        (&sc.object_points, cfg.points_per_object)
    };
    assert!(!sc.support_tops.is_empty(), "the synthetic shelf has boards");
    let batch = SceneBatch::new(&[&sc], &[&[true, true]], &cfg, &device).unwrap();
    let enc = PoseModel::seeded(&cfg, &device, 1).encode(&batch);
    // Two candidates: upright near the first board, and tipped over (90° about x) higher up.
    let poses = [
        [Pose9::from_rt(&Rotation3::identity(), &Vector3::new(0.2, -0.2, 0.06)), Pose9::from_rt(&Rotation3::from_euler_angles(0.3, 0.0, 1.0), &Vector3::new(0.2, 0.1, 0.1))],
        [Pose9::from_rt(&Rotation3::from_euler_angles(std::f32::consts::FRAC_PI_2, 0.0, 0.0), &Vector3::new(0.2, 0.0, 0.43)), Pose9::from_rt(&Rotation3::identity(), &Vector3::new(0.1, 0.3, 0.2))],
    ];
    let x: Vec<f32> = poses.iter().flatten().flat_map(|p| sc.normalizer.to_normalized(p)).collect();
    let x_t = Tensor::<3>::from_data(TensorData::new(x, [2, 2, 9]), &device);
    let f: Vec<f32> = support_features(&enc.support, x_t).into_data().iter::<f32>().collect();
    let width = 3 * crate::model::scene::MAX_SUPPORTS;
    for (g, cand) in poses.iter().enumerate() {
        for (n, pose) in cand.iter().enumerate() {
            let rot = pose.rotation();
            let pts = &points[n * p * 3..(n + 1) * p * 3];
            let low = pts.chunks(3).map(|q| (rot * Vector3::new(q[0], q[1], q[2])).z).fold(f32::INFINITY, f32::min) / crate::model::scene::LOCAL_SCALE;
            let row = &f[(g * 2 + n) * width..(g * 2 + n + 1) * width];
            for (b, top) in sc.support_tops.iter().enumerate() {
                let gap = pose.translation().z + low - top;
                let want = (gap / SUPPORT_GAP_SCALES_M[0]).tanh();
                assert!((row[b] - want).abs() < 1e-3, "candidate {g} object {n} board {b}: {} vs {want} (gap {gap})", row[b]);
                assert_eq!(row[2 * crate::model::scene::MAX_SUPPORTS + b], 1.0);
            }
            for b in sc.support_tops.len()..crate::model::scene::MAX_SUPPORTS {
                assert_eq!((row[b], row[2 * crate::model::scene::MAX_SUPPORTS + b]), (0.0, 0.0), "padded board slots are zero");
            }
        }
    }
}

#[test]
fn pair_features_are_the_gaps_between_turned_boxes() {
    use crate::geometry::Pose9;
    use nalgebra::{Rotation3, Vector3};
    let cfg = ModelConfig::tiny();
    let device = Device::flex();
    let three = scene(3, 5, &cfg);
    let two = scene(2, 6, &cfg);
    let batch = SceneBatch::new(&[&three, &two], &[&[true, true, true], &[true, true]], &cfg, &device).unwrap();
    let enc = PoseModel::seeded(&cfg, &device, 1).encode(&batch);
    // Scene 0: objects 0 and 1 overlap, object 2 is turned and far away; scene 1: side by side.
    let poses = [
        [
            Pose9::from_rt(&Rotation3::identity(), &Vector3::new(0.2, 0.0, 0.1)),
            Pose9::from_rt(&Rotation3::identity(), &Vector3::new(0.21, 0.01, 0.1)),
            Pose9::from_rt(&Rotation3::from_euler_angles(0.4, 0.2, 1.1), &Vector3::new(0.2, 0.4, 0.3)),
        ],
        [
            Pose9::from_rt(&Rotation3::identity(), &Vector3::new(0.2, -0.2, 0.1)),
            Pose9::from_rt(&Rotation3::from_euler_angles(0.0, 0.0, 0.7), &Vector3::new(0.2, 0.2, 0.1)),
            Pose9::from_rt(&Rotation3::identity(), &Vector3::zeros()), // padding slot
        ],
    ];
    let scenes = [&three, &two];
    let mut x = Vec::new();
    for (k, cand) in poses.iter().enumerate() {
        for pose in cand {
            x.extend(scenes[k].normalizer.to_normalized(pose));
        }
    }
    let x_t = Tensor::<3>::from_data(TensorData::new(x, [2, 3, 9]), &device);
    let (f, mask) = pair_features(&enc.support, x_t);
    let (f, mask): (Vec<f32>, Vec<f32>) = (f.into_data().iter::<f32>().collect(), mask.into_data().iter::<f32>().collect());
    let p = cfg.points_per_object;
    let boxed = |k: usize, n: usize| -> (Vector3<f32>, Vector3<f32>) {
        let pose = poses[k][n];
        let pts = &scenes[k].object_points[n * p * 3..(n * p + p.min(PAIR_BOX_POINTS)) * 3];
        let turned: Vec<Vector3<f32>> = pts.chunks(3).map(|q| pose.rotation() * Vector3::new(q[0], q[1], q[2]) / crate::model::scene::LOCAL_SCALE).collect();
        let hi = turned.iter().fold(Vector3::repeat(f32::MIN), |a, v| a.sup(v));
        let lo = turned.iter().fold(Vector3::repeat(f32::MAX), |a, v| a.inf(v));
        (pose.translation() + (hi + lo) * 0.5, (hi - lo) * 0.5)
    };
    let mut overlaps = Vec::new();
    for k in 0..2 {
        let real = scenes[k].num_objects();
        for i in 0..3 {
            for j in 0..3 {
                let row = (k * 3 + i) * 3 + j;
                let want_mask = if i < real && j < real && i != j { 1.0 } else { 0.0 };
                assert_eq!(mask[row], want_mask, "scene {k} pair ({i}, {j})");
                if want_mask == 0.0 {
                    continue;
                }
                let ((oi, ei), (oj, ej)) = (boxed(k, i), boxed(k, j));
                let feats = &f[row * PAIR_FEATURES..(row + 1) * PAIR_FEATURES];
                for a in 0..3 {
                    let gap = (oj[a] - oi[a]).abs() - ei[a] - ej[a];
                    let want = (gap / PAIR_GAP_SCALES_M[0]).tanh();
                    assert!((feats[a] - want).abs() < 1e-3, "scene {k} pair ({i}, {j}) axis {a}: {} vs {want}", feats[a]);
                    let offset = ((oj[a] - oi[a]) / PAIR_OFFSET_SCALE_M).tanh();
                    assert!((feats[6 + a] - offset).abs() < 1e-3);
                }
                overlaps.push((k, i, j, feats[..3].iter().all(|&q| q < 0.0)));
            }
        }
    }
    let overlapping: Vec<(usize, usize, usize)> = overlaps.iter().filter(|o| o.3).map(|o| (o.0, o.1, o.2)).collect();
    assert_eq!(overlapping, vec![(0, 0, 1), (0, 1, 0)], "only the two nested boxes overlap");
}

/// Each object's wall gaps are those of its turned box to the walls' inner faces, signed
/// positive inside; a missing wall reads zero with a zero flag.
#[test]
fn wall_features_are_the_gaps_of_turned_boxes_to_the_walls() {
    use crate::geometry::Pose9;
    use nalgebra::{Rotation3, Vector3};
    let cfg = ModelConfig::tiny().with_inputs(|i| i.wall_features = true);
    let device = Device::flex();
    let base = scene(2, 5, &cfg);
    let (cx, cy) = (base.normalizer.center[0], base.normalizer.center[1]);
    // Back wall 2 cm behind the first object's box, left wall cutting into the second's, no right wall.
    let sc = PreparedScene { wall_faces: [Some(cx + 0.3), Some(cy + 0.25), None], ..base };
    let batch = SceneBatch::new(&[&sc], &[&[true, true]], &cfg, &device).unwrap();
    let enc = PoseModel::seeded(&cfg, &device, 1).encode(&batch);
    let poses = [
        Pose9::from_rt(&Rotation3::identity(), &Vector3::new(0.2, -0.1, 0.1)),
        Pose9::from_rt(&Rotation3::from_euler_angles(0.3, 0.1, 0.8), &Vector3::new(0.1, 0.22, 0.1)),
    ];
    let x: Vec<f32> = poses.iter().flat_map(|pose| sc.normalizer.to_normalized(pose)).collect();
    let x_t = Tensor::<3>::from_data(TensorData::new(x, [1, 2, 9]), &device);
    let f: Vec<f32> = wall_features(&enc.support, x_t).into_data().iter::<f32>().collect();
    assert_eq!(f.len(), 2 * WALL_FEATURES);
    let p = cfg.points_per_object;
    for (n, pose) in poses.iter().enumerate() {
        let pts = &sc.object_points[n * p * 3..(n * p + p.min(PAIR_BOX_POINTS)) * 3];
        let turned: Vec<Vector3<f32>> = pts.chunks(3).map(|q| pose.rotation() * Vector3::new(q[0], q[1], q[2]) / crate::model::scene::LOCAL_SCALE).collect();
        let hi = turned.iter().fold(Vector3::repeat(f32::MIN), |a, v| a.sup(v)) + pose.translation();
        let gaps = [cx + 0.3 - hi.x, cy + 0.25 - hi.y];
        let row = &f[n * WALL_FEATURES..(n + 1) * WALL_FEATURES];
        for (w, gap) in gaps.iter().enumerate() {
            let want = [(gap / SUPPORT_GAP_SCALES_M[0]).tanh(), (gap / SUPPORT_GAP_SCALES_M[1]).tanh()];
            assert!((row[w] - want[0]).abs() < 1e-3 && (row[3 + w] - want[1]).abs() < 1e-3, "object {n} wall {w}: {row:?}, gap {gap}");
            assert_eq!(row[6 + w], 1.0);
        }
        assert_eq!((row[2], row[5], row[8]), (0.0, 0.0, 0.0), "no right wall: {row:?}");
    }
    assert!(f[1] < 0.0 || f[WALL_FEATURES + 1] < 0.0, "a box reaching through the left wall has a negative gap: {f:?}");
}

#[test]
fn seeded_init_is_reproducible_and_seed_dependent() {
    let cfg = ModelConfig::tiny();
    let device = Device::flex();
    let sc = scene(2, 1, &cfg);
    let run = |m: &PoseModel| -> Vec<f32> {
        let batch = SceneBatch::new(&[&sc], &[&[true, true]], &cfg, &device).unwrap();
        let x = Tensor::<3>::zeros([1, 2, 9], &device);
        m.denoise(&m.encode(&batch), x, Tensor::from_floats([0.5], &device)).into_data().iter::<f32>().collect()
    };
    device.seed(1);
    let a = run(&PoseModel::seeded(&cfg, &device, 7));
    device.seed(2);
    let b = run(&PoseModel::seeded(&cfg, &device, 7));
    let c = run(&PoseModel::seeded(&cfg, &device, 8));
    assert_eq!(a, b);
    assert_ne!(a, c);
}
