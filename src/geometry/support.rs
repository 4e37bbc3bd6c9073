//! Horizontal support surfaces (shelf boards) in the world frame.

use serde::{Deserialize, Serialize};

/// A horizontal board an object can rest on: its top height and its xy rectangle.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Board {
    /// Height of the board's top face (z, metres).
    pub top_z: f32,
    /// Minimum x and y of the board's top face.
    pub min_xy: [f32; 2],
    /// Maximum x and y of the board's top face.
    pub max_xy: [f32; 2],
    /// Free height above the top face (to the next board or the shelf top), metres.
    pub clearance: f32,
}

impl Board {
    /// Whether the xy point lies on the board, shrunk by `margin`.
    pub fn contains_xy(&self, x: f32, y: f32, margin: f32) -> bool {
        x >= self.min_xy[0] + margin && x <= self.max_xy[0] - margin && y >= self.min_xy[1] + margin && y <= self.max_xy[1] - margin
    }
}
