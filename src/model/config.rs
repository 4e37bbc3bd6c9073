//! Architecture and input-size configuration of the pose model (saved as JSON next to weights).

use super::ModelError;
use crate::diffusion::Objective;
use serde::{Deserialize, Serialize};

/// Default DDPM number of steps T.
pub const DEFAULT_TRAIN_STEPS: usize = 100;

/// Architecture, input sizes and training objective of a [`super::PoseModel`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, remote = "Self")]
pub struct ModelConfig {
    /// What the network predicts (DDPM noise or flow velocity).
    pub objective: Objective,
    /// DDPM's number of steps T (levels `1..=T`); unused by flow.
    pub train_steps: usize,
    /// Token width of the object-set transformer.
    pub d_model: usize,
    /// Number of transformer blocks (self-attention + cross-attention + FFN each).
    pub layers: usize,
    /// Attention heads (must divide `d_model`).
    pub heads: usize,
    /// Hidden width of each block's feed-forward network.
    pub ffn_hidden: usize,
    /// Widths of the object PointNet's shared MLP (last entry = shape feature size).
    pub shape_widths: Vec<usize>,
    /// Points per object cloud after farthest-point subsampling.
    pub points_per_object: usize,
    /// Environment points kept (random subset) before patching.
    pub env_points: usize,
    /// Number of environment patch tokens (FPS centres).
    pub env_patches: usize,
    /// Neighbours per environment patch.
    pub patch_size: usize,
    /// Widths of the patch mini-PointNet (last entry = local feature size).
    pub patch_widths: Vec<usize>,
    /// Sinusoidal frequencies of the time embedding (embedding size is twice this).
    pub time_frequencies: usize,
    /// What the object tokens read besides their clouds and noisy poses (in `model.json`,
    /// these fields sit beside the others).
    #[serde(flatten)]
    pub inputs: InputFeatures,
    /// Fields no version of the configuration has, collected so that deserialising refuses
    /// them: a misspelt switch must not load as "off". Always empty in a loaded config.
    #[serde(flatten, skip_serializing)]
    pub unknown: std::collections::BTreeMap<String, serde_json::Value>,
}

impl Serialize for ModelConfig {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        ModelConfig::serialize(self, serializer)
    }
}

impl<'de> Deserialize<'de> for ModelConfig {
    /// The derived reading, refusing fields no version has (the switches of [`InputFeatures`]
    /// are flattened beside the others, where serde's own check cannot see them).
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let config = ModelConfig::deserialize(deserializer)?;
        match config.unknown.keys().next() {
            Some(name) => Err(serde::de::Error::custom(format!("unknown field `{name}` in the model configuration"))),
            None => Ok(config),
        }
    }
}

/// The scene features each object token is conditioned on besides its cloud and noisy pose.
/// Every switch is off in files written before it existed, so older weights keep loading.
#[derive(Clone, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct InputFeatures {
    /// Feed each object token its gaps to the shelf's boards (see
    /// [`super::network::support_features`]). Files written before this field existed load
    /// with `false`, so older weights keep working.
    pub support_features: bool,
    /// Feed each object token its box gaps to every other object (see
    /// [`super::network::pair_features`]). Files written before this field existed load with
    /// `false`.
    pub pair_features: bool,
    /// Read the board-gap (and pair-gap) features' object extents from each object's
    /// completed shape ([`super::PreparedScene::completed_points`]: its collision proxy,
    /// which reaches the unseen back) instead of its seen points, so that an object turned
    /// onto a side the camera never saw still knows how far it reaches. Files written before
    /// this field existed load with `false`.
    pub completed_extents: bool,
    /// Read each object's cloud and pose in its footprint frame
    /// ([`crate::geometry::footprint::footprint_yaw`]): the shape encoder sees the cloud
    /// turned by `−ψ` about z, and the pose token and output use the rotation `R·R_z(ψ)`
    /// instead of `R` (a fixed orthogonal mix of the two rotation columns, undone on the
    /// output; see [`super::network`]). A box then leaves one face for another by a quarter
    /// turn, whatever yaw it was observed at. Files written before this field existed load
    /// with `false`.
    pub footprint_frames: bool,
    /// Feed each object token its box's gaps to the shelf's back and side walls under the
    /// noisy pose (see [`super::network::wall_features`]), the walls found in the environment
    /// cloud ([`super::scene::wall_faces`]). Files written before this field existed load
    /// with `false`.
    pub wall_features: bool,
    /// Segment labels the object tokens are conditioned on: each object token gets
    /// `MLP_l(onehot(l))`, `l` its label's index here or, for any other label,
    /// `labels.len()` ("unknown"; see [`super::network`]). Empty (the default, and what files
    /// written before this field existed load with): no label conditioning. Whether an object
    /// may rest upside down is a property of what it is, which a partial cloud shows poorly
    /// (docs/results.md: the prior flips a banana in 3 of 10 samples, though no
    /// banana in the data lies so).
    pub labels: Vec<String>,
}

impl Default for ModelConfig {
    fn default() -> Self {
        ModelConfig {
            objective: Objective::Ddpm,
            train_steps: DEFAULT_TRAIN_STEPS,
            d_model: 128,
            layers: 4,
            heads: 4,
            ffn_hidden: 256,
            shape_widths: vec![64, 128, 256],
            points_per_object: 256,
            env_points: 2048,
            env_patches: 32,
            patch_size: 32,
            patch_widths: vec![64, 128],
            time_frequencies: 32,
            inputs: InputFeatures { support_features: true, ..InputFeatures::default() },
            unknown: Default::default(),
        }
    }
}

impl ModelConfig {
    /// A very small configuration for unit tests (runs in milliseconds).
    pub fn tiny() -> ModelConfig {
        ModelConfig {
            d_model: 32,
            layers: 2,
            heads: 2,
            ffn_hidden: 64,
            shape_widths: vec![16, 32],
            points_per_object: 32,
            env_points: 256,
            env_patches: 8,
            patch_size: 8,
            patch_widths: vec![16, 32],
            time_frequencies: 8,
            ..ModelConfig::default()
        }
    }

    /// This configuration with its inputs changed by `change`, e.g.
    /// `ModelConfig::tiny().with_inputs(|i| i.wall_features = true)`.
    pub fn with_inputs(mut self, change: impl FnOnce(&mut InputFeatures)) -> ModelConfig {
        change(&mut self.inputs);
        self
    }

    /// Checks that every size is usable; names the offending field.
    pub fn validate(&self) -> Result<(), ModelError> {
        let positive = [
            ("d_model", self.d_model),
            ("layers", self.layers),
            ("heads", self.heads),
            ("ffn_hidden", self.ffn_hidden),
            ("points_per_object", self.points_per_object),
            ("env_points", self.env_points),
            ("env_patches", self.env_patches),
            ("patch_size", self.patch_size),
            ("time_frequencies", self.time_frequencies),
        ];
        for (name, v) in positive {
            if v == 0 {
                return Err(ModelError::Config(format!("`{name}` must be positive")));
            }
        }
        if self.d_model % self.heads != 0 {
            return Err(ModelError::Config(format!("`heads` ({}) must divide `d_model` ({})", self.heads, self.d_model)));
        }
        if self.shape_widths.is_empty() || self.shape_widths.contains(&0) {
            return Err(ModelError::Config("`shape_widths` must be non-empty and positive".into()));
        }
        if self.patch_widths.is_empty() || self.patch_widths.contains(&0) {
            return Err(ModelError::Config("`patch_widths` must be non-empty and positive".into()));
        }
        let mut sorted: Vec<&String> = self.inputs.labels.iter().collect();
        sorted.sort();
        if sorted.iter().any(|l| l.is_empty()) || sorted.windows(2).any(|w| w[0] == w[1]) {
            return Err(ModelError::Config("`labels` must be distinct and non-empty".into()));
        }
        if self.objective == Objective::Ddpm && self.train_steps == 0 {
            return Err(ModelError::Config("`train_steps` must be positive for DDPM".into()));
        }
        Ok(())
    }

    /// Index of `label` in [`InputFeatures::labels`](crate::model::InputFeatures::labels), or `labels.len()` (the "unknown" slot) for any
    /// other label. A label numbered apart from others of its kind (`mug_2`, as scenes name a
    /// second mug) reads as its kind when only that is known.
    pub fn label_slot(&self, label: &str) -> usize {
        let position = |l: &str| self.inputs.labels.iter().position(|known| known == l);
        crate::catalog::label_lookups(label).find_map(position).unwrap_or(self.inputs.labels.len())
    }

    /// Network time input in `[0, 1]` from a denoiser level: DDPM `t / T`, flow `t` itself.
    pub fn level_to_unit(&self, level: f64) -> f64 {
        match self.objective {
            Objective::Ddpm => level / self.train_steps.max(1) as f64,
            Objective::Flow => level,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_input_switches_sit_flat_in_model_json_and_unknown_fields_are_refused_on_reading() {
        let cfg = ModelConfig::tiny().with_inputs(|i| i.wall_features = true);
        let json = serde_json::to_value(&cfg).unwrap();
        assert_eq!(json["wall_features"], true, "{json}");
        assert!(json.get("inputs").is_none() && json.get("unknown").is_none(), "{json}");
        let back: ModelConfig = serde_json::from_value(json.clone()).unwrap();
        assert_eq!(back, cfg);
        back.validate().unwrap();
        let mut typo = json;
        typo["wall_feature"] = serde_json::Value::Bool(true);
        let e = serde_json::from_value::<ModelConfig>(typo).unwrap_err();
        assert!(e.to_string().contains("wall_feature"), "{e}");
    }

    #[test]
    fn files_written_before_a_switch_existed_load_with_it_off() {
        // A model.json written before the pair, completed-extent, footprint and wall switches
        // existed lacks those fields.
        let text = r#"{"objective": "Ddpm", "train_steps": 100, "d_model": 128, "layers": 4, "heads": 4, "ffn_hidden": 256,
            "shape_widths": [64, 128, 256], "points_per_object": 256, "env_points": 2048, "env_patches": 32,
            "patch_size": 32, "patch_widths": [64, 128], "time_frequencies": 32, "support_features": true}"#;
        let config: ModelConfig = serde_json::from_str(&text).unwrap();
        assert!(config.inputs.support_features && !config.inputs.pair_features && !config.inputs.completed_extents && !config.inputs.footprint_frames && !config.inputs.wall_features);
        assert!(config.inputs.labels.is_empty(), "and without label conditioning");
        assert!(serde_json::from_str::<ModelConfig>(r#"{"footprint_frame": true}"#).is_err(), "a misspelt switch is an error, not ignored");
    }

    #[test]
    fn labels_must_be_distinct_and_non_empty_and_others_read_unknown() {
        let config = ModelConfig::tiny().with_inputs(|i| i.labels = vec!["banana".into(), "mug".into()]);
        assert!(config.validate().is_ok());
        assert_eq!((config.label_slot("mug"), config.label_slot("Mug"), config.label_slot("")), (1, 2, 2));
        assert_eq!((config.label_slot("mug_2"), config.label_slot("mug_"), config.label_slot("mug_x2")), (1, 2, 2), "a second mug is a mug");
        for labels in [vec!["mug", "mug"], vec!["mug", ""]] {
            let bad = ModelConfig::tiny().with_inputs(|i| i.labels = labels.iter().map(|l| l.to_string()).collect());
            assert!(matches!(bad.validate(), Err(ModelError::Config(m)) if m.contains("labels")), "{labels:?}");
        }
    }
}
