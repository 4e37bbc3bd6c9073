//! Training ψ: `min E ‖ψ(shapes, x*) - e(d)‖²` over dataset scenes (target poses `x*`) and
//! descriptions `d` of their true relations embedded by a text encoder `e` (thesis eq. 3.6),
//! optionally plus an InfoNCE term over the batch with one hard negative per scene,
//! `-1/B Σ_i log softmax_j([ψ_i·e_j]_j ∪ [ψ_i·c_i] / τ)_i`, where `c_i` embeds the scene's
//! *contrast* description (its relation mirrored, false in the scene): this pushes ψ away
//! from other scenes' texts and from the wording with the opposite direction.
//!
//! Validation reports what guidance needs: mean cosine to the true description, *contrast
//! accuracy* (ψ closer to a true one-relation description than to its mirrored, false
//! version, e.g. "left of" vs "right of") next to the text encoder's own cosine between the
//! two, and top-1/top-5 retrieval among pools of [`RETRIEVAL_POOL`] descriptions.

use super::data::{contrast_description, describe, describe_example, draw_descriptions, DescribedScene};
use super::network::{TextMapConfig, TextMapper};
use super::TextMapError;
use crate::training::train::cosine_warmup_lr;
use crate::language::grounding::TextEmbedder;
use crate::model::io::save_module_with_config;
use crate::model::ModelConfig;
use crate::dataset::Example;
use burn::optim::{AdamWConfig, GradientsParams};
use burn::grad_clipping::GradientClippingConfig;
use burn::prelude::*;
use burn::tensor::activation::log_softmax;
use crate::progress::bar;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::Path;
use std::time::Instant;

/// Weights file of ψ inside the output folder (config next to it as `textmap.json`).
pub const TEXTMAP_WEIGHTS_FILE: &str = "textmap.bpk";
/// Training report inside the output folder.
pub const TEXTMAP_REPORT_FILE: &str = "report.json";
/// Loss curve inside the output folder.
pub const TEXTMAP_LOSS_CSV: &str = "loss.csv";
/// Descriptions in a retrieval pool.
pub const RETRIEVAL_POOL: usize = 100;
/// Steps between rows of the loss CSV.
pub const TEXTMAP_LOG_EVERY: usize = 50;
/// Linear learning-rate warm-up steps.
pub const TEXTMAP_WARMUP_STEPS: usize = 100;
/// Final learning rate as a fraction of the peak (cosine decay).
pub const TEXTMAP_MIN_LR_RATIO: f64 = 0.05;
/// Global gradient-norm clip.
pub const TEXTMAP_GRAD_CLIP: f32 = 1.0;

/// Settings of a ψ training run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TextMapTrainConfig {
    /// Architecture.
    pub model: TextMapConfig,
    /// Wall-clock budget in minutes (the run stops cleanly there).
    pub minutes: f64,
    /// Optional cap on optimiser steps.
    pub max_steps: Option<usize>,
    /// Scenes per step.
    pub batch_size: usize,
    /// Peak learning rate (cosine decay to 5% over the budget).
    pub lr: f64,
    /// AdamW weight decay.
    pub weight_decay: f64,
    /// Descriptions drawn per training scene (one is used per visit).
    pub descriptions_per_scene: usize,
    /// Weight of the InfoNCE term (0 = MSE only, as eq. 3.6).
    pub contrastive_weight: f64,
    /// InfoNCE temperature τ.
    pub temperature: f64,
    /// Seed of every random choice.
    pub seed: u64,
    /// Show a progress bar.
    pub progress: bool,
}

impl TextMapTrainConfig {
    /// Defaults for the shipped model around `model`.
    pub fn new(model: TextMapConfig) -> TextMapTrainConfig {
        TextMapTrainConfig { model, minutes: 10.0, max_steps: None, batch_size: 32, lr: 1e-3, weight_decay: 1e-4, descriptions_per_scene: 3, contrastive_weight: 0.0, temperature: 0.05, seed: 0, progress: true }
    }
}

/// Validation figures of a ψ (see the module docs).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TextMapMetrics {
    /// Scenes validated.
    pub scenes: usize,
    /// Mean `‖ψ - e‖²` to the scene's description.
    pub mse: f64,
    /// Mean cosine of ψ to the scene's description.
    pub cosine: f64,
    /// One-relation descriptions with a false mirrored contrast that were tested.
    pub contrast_pairs: usize,
    /// Share of those where ψ is closer to the true description than to the contrast.
    pub contrast_accuracy: f64,
    /// Mean cosine between the true and the contrast description in the text space itself.
    pub text_cosine_true_vs_contrast: f64,
    /// Share of scenes whose own description is the nearest of a pool of [`RETRIEVAL_POOL`].
    pub retrieval_top1: f64,
    /// Share among the nearest five.
    pub retrieval_top5: f64,
}

/// What a ψ training run did.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TextMapReport {
    /// Training scenes used (examples with repeated labels or no boards are skipped).
    pub train_scenes: usize,
    /// Distinct descriptions embedded.
    pub unique_descriptions: usize,
    /// Seconds spent embedding them.
    pub embed_seconds: f64,
    /// Optimiser steps.
    pub steps: usize,
    /// Seconds of training.
    pub train_seconds: f64,
    /// Mean training loss over the last [`TEXTMAP_LOG_EVERY`] steps.
    pub final_train_loss: f64,
    /// Validation figures of the final weights.
    pub validation: TextMapMetrics,
}

/// Embeds the distinct texts of `texts` once, in chunks, with a progress bar.
fn embed_all(texts: &[String], embedder: &dyn TextEmbedder, progress: bool) -> Result<HashMap<String, Vec<f32>>, TextMapError> {
    let mut unique: Vec<&str> = texts.iter().map(|s| s.as_str()).collect();
    unique.sort_unstable();
    unique.dedup();
    let bar = bar(unique.len() as u64, "embedding descriptions", progress);
    let mut out = HashMap::with_capacity(unique.len());
    for chunk in unique.chunks(256) {
        let vecs = embedder.embed(chunk).map_err(TextMapError::Embed)?;
        if vecs.len() != chunk.len() {
            return Err(TextMapError::Embed(format!("{} embeddings for {} texts", vecs.len(), chunk.len())));
        }
        for (t, mut v) in chunk.iter().zip(vecs) {
            // ψ is unit and the metrics use dot products: targets are normalised here.
            let norm = v.iter().map(|x| x * x).sum::<f32>().sqrt();
            if !(norm.is_finite() && norm > 0.0) {
                return Err(TextMapError::Embed(format!("zero or non-finite embedding for {t:?}")));
            }
            v.iter_mut().for_each(|x| *x /= norm);
            out.insert(t.to_string(), v);
        }
        bar.inc(chunk.len() as u64);
    }
    bar.finish_and_clear();
    Ok(out)
}

/// Input tensors of a batch of described scenes: shape clouds, target poses, object mask.
struct Batch {
    clouds: Tensor<3>,
    slot_index: Tensor<1, Int>,
    poses: Tensor<3>,
    mask: Tensor<2>,
    scenes: usize,
    objects: usize,
}

fn batch_of(scenes: &[&DescribedScene], points: usize, device: &Device) -> Result<Batch, TextMapError> {
    if let Some(s) = scenes.iter().find(|s| s.scene.scene.object_points.len() != s.labels.len() * points * 3 || s.scene.target.len() != s.labels.len()) {
        return Err(TextMapError::Config(format!("scene {} was prepared for another point count than {points}", s.scene.seed)));
    }
    let n_max = scenes.iter().map(|s| s.labels.len()).max().unwrap_or(1);
    let total: usize = scenes.iter().map(|s| s.labels.len()).sum();
    let mut clouds = Vec::with_capacity(total * points * 3);
    let mut slots = Vec::with_capacity(scenes.len() * n_max);
    let mut poses = vec![0f32; scenes.len() * n_max * 9];
    let mut mask = vec![0f32; scenes.len() * n_max];
    let mut row = 0i64;
    for (s, scene) in scenes.iter().enumerate() {
        clouds.extend_from_slice(&scene.scene.scene.object_points);
        for n in 0..n_max {
            if n < scene.labels.len() {
                slots.push(row);
                row += 1;
                mask[s * n_max + n] = 1.0;
                poses[(s * n_max + n) * 9..(s * n_max + n + 1) * 9].copy_from_slice(&scene.scene.target[n]);
            } else {
                slots.push(total as i64);
            }
        }
    }
    Ok(Batch {
        clouds: Tensor::from_data(TensorData::new(clouds, [total, points, 3]), device),
        slot_index: Tensor::from_data(TensorData::new(slots, [scenes.len() * n_max]), device),
        poses: Tensor::from_data(TensorData::new(poses, [scenes.len(), n_max, 9]), device),
        mask: Tensor::from_data(TensorData::new(mask, [scenes.len(), n_max]), device),
        scenes: scenes.len(),
        objects: n_max,
    })
}

/// ψ of a batch: `[S, E]`.
fn psi(mapper: &TextMapper, b: &Batch) -> Tensor<2> {
    let tokens = mapper.shape_tokens(b.clouds.clone());
    let d = tokens.dims()[1];
    let zero = Tensor::<2>::zeros([1, d], &tokens.device());
    let shapes = Tensor::cat(vec![tokens, zero], 0).select(0, b.slot_index.clone()).reshape([b.scenes, b.objects, d]);
    mapper.forward(shapes, b.poses.clone(), b.mask.clone())
}

fn rows_tensor(rows: &[&[f32]], device: &Device) -> Tensor<2> {
    let e = rows.first().map_or(0, |r| r.len());
    let flat: Vec<f32> = rows.iter().flat_map(|r| r.iter().copied()).collect();
    Tensor::from_data(TensorData::new(flat, [rows.len(), e]), device)
}

/// Prepares and describes examples (skipping those that cannot be described).
pub fn describe_examples(examples: &[Example], points_per_object: usize) -> Result<Vec<DescribedScene>, TextMapError> {
    let config = ModelConfig { points_per_object, ..ModelConfig::default() };
    let mut out = Vec::with_capacity(examples.len());
    for ex in examples {
        if let Some(d) = describe_example(ex, &config)? {
            if !d.true_relations.is_empty() {
                out.push(d);
            }
        }
    }
    Ok(out)
}

/// Trains ψ on `train`, validates on `val`, writes `textmap.bpk` + `textmap.json`,
/// `report.json` and `loss.csv` into `out_dir`.
pub fn train_text_map(config: &TextMapTrainConfig, train: &[Example], val: &[Example], embedder: &dyn TextEmbedder, out_dir: &Path) -> Result<TextMapReport, TextMapError> {
    config.model.validate().map_err(TextMapError::Config)?;
    let finite_nonneg = |v: f64| v.is_finite() && v >= 0.0;
    if config.batch_size < 2
        || !(config.minutes > 0.0)
        || config.descriptions_per_scene == 0
        || !(config.temperature > 0.0)
        || !(config.lr > 0.0 && config.lr.is_finite())
        || !finite_nonneg(config.weight_decay)
        || !finite_nonneg(config.contrastive_weight)
    {
        return Err(TextMapError::Config("batch size >= 2, minutes > 0, descriptions per scene >= 1, temperature > 0, a positive learning rate and non-negative weight decay and contrastive weight are required".into()));
    }
    std::fs::create_dir_all(out_dir).map_err(|source| TextMapError::Io { path: out_dir.to_path_buf(), source })?;
    let p = config.model.points_per_object;
    let train_scenes = describe_examples(train, p)?;
    let val_scenes = describe_examples(val, p)?;
    if train_scenes.len() < config.batch_size || val_scenes.is_empty() {
        return Err(TextMapError::Config(format!("too few describable scenes: {} training, {} validation", train_scenes.len(), val_scenes.len())));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    // Per scene: (description, its contrast if one exists).
    let descriptions: Vec<Vec<(String, Option<String>)>> = train_scenes
        .iter()
        .map(|s| draw_descriptions(s, config.descriptions_per_scene, &mut rng).into_iter().map(|(t, idx)| (t, contrast_description(s, &idx))).collect())
        .collect();
    let validation_texts = validation_texts(&val_scenes, config.seed);
    let mut all: Vec<String> = Vec::new();
    for (t, c) in descriptions.iter().flatten() {
        all.push(t.clone());
        if let (Some(c), true) = (c, config.contrastive_weight > 0.0) {
            all.push(c.clone());
        }
    }
    for (t, c) in &validation_texts {
        all.push(t.clone());
        if let Some(c) = c {
            all.push(c.clone());
        }
    }
    let t_embed = Instant::now();
    let table = embed_all(&all, embedder, config.progress)?;
    let embed_seconds = t_embed.elapsed().as_secs_f64();
    if table.values().any(|v| v.len() != config.model.embedding_dim) {
        return Err(TextMapError::Config(format!("the text encoder's width differs from embedding_dim {}", config.model.embedding_dim)));
    }

    let device = Device::flex().autodiff();
    device.seed(config.seed);
    let mut mapper = TextMapper::new(&config.model, &device);
    let mut optim = AdamWConfig::new().with_weight_decay(config.weight_decay as f32).with_grad_clipping(Some(GradientClippingConfig::Norm(TEXTMAP_GRAD_CLIP))).init();
    let budget = config.minutes * 60.0;
    let t0 = Instant::now();
    let steps_per_epoch = train_scenes.len() / config.batch_size;
    let bar = bar((budget as u64).max(1), "training ψ (seconds)", config.progress);
    let (mut step, mut window, mut log, mut last_mean) = (0usize, Vec::new(), String::from("step,loss,elapsed_s\n"), f64::NAN);
    'outer: for epoch in 0.. {
        let mut order: Vec<usize> = (0..train_scenes.len()).collect();
        order.shuffle(&mut ChaCha8Rng::seed_from_u64(config.seed ^ (epoch as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15)));
        for chunk in order.chunks_exact(config.batch_size).take(steps_per_epoch) {
            let elapsed = t0.elapsed().as_secs_f64();
            if elapsed >= budget || config.max_steps.is_some_and(|m| step >= m) {
                break 'outer;
            }
            let refs: Vec<&DescribedScene> = chunk.iter().map(|&i| &train_scenes[i]).collect();
            let b = batch_of(&refs, p, &device)?;
            let picks: Vec<&(String, Option<String>)> = chunk.iter().filter_map(|&i| descriptions[i].get((epoch + i) % descriptions[i].len().max(1))).collect();
            let targets: Vec<&[f32]> = picks.iter().map(|(t, _)| table.get(t).map_or(&[][..], |v| v.as_slice())).collect();
            if targets.len() != chunk.len() || targets.iter().any(|t| t.is_empty()) {
                continue;
            }
            let e = rows_tensor(&targets, &device);
            let out = psi(&mapper, &b);
            let mse = (out.clone() - e.clone()).powi_scalar(2).sum_dim(1).mean();
            let loss = if config.contrastive_weight > 0.0 {
                let n = chunk.len();
                // Hard negatives: the own contrast, or the own target again (masked out) when none.
                let negatives: Vec<&[f32]> = picks.iter().zip(&targets).map(|((_, c), t)| c.as_ref().and_then(|c| table.get(c)).map_or(*t, |v| v.as_slice())).collect();
                let has: Vec<f32> = picks.iter().map(|(_, c)| if c.as_ref().is_some_and(|c| table.contains_key(c)) { 0.0 } else { crate::model::scene::PAD_BIAS }).collect();
                let neg = rows_tensor(&negatives, &device);
                // Two scenes described by the same words are not each other's negatives.
                let same: Vec<f32> = (0..n * n).map(|k| if k / n != k % n && picks[k / n].0 == picks[k % n].0 { crate::model::scene::PAD_BIAS * config.temperature as f32 } else { 0.0 }).collect();
                let in_batch = out.clone().matmul(e.transpose()) + Tensor::<2>::from_data(TensorData::new(same, [n, n]), &device);
                let hard = (out.clone() * neg).sum_dim(1) + Tensor::<1>::from_data(TensorData::new(has, [n]), &device).reshape([n, 1]).mul_scalar(config.temperature);
                let logits = Tensor::cat(vec![in_batch, hard], 1).div_scalar(config.temperature);
                let own = Tensor::cat(vec![Tensor::<2>::eye(n, &device), Tensor::<2>::zeros([n, 1], &device)], 1);
                let nce = (log_softmax(logits, 1) * own).sum().neg().div_scalar(n as f64);
                mse + nce.mul_scalar(config.contrastive_weight)
            } else {
                mse
            };
            let value = loss.clone().inner().into_scalar::<f32>() as f64;
            if !value.is_finite() {
                return Err(TextMapError::Diverged { step });
            }
            let grads = GradientsParams::from_grads(loss.backward(), &mapper);
            // Decay over whichever ends the run first: the step cap or the time budget.
            let by_steps = config.max_steps.map_or(0.0, |m| step as f64 / m.max(1) as f64);
            let progress = (elapsed / budget).max(by_steps).clamp(0.0, 1.0);
            let lr = cosine_warmup_lr(config.lr, TEXTMAP_WARMUP_STEPS, TEXTMAP_MIN_LR_RATIO, step, progress);
            mapper = optim.step(lr, mapper, grads);
            step += 1;
            window.push(value);
            if window.len() == TEXTMAP_LOG_EVERY {
                last_mean = window.iter().sum::<f64>() / window.len() as f64;
                log.push_str(&format!("{step},{last_mean:.6},{:.1}\n", t0.elapsed().as_secs_f64()));
                window.clear();
            }
            bar.set_position(elapsed as u64);
            bar.set_message(format!("step {step} loss {value:.4}"));
        }
    }
    bar.finish_and_clear();
    let train_seconds = t0.elapsed().as_secs_f64();
    let trained = mapper.valid();
    let validation = validate(&trained, &val_scenes, &validation_texts, &table, p)?;
    save_module_with_config(&trained, &config.model, &out_dir.join(TEXTMAP_WEIGHTS_FILE))?;
    let report = TextMapReport { train_scenes: train_scenes.len(), unique_descriptions: table.len(), embed_seconds, steps: step, train_seconds, final_train_loss: last_mean, validation };
    let write = |name: &str, bytes: &[u8]| crate::scene::write_atomically(&out_dir.join(name), bytes).map_err(|source| TextMapError::Io { path: out_dir.join(name), source });
    write(TEXTMAP_LOSS_CSV, log.as_bytes())?;
    let json = serde_json::to_vec_pretty(&serde_json::json!({ "config": config, "report": report })).map_err(|e| TextMapError::Config(e.to_string()))?;
    write(TEXTMAP_REPORT_FILE, &json)?;
    Ok(report)
}

/// Per validation scene: a one-relation description with a false contrast when it has one
/// (else any description), and that contrast. Deterministic in `seed`.
pub fn validation_texts(scenes: &[DescribedScene], seed: u64) -> Vec<(String, Option<String>)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x7a11_da7e);
    scenes
        .iter()
        .map(|s| {
            let mut with_contrast: Vec<usize> = (0..s.true_relations.len()).filter(|&i| s.contrasts[i].is_some()).collect();
            with_contrast.shuffle(&mut rng);
            match with_contrast.first() {
                Some(&i) => (describe(std::slice::from_ref(&s.true_relations[i])), s.contrasts[i].as_ref().map(|c| describe(std::slice::from_ref(c)))),
                // No relation has a contrast: the first one (or none, an empty description).
                None => (describe(s.true_relations.get(..1).unwrap_or(&[])), None),
            }
        })
        .collect()
}

/// Validation figures of `mapper` on `scenes` with their [`validation_texts`].
pub fn validate(mapper: &TextMapper, scenes: &[DescribedScene], texts: &[(String, Option<String>)], table: &HashMap<String, Vec<f32>>, points: usize) -> Result<TextMapMetrics, TextMapError> {
    if texts.len() != scenes.len() {
        return Err(TextMapError::Config(format!("{} validation texts for {} scenes", texts.len(), scenes.len())));
    }
    let device = mapper.device();
    let mut outputs: Vec<Vec<f32>> = Vec::with_capacity(scenes.len());
    for chunk in scenes.chunks(64) {
        let refs: Vec<&DescribedScene> = chunk.iter().collect();
        let out = psi(mapper, &batch_of(&refs, points, &device)?);
        let e = out.dims()[1];
        let flat: Vec<f32> = out.into_data().iter::<f32>().collect();
        outputs.extend(flat.chunks(e).map(|c| c.to_vec()));
    }
    let get = |t: &str| table.get(t).ok_or_else(|| TextMapError::Embed(format!("no embedding for {t:?}")));
    let dot = |a: &[f32], b: &[f32]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f32>() as f64;
    let mut m = TextMapMetrics { scenes: scenes.len(), ..TextMapMetrics::default() };
    let (mut correct, mut text_cos) = (0usize, 0.0);
    for (out, (t, c)) in outputs.iter().zip(texts) {
        let e = get(t)?;
        m.cosine += dot(out, e);
        m.mse += out.iter().zip(e).map(|(a, b)| ((a - b) as f64).powi(2)).sum::<f64>();
        if let Some(c) = c {
            let ec = get(c)?;
            m.contrast_pairs += 1;
            correct += usize::from(dot(out, e) > dot(out, ec));
            text_cos += dot(e, ec);
        }
    }
    let n = scenes.len().max(1) as f64;
    m.cosine /= n;
    m.mse /= n;
    m.contrast_accuracy = correct as f64 / m.contrast_pairs.max(1) as f64;
    m.text_cosine_true_vs_contrast = text_cos / m.contrast_pairs.max(1) as f64;
    let (mut top1, mut top5, mut counted) = (0usize, 0usize, 0usize);
    // Whole pools only: a short last pool would make top-5 trivially easy.
    for (outs, txts) in outputs.chunks_exact(RETRIEVAL_POOL).zip(texts.chunks_exact(RETRIEVAL_POOL)) {
        let pool: Vec<&Vec<f32>> = txts.iter().map(|(t, _)| get(t)).collect::<Result<_, _>>()?;
        for (i, out) in outs.iter().enumerate() {
            let own = dot(out, pool[i]);
            // rank = how many pool texts (with a different wording) score higher
            let better = pool.iter().enumerate().filter(|(j, e)| *j != i && txts[*j].0 != txts[i].0 && dot(out, e) > own).count();
            top1 += usize::from(better == 0);
            top5 += usize::from(better < 5);
            counted += 1;
        }
    }
    m.retrieval_top1 = top1 as f64 / counted.max(1) as f64;
    m.retrieval_top5 = top5 as f64 / counted.max(1) as f64;
    Ok(m)
}
