//! Saving and loading weights: burnpack (`.bpk`) via burn-store, with the [`ModelConfig`] as
//! JSON next to it (same path, extension `.json`).

use super::{ModelConfig, ModelError, PoseModel};
use burn::prelude::*;
use burn::store::{ApplyResult, BurnpackStore, ModuleSnapshot, ModuleStore};
use burn::tensor::Bytes;
use std::path::{Path, PathBuf};

/// File extension of weight files.
pub const WEIGHTS_EXTENSION: &str = "bpk";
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
pub fn load_model_on(path: &Path, device: &Device) -> Result<(PoseModel, ModelConfig), ModelError> {
    if !path.exists() {
        return Err(ModelError::MissingFile(path.to_path_buf()));
    }
    let config = load_config(path)?;
    let model = load_weights_into(PoseModel::new(&config, device), path)?;
    Ok((model, config))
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
}
