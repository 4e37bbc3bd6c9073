//! Diffusion and flow-matching objectives, noise schedules and samplers.

pub mod denoiser;
pub mod schedule;

pub use denoiser::{Denoiser, Objective};
pub use schedule::CosineSchedule;
