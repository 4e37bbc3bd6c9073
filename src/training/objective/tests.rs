//! Unit tests of `objective`.

use super::*;
use crate::dataset::ExampleObject;
use nalgebra::Rotation3;

/// A synthetic example: two boards, `n` objects, the first `n-1` moved to fixed targets.
pub(crate) fn synthetic_example(n: usize, seed: u64) -> Example {
    let (env, clouds) = crate::model::scene::tests::synthetic_clouds(n, seed);
    let objects = clouds
        .into_iter()
        .enumerate()
        .map(|(k, points)| {
            let moved = k + 1 < n || n == 1;
            let centroid = Point::from(points.iter().fold(nalgebra::Vector3::zeros(), |a, p| a + p.coords) / points.len() as f32);
            ExampleObject {
                label: format!("obj{k}"),
                points,
                target_rotation: if moved { Rotation3::from_euler_angles(0.0, 0.0, 0.5 * k as f32) } else { Rotation3::identity() },
                target_center: if moved { Point::new(0.1 + 0.05 * k as f32, 0.3 - 0.1 * k as f32, 0.45) } else { centroid },
                moved,
                completed: Vec::new(),
            }
        })
        .collect();
    Example { seed, env_points: env, board_tops: Vec::new(), objects }
}

#[test]
fn a_labelled_model_is_given_each_objects_label_or_now_and_then_unknown() {
    let cfg = ModelConfig::tiny().with_inputs(|i| i.labels = vec!["obj0".into(), "obj1".into(), "obj2".into()]);
    let examples: Vec<Example> = (0..100).map(|seed| synthetic_example(3, seed)).collect();
    let slots: Vec<usize> = prepare_examples(&examples, &cfg).unwrap().iter().flat_map(|t| t.scene.label_slots.clone()).collect();
    let unknown = slots.iter().filter(|&&l| l == 3).count() as f64 / slots.len() as f64;
    assert!((0.05..0.16).contains(&unknown), "{unknown} of the objects read unknown");
    assert!(slots.chunks(3).all(|c| c.iter().enumerate().all(|(k, &l)| l == k || l == 3)), "the others read their own label");
    let again: Vec<usize> = prepare_examples(&examples, &cfg).unwrap().iter().flat_map(|t| t.scene.label_slots.clone()).collect();
    assert_eq!(slots, again, "the draw is the example's");
    let plain = prepare_example(&examples[0], &ModelConfig::tiny()).unwrap();
    assert_eq!(plain.scene.label_slots, vec![0, 0, 0], "without labels every object reads the one unknown slot");
}

#[test]
fn noisy_batch_follows_the_forward_processes() {
    let cfg = ModelConfig::tiny();
    let ex = prepare_example(&synthetic_example(3, 2), &cfg).unwrap();
    let device = Device::flex();
    let sched = CosineSchedule::new(cfg.train_steps);
    for objective in [Objective::Ddpm, Objective::Flow] {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let nb = noisy_batch(&[&ex, &ex], objective, &sched, 3, &mut rng, &device);
        assert_eq!(nb.x_t.dims(), [6, 3, 9]);
        assert_eq!(nb.weight_sum, 12.0); // 2 moved objects x 6 copies
        let x: Vec<f32> = nb.x_t.into_data().iter::<f32>().collect();
        let y: Vec<f32> = nb.target.into_data().iter::<f32>().collect();
        let tau: Vec<f32> = nb.tau.into_data().iter::<f32>().collect();
        let clean: Vec<f32> = nb.x0.into_data().iter::<f32>().collect();
        let (signal, noise): (Vec<f32>, Vec<f32>) = (nb.signal.into_data().iter::<f32>().collect(), nb.noise.into_data().iter::<f32>().collect());
        for row in 0..6 {
            for n in 0..3 {
                assert_eq!(&clean[(row * 3 + n) * 9..(row * 3 + n + 1) * 9], &ex.target[n][..], "x0 is every object's clean pose");
            }
            // fixed object (index 2) keeps its clean pose
            for c in 0..9 {
                assert_eq!(x[(row * 3 + 2) * 9 + c], ex.target[2][c]);
            }
            // moved object: x_t = a x0 + b eps reconstructs from the target
            let (a, b) = match objective {
                Objective::Ddpm => {
                    let t = (tau[row] as f64 * cfg.train_steps as f64).round() as usize;
                    let ab = sched.alpha_bar(t);
                    (ab.sqrt() as f32, (1.0 - ab).sqrt() as f32)
                }
                Objective::Flow => (1.0 - tau[row], tau[row]),
            };
            assert!((signal[row] - a).abs() < 1e-6 && (noise[row] - b).abs() < 1e-6);
            for c in 0..9 {
                let i = row * 27 + c;
                let x0 = ex.target[0][c];
                let eps = match objective {
                    Objective::Ddpm => y[i],
                    Objective::Flow => y[i] + x0,
                };
                assert!((x[i] - (a * x0 + b * eps)).abs() < 1e-4);
            }
        }
    }
}

/// A one-element tensor's value.
fn scalar(t: Tensor<1>) -> f32 {
    t.into_scalar::<f32>()
}

#[test]
fn clean_estimate_inverts_the_forward_processes() {
    let cfg = ModelConfig::tiny();
    let ex = prepare_example(&synthetic_example(3, 2), &cfg).unwrap();
    let device = Device::flex();
    let sched = CosineSchedule::new(cfg.train_steps);
    for objective in [Objective::Ddpm, Objective::Flow] {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
        let nb = noisy_batch(&[&ex], objective, &sched, 4, &mut rng, &device);
        // The true noise (or velocity) gives back x0; fixed objects keep theirs whatever the prediction.
        let back: Vec<f32> = clean_estimate(&nb, nb.target.clone(), objective).into_data().iter::<f32>().collect();
        let x0: Vec<f32> = nb.x0.clone().into_data().iter::<f32>().collect();
        let signal: Vec<f32> = nb.signal.clone().into_data().iter::<f32>().collect();
        for (i, (b, x)) in back.iter().zip(&x0).enumerate() {
            let tol = if objective == Objective::Ddpm { 1e-4 / signal[i / 27].max(MIN_SIGNAL_SCALE) } else { 1e-5 };
            assert!((b - x).abs() < tol, "{objective:?} entry {i}: {b} vs {x}");
        }
        let junk = clean_estimate(&nb, nb.target.clone() + 3.0, objective).into_data().iter::<f32>().collect::<Vec<f32>>();
        for row in 0..4 {
            for c in 0..9 {
                let i = (row * 3 + 2) * 9 + c;
                assert_eq!(junk[i], x0[i], "the fixed object keeps its pose");
            }
        }
    }
}

#[test]
fn overlap_loss_is_zero_at_the_data_and_grows_as_objects_overlap() {
    let cfg = ModelConfig::tiny();
    let device = Device::flex();
    let sched = CosineSchedule::new(cfg.train_steps);
    let model = PoseModel::seeded(&cfg, &device, 3);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    // Three objects, two moved: the data itself costs nothing.
    let ex = prepare_example(&synthetic_example(3, 4), &cfg).unwrap();
    let batch = scene_batch(&[&ex], &cfg, &device).unwrap();
    let support = model.encode(&batch).support;
    let nb = noisy_batch(&[&ex], Objective::Ddpm, &sched, 4, &mut rng, &device);
    assert!(scalar(overlap_loss(&support, nb.x0.clone(), &nb, 1.0)).abs() < 1e-6);
    let x0: Vec<f32> = nb.x0.clone().into_data().iter::<f32>().collect();
    let cost = |x: Vec<f32>| scalar(overlap_loss(&support, Tensor::from_data(TensorData::new(x, [4, 3, 9]), &device), &nb, 1.0));
    // Object 0 estimated part or all of the way onto object 1: more overlap, more cost.
    let onto = |share: f32| {
        let mut x = x0.clone();
        for row in 0..4 {
            for c in 0..3 {
                let (a, b) = ((row * 3) * 9 + c, (row * 3 + 1) * 9 + c);
                x[a] = (1.0 - share) * x0[a] + share * x0[b];
            }
        }
        x
    };
    let (part, full) = (cost(onto(0.7)), cost(onto(1.0)));
    assert!(full > part && part > 0.0, "overlap cost {part} at 70% of the way, {full} on top");
    // Moving object 0 away from the others costs nothing: only overlap is charged.
    let mut away = x0.clone();
    for row in 0..4 {
        away[row * 27] += 0.5;
    }
    assert!(cost(away).abs() < 1e-6);
    // The cost of one pair at depth d on every row: Σ a²·ρ(d / s) over the rows' pairs.
    let (centre, extent) = pose_boxes(&support, Tensor::from_data(TensorData::new(onto(1.0), [4, 3, 9]), &device));
    let (_, gap, _) = box_pairs(&support, centre, extent);
    let gap: Vec<f32> = gap.into_data().iter::<f32>().collect();
    let signal: Vec<f32> = nb.signal.clone().into_data().iter::<f32>().collect();
    let rho = |u: f32| (u * u + 1.0).sqrt() - 1.0;
    let (mut want, mut want_squared) = (0.0, 0.0);
    for row in 0..4 {
        // Pairs (0, 1) and (1, 0) overlap by the same depth; objects 0 and 2 do not touch.
        let at = |i: usize, j: usize| ((row * 3 + i) * 3 + j) * 3;
        let d = -(0..3).map(|a| gap[at(0, 1) + a]).fold(f32::MIN, f32::max);
        assert!(d > 0.0 && (0..3).any(|a| gap[at(0, 2) + a] > 0.0));
        want += 2.0 * signal[row] * signal[row] * rho(d / OVERLAP_SCALE_M);
        want_squared += 2.0 * signal[row].powi(4) * rho(d / OVERLAP_SCALE_M);
    }
    let want = want / (4.0 * 6.0); // 6 ordered pairs per row, every one with a moved object
    assert!((full - want).abs() < 1e-3 * want, "{full} vs {want}");
    // Power 2 weighs the rows by a⁴.
    let squared = scalar(overlap_loss(&support, Tensor::from_data(TensorData::new(onto(1.0), [4, 3, 9]), &device), &nb, 2.0));
    let want_squared = want_squared / (4.0 * 6.0);
    assert!((squared - want_squared).abs() < 1e-3 * want_squared, "{squared} vs {want_squared}");
}

#[test]
fn an_overlap_weight_adds_to_the_denoising_loss() {
    let cfg = ModelConfig::tiny();
    let device = Device::flex();
    let sched = CosineSchedule::new(cfg.train_steps);
    let model = PoseModel::seeded(&cfg, &device, 1);
    let ex = prepare_example(&synthetic_example(3, 6), &cfg).unwrap();
    let batch = scene_batch(&[&ex], &cfg, &device).unwrap();
    let nb = noisy_batch(&[&ex], Objective::Ddpm, &sched, 4, &mut rand_chacha::ChaCha8Rng::seed_from_u64(2), &device);
    let plain = batch_loss(&model, &batch, &nb, Objective::Ddpm, PoseLossWeights::default());
    assert!(plain.overlap.is_none() && plain.support.is_none());
    let weighted = batch_loss(&model, &batch, &nb, Objective::Ddpm, PoseLossWeights { overlap: 0.5, support: 0.25, support_power: 1.0, ..PoseLossWeights::default() });
    let (d0, d1, t1) = (scalar(plain.denoise), scalar(weighted.denoise), scalar(weighted.total));
    let overlap = scalar(weighted.overlap.expect("an overlap term"));
    let support = scalar(weighted.support.expect("a support term"));
    assert_eq!(d0, d1);
    assert!(support > 0.0, "an untrained network's estimates float or sink");
    assert!((t1 - (d1 + 0.5 * overlap + 0.25 * support)).abs() < 1e-5);
    let only_support = batch_loss(&model, &batch, &nb, Objective::Ddpm, PoseLossWeights { overlap: 0.0, support: 0.25, support_power: 1.0, ..PoseLossWeights::default() });
    assert!(only_support.overlap.is_none());
    assert!((scalar(only_support.total) - (d1 + 0.25 * support)).abs() < 1e-5);
    let with_tilt = batch_loss(&model, &batch, &nb, Objective::Ddpm, PoseLossWeights { tilt: 2.0, ..PoseLossWeights::default() });
    assert!(with_tilt.overlap.is_none() && with_tilt.support.is_none());
    let tilt = scalar(with_tilt.tilt.expect("a tilt term"));
    assert!(tilt > 0.0, "an untrained network's estimates tilt");
    assert!((scalar(with_tilt.total) - (d1 + 2.0 * tilt)).abs() < 1e-5);
}

/// One scene of 10 cm cubes (8 corners each) over boards at z = 0 and 0.3 m (a padding
/// board at 0.1 m), with unit normaliser half-extents so poses are in metres.
fn cube_support(objects: usize) -> SupportInputs {
    let device = Device::flex();
    let corners: Vec<f32> = (0..8).flat_map(|k| [(k & 1) as f32 - 0.5, ((k >> 1) & 1) as f32 - 0.5, ((k >> 2) & 1) as f32 - 0.5]).collect();
    let points: Vec<f32> = (0..objects).flat_map(|_| corners.clone()).collect();
    SupportInputs {
        slot_points: Tensor::from_data(TensorData::new(points, [1, objects, 8, 3]), &device),
        tops: Tensor::from_data(TensorData::new(vec![0.0f32, 0.3, 0.1], [1, 3]), &device),
        valid: Tensor::from_data(TensorData::new(vec![1.0f32, 1.0, 0.0], [1, 3]), &device),
        half_extent: Tensor::from_data(TensorData::new(vec![1.0f32; 3], [1, 3]), &device),
        slot_valid: Tensor::ones([1, objects], &device),
        walls: Tensor::zeros([1, 3], &device),
        wall_valid: Tensor::zeros([1, 3], &device),
    }
}

/// Unrotated poses at the given centres, `[rows, N, 9]`.
fn upright(rows: &[Vec<[f32; 3]>]) -> Tensor<3> {
    let n = rows[0].len();
    let data: Vec<f32> = rows.iter().flatten().flat_map(|c| [c[0], c[1], c[2], 1.0, 0.0, 0.0, 0.0, 1.0, 0.0]).collect();
    Tensor::from_data(TensorData::new(data, [rows.len(), n, 9]), &Device::flex())
}

#[test]
fn support_distance_is_to_the_nearest_board_or_object_top_below() {
    let support = cube_support(2);
    let far = [0.5, 0.0, 0.5]; // object 1 out of the way, 45 cm over board 0 and 15 cm over board 1
    let rows = vec![
        vec![[0.0, 0.0, 0.05], far],               // resting on board 0
        vec![[0.0, 0.0, 0.08], far],               // floating 3 cm (not "on" the padding board at 0.1)
        vec![[0.0, 0.0, 0.04], far],               // sunk 1 cm into board 0
        vec![[0.0, 0.0, 0.05], [0.02, 0.0, 0.155]], // object 1 5 mm over object 0's top
        vec![[0.0, 0.0, 0.05], [0.2, 0.0, 0.155]],  // the same height beside it: board 0 is nearest
    ];
    let d: Vec<f32> = support_distance(&support, upright(&rows)).into_data().iter::<f32>().collect();
    let want = [0.0, 0.15, 0.03, 0.15, 0.01, 0.15, 0.0, 0.005, 0.0, 0.105];
    for (k, (got, want)) in d.iter().zip(want).enumerate() {
        assert!((got - want).abs() < 1e-5, "row {} object {}: {got} vs {want}", k / 2, k % 2);
    }
}

/// A noisy batch of two rows of the clean poses `x0` `[2, 2, 9]` (object 0 moved, object 1
/// fixed) with signal scales 1 and 0.5: what the per-object pose losses read.
fn two_rows_first_moved(x0: Tensor<3>) -> NoisyBatch {
    let device = x0.device();
    let weight = Tensor::<3>::from_data(TensorData::new([vec![1.0f32; 9], vec![0.0; 9], vec![1.0; 9], vec![0.0; 9]].concat(), [2, 2, 9]), &device);
    NoisyBatch {
        x_t: x0.clone(),
        tau: Tensor::zeros([2], &device),
        target: Tensor::zeros([2, 2, 9], &device),
        weight,
        weight_sum: 2.0,
        x0,
        signal: Tensor::from_data(TensorData::new(vec![1.0f32, 0.5], [2]), &device),
        noise: Tensor::zeros([2], &device),
    }
}

#[test]
fn support_loss_charges_only_distance_beyond_the_data() {
    let support = cube_support(2);
    let x0 = upright(&vec![vec![[0.0, 0.0, 0.05], [0.02, 0.0, 0.16]]; 2]);
    // Object 0 moved, object 1 fixed on top of it.
    let nb = two_rows_first_moved(x0.clone());
    assert!(scalar(support_loss(&support, x0, &nb, 1.0)).abs() < 1e-7, "the data costs nothing");
    let rho = |u: f32| (u * u + 1.0).sqrt() - 1.0;
    // Object 0 floats 2 cm: (1² + 0.5²)·ρ(2) over its 2 moved slots.
    let floating = upright(&vec![vec![[0.0, 0.0, 0.07], [0.02, 0.0, 0.16]]; 2]);
    let float = scalar(support_loss(&support, floating.clone(), &nb, 1.0));
    let want = 1.25 * rho(2.0) / 2.0;
    assert!((float - want).abs() < 1e-4 * want, "{float} vs {want}");
    // Power 3 weighs the rows by (1², 0.5²)³.
    let sharp = scalar(support_loss(&support, floating, &nb, 3.0));
    let want3 = (1.0 + 0.25f32.powi(3)) * rho(2.0) / 2.0;
    assert!((sharp - want3).abs() < 1e-4 * want3, "{sharp} vs {want3}");
    // Sinking 2 cm costs the same; the fixed object's own distance is not charged.
    let sink = scalar(support_loss(&support, upright(&vec![vec![[0.0, 0.0, 0.03], [0.02, 0.0, 0.16]]; 2]), &nb, 1.0));
    assert!((sink - want).abs() < 1e-4 * want, "{sink} vs {want}");
}

#[test]
fn wall_loss_charges_only_depth_into_a_found_wall_beyond_the_data() {
    let device = Device::flex();
    // Back wall (x) at 0.3 m, left wall (y) at 0.2 m, no right wall; 10 cm cubes.
    let support = SupportInputs {
        walls: Tensor::from_data(TensorData::new(vec![0.3f32, 0.2, -0.2], [1, 3]), &device),
        wall_valid: Tensor::from_data(TensorData::new(vec![1.0f32, 1.0, 0.0], [1, 3]), &device),
        ..cube_support(2)
    };
    // Object 0 moved, 1 cm clear of the back wall; object 1 fixed, 2 cm into the left wall.
    let x0 = upright(&vec![vec![[0.24, 0.0, 0.05], [0.0, 0.17, 0.05]]; 2]);
    let nb = two_rows_first_moved(x0.clone());
    assert!(scalar(wall_loss(&support, x0, &nb, 1.0)).abs() < 1e-7, "the data costs nothing, the fixed object's depth included");
    let rho = |u: f32| (u * u + 1.0).sqrt() - 1.0;
    // Object 0 3 cm into the back wall: (1² + 0.5²)·ρ(3) over its 2 moved slots.
    let sunk = scalar(wall_loss(&support, upright(&vec![vec![[0.28, 0.0, 0.05], [0.0, 0.17, 0.05]]; 2]), &nb, 1.0));
    let want = 1.25 * rho(3.0) / 2.0;
    assert!((sunk - want).abs() < 1e-4 * want, "{sunk} vs {want}");
    // Power 2 weighs the rows by (1², 0.5²)².
    let sharp = scalar(wall_loss(&support, upright(&vec![vec![[0.28, 0.0, 0.05], [0.0, 0.17, 0.05]]; 2]), &nb, 2.0));
    let want2 = (1.0 + 0.25f32.powi(2)) * rho(3.0) / 2.0;
    assert!((sharp - want2).abs() < 1e-4 * want2, "{sharp} vs {want2}");
    // Moving away from a wall, or through the side with no wall found, costs nothing.
    let clear = scalar(wall_loss(&support, upright(&vec![vec![[0.0, -0.4, 0.05], [0.0, 0.17, 0.05]]; 2]), &nb, 1.0));
    assert!(clear.abs() < 1e-7, "{clear}");
}

#[test]
fn tilt_loss_charges_the_tilt_of_the_resting_face_not_the_turn_about_the_vertical() {
    let device = Device::flex();
    // One row per test pose of object 0 (moved) beside a fixed object 1; signal scales 1 and 0.5.
    let pose = |r: Rotation3<f32>| {
        let m = r.matrix();
        [0.1, 0.2, 0.3, m[(0, 0)], m[(1, 0)], m[(2, 0)], m[(0, 1)], m[(1, 1)], m[(2, 1)]]
    };
    let rows = |r: Rotation3<f32>| {
        let data: Vec<f32> = (0..2).flat_map(|_| [pose(r), pose(Rotation3::identity())].concat()).collect();
        Tensor::<3>::from_data(TensorData::new(data, [2, 2, 9]), &device)
    };
    let x0 = rows(Rotation3::from_euler_angles(0.0, 0.0, 0.3));
    let nb = two_rows_first_moved(x0.clone());
    assert!(scalar(tilt_loss(x0, &nb, 1.0)).abs() < 1e-7, "the data costs nothing");
    // Any turn about the vertical keeps the resting face.
    let yawed = scalar(tilt_loss(rows(Rotation3::from_euler_angles(0.0, 0.0, 2.0)), &nb, 1.0));
    assert!(yawed.abs() < 1e-6, "{yawed}");
    // A 10° tilt (after the data's yaw) is twice the scale's chord: (1² + 0.5²)·ρ(c/c_s) over two moved slots.
    let rho = |u: f32| (u * u + 1.0).sqrt() - 1.0;
    let ratio = (10.0f32.to_radians() / 2.0).sin() / (TILT_SCALE_RAD / 2.0).sin();
    let tilted = Rotation3::from_euler_angles(10.0f32.to_radians(), 0.0, 0.0) * Rotation3::from_euler_angles(0.0, 0.0, 0.3);
    let got = scalar(tilt_loss(rows(tilted), &nb, 1.0));
    let want = 1.25 * rho(ratio) / 2.0;
    assert!((got - want).abs() < 1e-4 * want, "{got} vs {want}");
    // Power 8 weighs the rows by (1², 0.5²)⁸.
    let sharp = scalar(tilt_loss(rows(tilted), &nb, 8.0));
    let want8 = (1.0 + 0.25f32.powi(8)) * rho(ratio) / 2.0;
    assert!((sharp - want8).abs() < 1e-4 * want8, "{sharp} vs {want8}");
}

#[test]
fn targets_are_normalised_and_fixed_objects_keep_observed_pose() {
    let cfg = ModelConfig::tiny();
    let ex = synthetic_example(2, 4);
    let ts = prepare_example(&ex, &cfg).unwrap();
    assert_eq!(ts.moved, vec![true, false]);
    assert_eq!(ts.target[1], ts.scene.observed_poses[1]);
    let world = ts.scene.normalizer.to_world(&ts.target[0]);
    assert!((world.translation() - ex.objects[0].target_center.coords).norm() < 1e-5);
}
