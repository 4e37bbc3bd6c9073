//! Diffusion and flow matching, the parts every sampler and trainer shares: the noise
//! schedule, the network seam ([`Denoiser`], with its objective) and the objects a sampler
//! holds fixed ([`Hold`]). The samplers are in [`crate::sampler`], training in
//! [`crate::training`].

pub mod denoiser;
pub mod hold;
pub mod schedule;

pub use denoiser::{Denoiser, ExpertMix, ExpertMixError, Objective, PosePart};
pub use hold::{Hold, HoldShapeError};
pub use schedule::CosineSchedule;

/// Pose vector length: translation (3) and the first two rotation columns (6).
pub const POSE_DIM: usize = 9;
