//! Saving and loading weights: burnpack (`.bpk`) via burn-store, with the [`ModelConfig`] as
//! JSON next to it (same path, extension `.json`).

use super::{ModelConfig, ModelError, PoseModel};
use burn::prelude::*;
use burn::store::{ApplyResult, BurnpackStore, ModuleSnapshot, ModuleStore};
use burn::tensor::Bytes;
use std::path::{Path, PathBuf};

/// File extension of the config stored next to the weights.
pub const CONFIG_EXTENSION: &str = "json";

/// Path of the JSON config belonging to a weights file.
pub fn config_path(weights: &Path) -> PathBuf {
    weights.with_extension(CONFIG_EXTENSION)
}

/// Writes `model` to `path` (burnpack, replaced atomically) and its config next to it.
pub fn save_model(model: &PoseModel, config: &ModelConfig, path: &Path) -> Result<(), ModelError> {
    save_module_with_config(model, config, path)
}

/// Writes any module to `path` (burnpack) and a serialisable config next to it (`.json`).
pub fn save_module_with_config<M: ModuleSnapshot, C: serde::Serialize>(model: &M, config: &C, path: &Path) -> Result<(), ModelError> {
    let mut store = BurnpackStore::from_file(path).auto_extension(false).overwrite(true);
    model.save_into(&mut store).map_err(|e| ModelError::Io {
        path: path.to_path_buf(),
        source: std::io::Error::other(e.to_string()),
    })?;
    let json = serde_json::to_string_pretty(config).map_err(|e| ModelError::Config(e.to_string()))?;
    crate::scene::write_atomically(&config_path(path), json.as_bytes()).map_err(|source| ModelError::Io { path: config_path(path), source })
}

/// Reads the config stored next to a weights file.
pub fn load_config(weights: &Path) -> Result<ModelConfig, ModelError> {
    let cfg = config_path(weights);
    let text = match std::fs::read_to_string(&cfg) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Err(ModelError::MissingFile(cfg)),
        Err(source) => return Err(ModelError::Io { path: cfg, source }),
    };
    let config: ModelConfig = serde_json::from_str(&text).map_err(|e| ModelError::ConfigFile { path: cfg.clone(), reason: e.to_string() })?;
    config.validate().map_err(|e| ModelError::ConfigFile { path: cfg, reason: e.to_string() })?;
    Ok(config)
}

/// Loads burnpack weights from `path` into any `model` (architecture must match), keeping
/// saved param ids; missing, truncated and mismatched files are distinct [`ModelError`]s.
pub fn load_weights_into<M: ModuleSnapshot>(model: M, path: &Path) -> Result<M, ModelError> {
    load_weights_adding(model, path, &[])
}

/// [`load_weights_into`], except that tensors under the module paths in `added` (e.g.
/// `"wall_mlp"`) may be absent from the file and keep the model's own values: how a trained
/// model starts a fine-tune with a feature branch it did not have. Any other missing tensor is
/// still a [`ModelError::Mismatch`].
pub fn load_weights_adding<M: ModuleSnapshot>(model: M, path: &Path, added: &[&str]) -> Result<M, ModelError> {
    let bytes = match std::fs::read(path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Err(ModelError::MissingFile(path.to_path_buf())),
        Err(source) => return Err(ModelError::Io { path: path.to_path_buf(), source }),
    };
    let mut store = BurnpackStore::from_bytes(Some(Bytes::from_bytes_vec(bytes))).allow_partial(!added.is_empty());
    let (model, result) = load_catching_panics(model, &mut store).ok_or_else(|| ModelError::Corrupt { path: path.to_path_buf(), reason: "reader panicked".into() })?;
    let is_added = |tensor: &str| added.iter().any(|branch| tensor.strip_prefix(branch).is_some_and(|rest| rest.starts_with('.')));
    match result {
        Ok(applied) if applied.errors.is_empty() && applied.missing.iter().all(|(tensor, _)| is_added(tensor)) => Ok(model),
        Ok(applied) => Err(ModelError::Mismatch { path: path.to_path_buf(), reason: format!("{applied}") }),
        Err(burn::store::burn_pack::Error::ValidationError(reason)) => {
            // Shape/dtype mismatches and missing tensors mean "other architecture"; anything
            // else the validator reports (truncation, bad bytes) means a damaged file.
            let mismatch = ["ShapeMismatch", "DTypeMismatch", "Missing tensors"].iter().any(|k| reason.contains(k));
            if mismatch {
                Err(ModelError::Mismatch { path: path.to_path_buf(), reason })
            } else {
                Err(ModelError::Corrupt { path: path.to_path_buf(), reason })
            }
        }
        Err(e) => Err(ModelError::Corrupt { path: path.to_path_buf(), reason: e.to_string() }),
    }
}

/// `model.load_from(store)`, with a panic inside the reader (which materialises tensors
/// lazily, so a damaged file can panic it) caught and returned as `None`, so callers report
/// corruption instead of aborting.
pub(crate) fn load_catching_panics<M: ModuleSnapshot, S: ModuleStore>(mut model: M, store: &mut S) -> Option<(M, Result<ApplyResult, S::Error>)> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let r = model.load_from(store);
        (model, r)
    }))
    .ok()
}

/// Loads a model and its config on the default CPU device (Flex).
pub fn load_model(path: &Path) -> Result<(PoseModel, ModelConfig), ModelError> {
    load_model_on(path, &Device::flex())
}

/// Loads a model and its config on `device` (use `Device::flex().autodiff()` for guidance).
/// A path under `models/` that does not exist as given is looked up like every shipped file
/// ([`crate::shipped`]).
pub fn load_model_on(path: &Path, device: &Device) -> Result<(PoseModel, ModelConfig), ModelError> {
    let path = &crate::shipped::locate(path);
    if !path.exists() {
        return Err(ModelError::MissingFile(path.to_path_buf()));
    }
    let config = load_config(path)?;
    let model = load_weights_into(PoseModel::new(&config, device), path)?;
    Ok((model, config))
}

/// A model whose weights are the element-wise mean of several models' (a "model soup",
/// Wortsman et al. 2022): `θ = (1/M) Σ_m θ_m`. Fine-tunes of one base model tend to stay in
/// one basin of the loss, where the averaged weights can denoise as well as each or better, at
/// one network's cost (two fine-tunes averaged to a model between the two: docs/results.md). Every model must share one config (`model.json`), which the result
/// carries; tensors that are not `f32` (none in [`PoseModel`] today) must be equal and are kept.
pub fn average_weights(paths: &[PathBuf]) -> Result<(PoseModel, ModelConfig), ModelError> {
    use burn::store::burn_pack::Tensor as PackTensor;
    let (first, rest) = paths.split_first().ok_or_else(|| ModelError::Config("averaging weights needs at least one model".into()))?;
    let (mut model, config) = load_model(first)?;
    let corrupt = |path: &Path, e: burn::store::burn_pack::Error| ModelError::Corrupt { path: path.to_path_buf(), reason: e.to_string() };
    let tensors: Vec<PackTensor> = model.collect(None, None, false);
    let floats = |t: &PackTensor, path: &Path| f32_values(t).map_err(|e| corrupt(path, e));
    let is_float = |t: &PackTensor| t.dtype == burn::tensor::DType::F32;
    let mut sums: Vec<Option<Vec<f32>>> = tensors.iter().map(|t| is_float(t).then(|| floats(t, first)).transpose()).collect::<Result<_, _>>()?;
    let index: std::collections::HashMap<&str, usize> = tensors.iter().enumerate().map(|(k, t)| (t.name.as_str(), k)).collect();
    for path in rest {
        let mismatch = |reason: String| ModelError::Mismatch { path: path.clone(), reason };
        let (other, other_config) = load_model(path)?;
        if other_config != config {
            return Err(ModelError::Config(format!("{}'s config differs from {}'s; only models of one architecture and feature set can be averaged", path.display(), first.display())));
        }
        for t in other.collect(None, None, false) {
            let k = *index.get(t.name.as_str()).ok_or_else(|| mismatch(format!("tensor {} is not in {}", t.name, first.display())))?;
            match &mut sums[k] {
                Some(sum) => {
                    let values = floats(&t, path)?;
                    if values.len() != sum.len() {
                        return Err(mismatch(format!("tensor {} has {} values, not {}", t.name, values.len(), sum.len())));
                    }
                    sum.iter_mut().zip(values).for_each(|(s, v)| *s += v);
                }
                None if t.to_bytes().map_err(|e| corrupt(path, e))?[..] != tensors[k].to_bytes().map_err(|e| corrupt(first, e))?[..] => {
                    return Err(mismatch(format!("non-float tensor {} differs from {}'s", t.name, first.display())));
                }
                None => {}
            }
        }
    }
    let m = paths.len() as f32;
    let averaged: Vec<PackTensor> = tensors
        .into_iter()
        .zip(sums)
        .filter_map(|(t, sum)| sum.map(|s| PackTensor::new(t.name, t.dtype, t.shape, t.param_id, Bytes::from_elems(s.into_iter().map(|v| v / m).collect::<Vec<f32>>()))))
        .collect();
    let applied = model.apply(averaged, None, None, false);
    if !applied.errors.is_empty() || !applied.missing.is_empty() {
        return Err(ModelError::Mismatch { path: first.clone(), reason: format!("{applied}") });
    }
    Ok((model, config))
}

/// The values of an `f32` tensor of a weights file (little-endian bytes).
fn f32_values(t: &burn::store::burn_pack::Tensor) -> Result<Vec<f32>, burn::store::burn_pack::Error> {
    Ok(t.to_bytes()?.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect())
}

/// Test fixture: a seeded, untrained model of `cfg` saved as `m.bpk` (with its `model.json`)
/// in a fresh temporary folder; the folder lives as long as the returned guard.
#[cfg(test)]
pub(crate) fn tiny_model_file(cfg: &ModelConfig, seed: u64) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().expect("temporary folder");
    let path = dir.path().join("m.bpk");
    save_model(&PoseModel::seeded(cfg, &Device::flex(), seed), cfg, &path).expect("saving a tiny model");
    (dir, path)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Point;
    use crate::model::scene::tests::synthetic_clouds;
    use crate::model::{PreparedScene, SceneBatch};

    fn output(model: &PoseModel, cfg: &ModelConfig) -> Vec<f32> {
        let device = model.device();
        let (env, objs) = synthetic_clouds(2, 9);
        let refs: Vec<&[Point]> = objs.iter().map(|o| o.as_slice()).collect();
        let s = PreparedScene::new(&env, &refs, cfg, 3).unwrap();
        let batch = SceneBatch::new(&[&s], &[&[true, false]], cfg, &device).unwrap();
        let x = Tensor::<3>::from_data(TensorData::new((0..18).map(|i| i as f32 * 0.05).collect::<Vec<f32>>(), [1, 2, 9]), &device);
        model.denoise(&model.encode(&batch), x, Tensor::from_floats([0.3], &device)).into_data().iter::<f32>().collect()
    }

    #[test]
    fn save_load_round_trip_gives_identical_outputs() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.bpk");
        let cfg = ModelConfig::tiny();
        let device = Device::flex();
        device.seed(4);
        let model = PoseModel::new(&cfg, &device);
        save_model(&model, &cfg, &path).unwrap();
        save_model(&model, &cfg, &path).unwrap(); // overwriting is allowed
        let (loaded, lcfg) = load_model(&path).unwrap();
        assert_eq!(lcfg, cfg);
        assert_eq!(output(&model, &cfg), output(&loaded, &cfg));
    }

    #[test]
    fn missing_truncated_and_mismatched_files_are_typed_errors() {
        let dir = tempfile::tempdir().unwrap();
        let cfg = ModelConfig::tiny();
        let device = Device::flex();
        let model = PoseModel::new(&cfg, &device);
        let path = dir.path().join("m.bpk");
        assert!(matches!(load_model(&path), Err(ModelError::MissingFile(_))));
        save_model(&model, &cfg, &path).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        // truncated: half the file, then only a few header bytes, then empty
        for len in [bytes.len() / 2, bytes.len() - 3, 5, 0] {
            std::fs::write(&path, &bytes[..len]).unwrap();
            let err = load_model(&path).unwrap_err();
            assert!(matches!(err, ModelError::Corrupt { .. }), "len {len}: {err}");
        }
        std::fs::write(&path, &bytes).unwrap();
        // mismatched: the config now claims a wider model
        let wide = ModelConfig { d_model: 64, ..cfg.clone() };
        std::fs::write(config_path(&path), serde_json::to_string(&wide).unwrap()).unwrap();
        let err = load_model(&path).unwrap_err();
        assert!(matches!(err, ModelError::Mismatch { .. }), "{err}");
        // broken config
        std::fs::write(config_path(&path), "{ not json").unwrap();
        assert!(matches!(load_model(&path), Err(ModelError::ConfigFile { .. })));
        std::fs::remove_file(config_path(&path)).unwrap();
        assert!(matches!(load_model(&path), Err(ModelError::MissingFile(_))));
    }

    #[test]
    fn averaged_weights_are_the_mean_of_each_tensor_and_need_one_config() {
        let cfg = ModelConfig::tiny();
        let (_a, a) = tiny_model_file(&cfg, 1);
        let (_b, b) = tiny_model_file(&cfg, 2);
        let values = |m: &PoseModel| -> Vec<Vec<f32>> {
            m.collect(None, None, false).iter().map(|t| f32_values(t).unwrap()).collect()
        };
        let (ma, mb) = (load_model(&a).unwrap().0, load_model(&b).unwrap().0);
        let (mean, mean_cfg) = average_weights(&[a.clone(), b.clone()]).unwrap();
        assert_eq!(mean_cfg, cfg);
        let (va, vb, vm) = (values(&ma), values(&mb), values(&mean));
        assert_eq!(vm.len(), va.len());
        let mut differing = 0;
        for ((x, y), z) in va.iter().zip(&vb).zip(&vm) {
            for ((x, y), z) in x.iter().zip(y).zip(z) {
                assert!((z - 0.5 * (x + y)).abs() <= 1e-6 * (1.0 + x.abs() + y.abs()), "{z} is not the mean of {x} and {y}");
                differing += (x != y) as usize;
            }
        }
        assert!(differing > 100, "two seeds should give different weights ({differing} differ)");
        // A model averaged with itself is itself.
        let (same, _) = average_weights(&[a.clone(), a.clone()]).unwrap();
        assert_eq!(output(&same, &cfg), output(&ma, &cfg));
        // Another architecture is refused, as is an empty list.
        let (_c, c) = tiny_model_file(&cfg.clone().with_inputs(|i| i.pair_features = !cfg.inputs.pair_features), 3);
        assert!(matches!(average_weights(&[a, c]), Err(ModelError::Config(_))));
        assert!(matches!(average_weights(&[]), Err(ModelError::Config(_))));
    }
}
