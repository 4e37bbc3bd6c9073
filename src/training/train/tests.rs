//! Unit tests of `train`.

use super::*;
use crate::training::objective::tests::synthetic_example;
use crate::diffusion::Objective;

fn tiny_config(objective: Objective) -> TrainConfig {
    TrainConfig {
        model: ModelConfig { objective, ..ModelConfig::tiny() },
        epochs: 30,
        batch_size: 2,
        noise_levels: 8,
        lr: 3e-3,
        warmup_steps: 20,
        ema_decay: 0.9,
        progress: false,
        ..TrainConfig::default()
    }
}

#[test]
fn tiny_model_overfits_one_example() {
    for objective in [Objective::Flow, Objective::Ddpm] {
        let dir = tempfile::tempdir().unwrap();
        let ex = synthetic_example(3, 1);
        let train_set = vec![ex.clone(); 20];
        let config = tiny_config(objective);
        let report = train(&config, &train_set, &[ex.clone()], dir.path()).unwrap();
        assert_eq!(report.steps, 300);
        let scenes = prepare_examples(&[ex], &config.model).unwrap();
        let fresh = PoseModel::new(&config.model, &Device::flex());
        let before = evaluate(&fresh, &scenes, &config).unwrap();
        let (trained, _) = crate::model::load_model(&report.weights).unwrap();
        let after = evaluate(&trained, &scenes, &config).unwrap();
        assert!(after * 5.0 < before, "{objective:?}: loss {before} -> {after}");
        assert!(dir.path().join(LOSS_CSV_FILE).exists());
        assert!(dir.path().join(PLOT_FILE).exists());
    }
}

/// History without wall-clock times; LR and losses are rounded to 12 significant digits
/// (serde_json's default float parsing can be one ulp off, and a resumed run reads the
/// first epochs back from the checkpoint's JSON).
fn without_times(h: &[EpochRecord]) -> Vec<EpochRecord> {
    let round = |v: f64| format!("{v:.12e}").parse::<f64>().unwrap_or(v);
    h.iter()
        .map(|r| EpochRecord { elapsed_s: 0.0, lr: round(r.lr), train_loss: round(r.train_loss), val_loss: round(r.val_loss), ..r.clone() })
        .collect()
}

#[test]
fn training_is_deterministic_and_resume_equals_an_uninterrupted_run() {
    let ex = synthetic_example(2, 3);
    let data = vec![ex.clone(), synthetic_example(3, 4)];
    let config = TrainConfig { epochs: 4, batch_size: 1, ..tiny_config(Objective::Ddpm) };
    let (a, b, c) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let ra = train(&config, &data, &[ex.clone()], a.path()).unwrap();
    let rc = train(&config, &data, &[ex.clone()], c.path()).unwrap();
    assert_eq!(without_times(&ra.history), without_times(&rc.history));
    // b: stopped after two epochs (4 steps), then resumed to the end
    let capped = TrainConfig { max_steps: Some(4), ..config.clone() };
    let rb1 = train(&capped, &data, &[ex.clone()], b.path()).unwrap();
    assert_eq!((rb1.epochs, rb1.steps), (2, 4));
    let rb = train(&config, &data, &[ex.clone()], b.path()).unwrap();
    assert!(rb.resumed && !ra.resumed);
    assert_eq!(without_times(&rb.history), without_times(&ra.history));
    let (wa, _) = crate::model::load_model(&ra.weights).unwrap();
    let (wb, _) = crate::model::load_model(&rb.weights).unwrap();
    let scenes = prepare_examples(&[ex], &config.model).unwrap();
    assert_eq!(evaluate(&wa, &scenes, &config).unwrap(), evaluate(&wb, &scenes, &config).unwrap());
}

/// The validation loss is a function of the model and the scenes, not of the training
/// seed, so runs at different seeds compare; a different model scores differently.
#[test]
fn validation_noise_does_not_depend_on_the_training_seed() {
    let ex = synthetic_example(3, 1);
    let config = tiny_config(Objective::Ddpm);
    let scenes = prepare_examples(&[ex], &config.model).unwrap();
    let model = PoseModel::new(&config.model, &Device::flex());
    let at_seed = |seed: u64| evaluate(&model, &scenes, &TrainConfig { seed, ..config.clone() }).unwrap();
    assert_eq!(at_seed(0), at_seed(7));
    let other = PoseModel::seeded(&config.model, &Device::flex(), 3);
    assert_ne!(evaluate(&other, &scenes, &config).unwrap(), at_seed(0));
}

/// A fine-tune starts from the given weights (and at another T still loads them); weights
/// of another architecture are a model error, not a fresh start.
#[test]
fn a_run_starts_from_init_weights_and_rejects_other_architectures() {
    let ex = synthetic_example(2, 3);
    let data = vec![ex.clone(), synthetic_example(3, 4)];
    let config = TrainConfig { epochs: 4, batch_size: 1, ..tiny_config(Objective::Ddpm) };
    let (a, b, c) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let ra = train(&config, &data, &[ex.clone()], a.path()).unwrap();
    let finer = ModelConfig { train_steps: 1000, ..config.model.clone() };
    let scenes = prepare_examples(&[ex.clone()], &finer).unwrap();
    let fine_tune = TrainConfig { model: finer.clone(), init_weights: Some(ra.weights.clone()), max_steps: Some(1), lr: 1e-9, ..config.clone() };
    let rb = train(&fine_tune, &data, &[ex.clone()], b.path()).unwrap();
    let (wa, _) = crate::model::load_model(&ra.weights).unwrap();
    let (wb, cb) = crate::model::load_model(&rb.weights).unwrap();
    assert_eq!(cb.train_steps, 1000);
    let at_finer = TrainConfig { model: finer.clone(), ..config.clone() };
    let (la, lb) = (evaluate(&wa, &scenes, &at_finer).unwrap(), evaluate(&wb, &scenes, &at_finer).unwrap());
    assert!((la - lb).abs() < 1e-3 * la.abs().max(1e-3), "one step at lr 1e-9 from the init: {la} vs {lb}");
    let fresh = train(&TrainConfig { model: finer.clone(), max_steps: Some(1), lr: 1e-9, ..config.clone() }, &data, &[ex.clone()], c.path()).unwrap();
    let (wc, _) = crate::model::load_model(&fresh.weights).unwrap();
    assert!((evaluate(&wc, &scenes, &at_finer).unwrap() - la).abs() > 1e-3 * la.abs(), "a seeded start is not the init");
    let other = ModelConfig { d_model: config.model.d_model * 2, ..config.model.clone() };
    let mismatched = TrainConfig { model: other, init_weights: Some(ra.weights.clone()), max_steps: Some(1), resume: false, ..config.clone() };
    assert!(matches!(train(&mismatched, &data, &[ex], c.path()), Err(TrainError::Model(_))));
}

/// A fine-tune that adds the wall branch to a model without it loads every other tensor
/// and starts at that model's function (the new branch's output is zero), and it learns.
#[test]
fn a_fine_tune_adding_wall_features_starts_at_the_base_model() {
    let ex = synthetic_example(2, 3);
    let data = vec![ex.clone(), synthetic_example(3, 4)];
    let config = TrainConfig { epochs: 4, batch_size: 1, ..tiny_config(Objective::Ddpm) };
    let (a, b, c) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let base = train(&config, &data, &[ex.clone()], a.path()).unwrap();
    let walls = config.model.clone().with_inputs(|i| i.wall_features = true);
    assert_eq!(PoseModel::added_branches(&walls, &config.model), vec!["wall_mlp"]);
    assert!(PoseModel::added_branches(&config.model, &walls).is_empty());
    let scenes = prepare_examples(&[ex.clone()], &walls).unwrap();
    let at_walls = TrainConfig { model: walls.clone(), ..config.clone() };
    let (wa, _) = crate::model::load_model(&base.weights).unwrap();
    let la = evaluate(&wa, &scenes, &config).unwrap();
    let still = TrainConfig { model: walls.clone(), init_weights: Some(base.weights.clone()), max_steps: Some(1), lr: 1e-9, ..config.clone() };
    let rb = train(&still, &data, &[ex.clone()], b.path()).unwrap();
    let (wb, cb) = crate::model::load_model(&rb.weights).unwrap();
    assert!(cb.inputs.wall_features);
    let lb = evaluate(&wb, &scenes, &at_walls).unwrap();
    assert!((la - lb).abs() < 1e-4 * la.abs().max(1e-3), "the added branch starts silent: {la} vs {lb}");
    // A branch loaded strictly from a file without it is still an architecture mismatch.
    let strict = load_weights_into(PoseModel::new(&walls, &Device::flex()), &base.weights);
    assert!(matches!(strict, Err(crate::model::ModelError::Mismatch { .. })), "{strict:?}");
    // At a real learning rate the fine-tune moves off the base.
    let moving = TrainConfig { model: walls, init_weights: Some(base.weights.clone()), max_steps: Some(4), ..config.clone() };
    let rc = train(&moving, &data, &[ex.clone()], c.path()).unwrap();
    let (wc, _) = crate::model::load_model(&rc.weights).unwrap();
    assert_ne!(evaluate(&wc, &scenes, &at_walls).unwrap(), lb);
    // An unreadable config beside the init weights is reported as such, not loaded strictly.
    std::fs::write(crate::model::io::config_path(&base.weights), "{ not json").unwrap();
    let broken = TrainConfig { resume: false, ..still };
    assert!(matches!(train(&broken, &data, &[ex], b.path()), Err(TrainError::Model(crate::model::ModelError::ConfigFile { .. }))));
}

#[test]
fn bad_config_and_empty_data_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let ex = synthetic_example(2, 3);
    let bad = TrainConfig { batch_size: 0, ..tiny_config(Objective::Ddpm) };
    assert!(matches!(train(&bad, &[ex.clone()], &[ex.clone()], dir.path()), Err(TrainError::Config(_))));
    for (weight, power, field) in [(-0.1, 1.0, "support_weight"), (f64::NAN, 1.0, "support_weight"), (0.1, -1.0, "support_power"), (0.1, f64::INFINITY, "support_power")] {
        let bad = TrainConfig { support_weight: weight, support_power: power, ..tiny_config(Objective::Ddpm) };
        assert!(matches!(bad.validate(), Err(TrainError::Config(m)) if m.contains(field)), "{weight} {power}");
        let bad_tilt = TrainConfig { tilt_weight: weight, tilt_power: power, ..tiny_config(Objective::Ddpm) };
        let tilt_field = field.replace("support", "tilt");
        assert!(matches!(bad_tilt.validate(), Err(TrainError::Config(m)) if m.contains(&tilt_field)), "tilt {weight} {power}");
    }
    for (weight, power, field) in [(-0.1, 1.0, "wall_weight"), (0.1, f64::NAN, "wall_power")] {
        let walls = tiny_config(Objective::Ddpm).model.with_inputs(|i| i.wall_features = true);
        let bad = TrainConfig { wall_weight: weight, wall_power: power, model: walls, ..tiny_config(Objective::Ddpm) };
        assert!(matches!(bad.validate(), Err(TrainError::Config(m)) if m.contains(field)), "wall {weight} {power}");
    }
    // A model without the wall features is not given the walls, so a wall loss would be 0.
    let blind = TrainConfig { wall_weight: 0.1, ..tiny_config(Objective::Ddpm) };
    assert!(matches!(blind.validate(), Err(TrainError::Config(m)) if m.contains("wall_features")));
    let bad_overlap = TrainConfig { overlap_power: -2.0, ..tiny_config(Objective::Ddpm) };
    assert!(matches!(bad_overlap.validate(), Err(TrainError::Config(m)) if m.contains("overlap_power")));
    assert!(matches!(train(&tiny_config(Objective::Ddpm), &[], &[ex], dir.path()), Err(TrainError::NoData(_))));
    let lr = tiny_config(Objective::Ddpm);
    assert!((lr.learning_rate(0, 0.0) - lr.lr / 20.0).abs() < 1e-12);
    assert!((lr.learning_rate(100, 1.0) - lr.lr * lr.min_lr_ratio).abs() < 1e-12);
}

/// Step costs of the default architecture (run with `--ignored --nocapture`).
#[test]
#[ignore]
fn bench_step_costs() {
    use crate::diffusion::Denoiser;
    use crate::model::SceneDenoiser;
    let config = TrainConfig::default();
    let exs: Vec<Example> = (0..config.batch_size as u64).map(|s| synthetic_example(5, s)).collect();
    let t0 = Instant::now();
    let scenes = prepare_examples(&exs, &config.model).unwrap();
    eprintln!("parameters: {}", PoseModel::new(&config.model, &Device::flex()).num_params());
    eprintln!("prepare {} scenes: {:.3}s", scenes.len(), t0.elapsed().as_secs_f64());
    let device = Device::flex().autodiff();
    let mut model = PoseModel::new(&config.model, &device);
    let mut ema = model.valid();
    let mut optim = AdamWConfig::new().init();
    let schedule = CosineSchedule::new(config.model.train_steps);
    let refs: Vec<&TrainingScene> = scenes.iter().collect();
    let reps = 5;
    let mut times = Vec::new();
    for i in 0..reps + 1 {
        let t = Instant::now();
        let mut rng = stream(0, i as u64, 1);
        let batch = scene_batch(&refs, &config.model, &device).unwrap();
        let noisy = noisy_batch(&refs, config.model.objective, &schedule, config.noise_levels, &mut rng, &device);
        let loss = batch_loss(&model, &batch, &noisy, config.model.objective, config.pose_loss_weights()).total;
        let _v = loss.clone().inner().into_scalar::<f32>();
        let fwd = t.elapsed().as_secs_f64();
        let mut grads = GradientsParams::from_grads(loss.backward(), &model);
        clip_global_norm(&model, &mut grads, 1.0);
        model = optim.step(1e-4, model, grads);
        let mut c = ParamCollector { params: HashMap::new() };
        model.visit(&mut c);
        ema = ema.map(&mut EmaMapper { source: c.params, decay: 0.99 });
        let total = t.elapsed().as_secs_f64();
        if i > 0 {
            times.push((fwd, total));
        }
    }
    let n = times.len() as f64;
    eprintln!(
        "train step (S={} scenes x K={} levels, 5 objects): forward {:.3}s, full step {:.3}s",
        config.batch_size,
        config.noise_levels,
        times.iter().map(|t| t.0).sum::<f64>() / n,
        times.iter().map(|t| t.1).sum::<f64>() / n
    );
    let plain = Device::flex();
    let den = SceneDenoiser::new(&ema, &config.model, &scenes[0].scene, &scenes[0].moved).unwrap();
    let t = Instant::now();
    let _ = SceneDenoiser::new(&ema, &config.model, &scenes[0].scene, &scenes[0].moved).unwrap();
    eprintln!("scene encoding (bind): {:.4}s", t.elapsed().as_secs_f64());
    let x = Tensor::<3>::random([32, 5, 9], burn::tensor::Distribution::Normal(0.0, 1.0), &plain);
    let lv = Tensor::<1>::full([32], 50.0, &plain);
    let _ = den.predict(x.clone(), lv.clone()).into_data();
    let t = Instant::now();
    for _ in 0..20 {
        let _ = den.predict(x.clone(), lv.clone()).into_data();
    }
    eprintln!("denoiser call 32 candidates x 5 objects: {:.4}s", t.elapsed().as_secs_f64() / 20.0);
    // guidance-style call: on autodiff with gradient w.r.t. x_t
    let ad = plain.clone().autodiff();
    let (gm, _) = {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("m.bpk");
        crate::model::save_model(&ema, &config.model, &p).unwrap();
        crate::model::load_model_on(&p, &ad).unwrap()
    };
    let gden = SceneDenoiser::new(&gm, &config.model, &scenes[0].scene, &scenes[0].moved).unwrap();
    let t = Instant::now();
    for _ in 0..10 {
        let xg = Tensor::<3>::from_data(x.clone().into_data(), &ad).require_grad();
        let out = gden.predict(xg.clone(), Tensor::<1>::full([32], 50.0, &ad));
        let g = out.square().sum().backward();
        let _ = xg.grad(&g).map(|t| t.into_data());
    }
    eprintln!("denoiser call + backward to x_t (32x5): {:.4}s", t.elapsed().as_secs_f64() / 10.0);
}
