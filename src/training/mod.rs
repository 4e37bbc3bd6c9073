//! Training the pose network: the denoising objectives and their auxiliary losses
//! ([`objective`]) and the training loop with checkpoints, validation and EMA ([`train`](mod@train)).

pub mod objective;
pub mod train;

pub use train::{train, TrainConfig, TrainError, TrainReport};
