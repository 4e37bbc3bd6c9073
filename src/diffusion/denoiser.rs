//! The network interface the samplers and guidance see: any model that, given noisy poses
//! of a batch of candidate arrangements of one scene, predicts noise (DDPM) or velocity (flow).
//!
//! Shapes: `x_t` is `[B, N, 9]` (B candidates, N objects, normalised 9-D poses), `level` is `[B]`
//! (DDPM: the integer step `t` in `1..=T` as a float; flow: `t ∈ [0, 1]`). The scene (shape and
//! environment encodings, moved/fixed mask) is bound into the implementor once per scene.
//! When `x_t` is tracked by autodiff, the prediction is differentiable with respect to it.

use burn::tensor::Tensor;
use thiserror::Error;

/// What the network predicts.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Objective {
    /// Noise prediction with a discrete cosine schedule of `T` steps.
    Ddpm,
    /// Rectified-flow velocity `v = eps - x0`, continuous `t ∈ [0, 1]`.
    Flow,
}

/// A denoising network bound to one scene.
pub trait Denoiser {
    /// Noise (DDPM) or velocity (flow) for noisy poses `x_t` `[B, N, 9]` at `level` `[B]`.
    fn predict(&self, x_t: Tensor<3>, level: Tensor<1>) -> Tensor<3>;
    /// Which objective the network was trained with.
    fn objective(&self) -> Objective;
    /// DDPM's number of training steps T (ignored for flow).
    fn train_steps(&self) -> usize;
}

/// A borrowed denoiser is one too (so a caller can hold either a model or a mix of models).
impl<D: Denoiser + ?Sized> Denoiser for &D {
    fn predict(&self, x_t: Tensor<3>, level: Tensor<1>) -> Tensor<3> {
        (**self).predict(x_t, level)
    }
    fn objective(&self) -> Objective {
        (**self).objective()
    }
    fn train_steps(&self) -> usize {
        (**self).train_steps()
    }
}

/// Why two denoisers cannot be mixed ([`ExpertMix::new`]).
#[derive(Debug, Error, PartialEq)]
pub enum ExpertMixError {
    /// The two networks predict different things.
    #[error("the expert's objective is {expert:?} but the base model's is {base:?}")]
    Objective { base: Objective, expert: Objective },
    /// The two DDPM networks were trained with different T, so a level means different noise.
    #[error("the expert was trained with DDPM T = {expert} but the base model with T = {base}")]
    TrainSteps { base: usize, expert: usize },
    /// The split is not a unit level.
    #[error("the expert's highest level {0} is not in [0, 1]")]
    Level(f64),
}

/// Two denoisers of one scene, objective and schedule, mixed by noise level and pose part:
/// `expert` predicts `part` of the pose where the unit level `t / T` (flow: `t`) is at most
/// `below`, and `base` everything else (with `part` = all and a low `below`, an ensemble of
/// level experts as in eDiff-I).
///
/// Both networks estimate the same quantity, `E[ε | x_t]` (flow: `E[v | x_t]`), so taking each
/// component from whichever estimates it better keeps the sampler's process; one network can
/// be better at which face is down and another at the last millimetres of height. The samplers
/// only ever see one [`Denoiser`].
pub struct ExpertMix<'a> {
    base: &'a dyn Denoiser,
    expert: &'a dyn Denoiser,
    below: f64,
    part: PosePart,
}

/// Which components of the 9-D pose an expert predicts ([`ExpertMix::with_part`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum PosePart {
    /// All nine.
    #[default]
    All,
    /// The translation, components 0-2.
    Translation,
    /// The two rotation columns, components 3-8.
    Rotation,
}

impl PosePart {
    /// Whether pose component `d` (0-8) belongs to this part.
    pub fn contains(self, d: usize) -> bool {
        match self {
            PosePart::All => true,
            PosePart::Translation => d < 3,
            PosePart::Rotation => d >= 3,
        }
    }
}

impl<'a> ExpertMix<'a> {
    /// `expert` predicts the whole pose at unit levels up to `below`; the two must share
    /// objective and (DDPM) T.
    pub fn new(base: &'a dyn Denoiser, expert: &'a dyn Denoiser, below: f64) -> Result<ExpertMix<'a>, ExpertMixError> {
        if base.objective() != expert.objective() {
            return Err(ExpertMixError::Objective { base: base.objective(), expert: expert.objective() });
        }
        if base.objective() == Objective::Ddpm && base.train_steps() != expert.train_steps() {
            return Err(ExpertMixError::TrainSteps { base: base.train_steps(), expert: expert.train_steps() });
        }
        if !(0.0..=1.0).contains(&below) {
            return Err(ExpertMixError::Level(below));
        }
        Ok(ExpertMix { base, expert, below, part: PosePart::All })
    }

    /// The same mix with the expert predicting only `part` of the pose.
    pub fn with_part(self, part: PosePart) -> ExpertMix<'a> {
        ExpertMix { part, ..self }
    }

    /// Unit level of a raw `level` value (DDPM: `t / T`; flow: `t`).
    fn unit(&self, level: f32) -> f64 {
        match self.base.objective() {
            Objective::Ddpm => level as f64 / self.base.train_steps().max(1) as f64,
            Objective::Flow => level as f64,
        }
    }
}

impl Denoiser for ExpertMix<'_> {
    fn predict(&self, x_t: Tensor<3>, level: Tensor<1>) -> Tensor<3> {
        let levels: Vec<f32> = level.clone().into_data().iter::<f32>().collect();
        let expert_rows: Vec<bool> = levels.iter().map(|&l| self.unit(l) <= self.below).collect();
        if !expert_rows.iter().any(|&e| e) {
            return self.base.predict(x_t, level);
        }
        if self.part == PosePart::All && expert_rows.iter().all(|&e| e) {
            return self.expert.predict(x_t, level);
        }
        // Mixed rows or a part: both networks, the expert's where row and component are its.
        let [b, n, d] = x_t.dims();
        let mask: Vec<f32> = expert_rows.iter().flat_map(|&e| (0..d).map(move |c| (e && self.part.contains(c)) as u8 as f32)).collect();
        let mask = Tensor::<3>::from_data(burn::tensor::TensorData::new(mask, [b, 1, d]), &x_t.device()).expand([b, n, d]);
        let from_expert = self.expert.predict(x_t.clone(), level.clone());
        let from_base = self.base.predict(x_t, level);
        from_expert * mask.clone() + from_base * mask.neg().add_scalar(1.0)
    }

    fn objective(&self) -> Objective {
        self.base.objective()
    }

    fn train_steps(&self) -> usize {
        self.base.train_steps()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::{Device, TensorData};

    /// A denoiser that predicts the constant `value` everywhere.
    struct Constant {
        value: f32,
        objective: Objective,
        steps: usize,
    }

    impl Denoiser for Constant {
        fn predict(&self, x_t: Tensor<3>, _level: Tensor<1>) -> Tensor<3> {
            x_t.zeros_like().add_scalar(self.value)
        }
        fn objective(&self) -> Objective {
            self.objective
        }
        fn train_steps(&self) -> usize {
            self.steps
        }
    }

    fn rows(t: Tensor<3>) -> Vec<f32> {
        let [b, n, d] = t.dims();
        let v: Vec<f32> = t.into_data().iter::<f32>().collect();
        (0..b).map(|i| v[i * n * d]).collect()
    }

    #[test]
    fn each_expert_predicts_on_its_own_levels() {
        let device = Device::flex();
        let (base, expert) = (Constant { value: 1.0, objective: Objective::Ddpm, steps: 100 }, Constant { value: 2.0, objective: Objective::Ddpm, steps: 100 });
        let split = ExpertMix::new(&base, &expert, 0.1).unwrap();
        let x = Tensor::<3>::zeros([4, 2, 9], &device);
        // t = 10 is unit level 0.1, the highest the expert takes.
        let levels = Tensor::<1>::from_data(TensorData::new(vec![100.0f32, 11.0, 10.0, 1.0], [4]), &device);
        assert_eq!(rows(split.predict(x.clone(), levels)), vec![1.0, 1.0, 2.0, 2.0]);
        let all_low = Tensor::<1>::full([4], 3.0, &device);
        assert_eq!(rows(split.predict(x, all_low)), vec![2.0; 4]);
    }

    #[test]
    fn a_part_expert_predicts_only_its_components() {
        let device = Device::flex();
        let (base, expert) = (Constant { value: 1.0, objective: Objective::Ddpm, steps: 100 }, Constant { value: 2.0, objective: Objective::Ddpm, steps: 100 });
        let x = Tensor::<3>::zeros([2, 3, 9], &device);
        let levels = Tensor::<1>::from_data(TensorData::new(vec![50.0f32, 5.0], [2]), &device);
        for (part, expert_dims) in [(PosePart::Translation, 0..3), (PosePart::Rotation, 3..9)] {
            let split = ExpertMix::new(&base, &expert, 0.1).unwrap().with_part(part);
            let out: Vec<f32> = split.predict(x.clone(), levels.clone()).into_data().iter::<f32>().collect();
            for (i, v) in out.iter().enumerate() {
                let (row, dim) = (i / 27, i % 9);
                let expected = if row == 1 && expert_dims.contains(&dim) { 2.0 } else { 1.0 };
                assert_eq!(*v, expected, "row {row} component {dim} under {part:?}");
            }
        }
    }

    #[test]
    fn experts_must_share_objective_steps_and_a_unit_split() {
        let ddpm = |steps| Constant { value: 0.0, objective: Objective::Ddpm, steps };
        let flow = Constant { value: 0.0, objective: Objective::Flow, steps: 0 };
        let (a, b) = (ddpm(100), ddpm(1000));
        assert_eq!(ExpertMix::new(&a, &flow, 0.1).err(), Some(ExpertMixError::Objective { base: Objective::Ddpm, expert: Objective::Flow }));
        assert_eq!(ExpertMix::new(&a, &b, 0.1).err(), Some(ExpertMixError::TrainSteps { base: 100, expert: 1000 }));
        assert_eq!(ExpertMix::new(&a, &a, 1.5).err(), Some(ExpertMixError::Level(1.5)));
        let f2 = Constant { value: 0.0, objective: Objective::Flow, steps: 7 };
        assert!(ExpertMix::new(&flow, &f2, 0.0).is_ok(), "flow models need no common T");
    }
}
