//! Diffusion and flow-matching objectives, noise schedules and samplers.

pub mod denoiser;
pub mod objective;
pub mod sampler;
pub mod schedule;
pub mod train;

pub use denoiser::{Denoiser, ExpertMix, ExpertMixError, Objective, PosePart};
pub use schedule::CosineSchedule;
pub use train::{train, TrainConfig, TrainError, TrainReport};
