//! Shim crate root for the fuzz targets.
//!
//! The main `rearrange` crate pulls in burn, rapier, parry and rerun, which take ~20 minutes
//! to build and are not needed to fuzz the input parsers. The parsers live in self-contained
//! modules whose only crate-internal paths are `crate::geometry`, `crate::scene` and
//! `crate::language`, so this file recreates that part of the crate-root layout and compiles
//! the real source files in place. Each module is included through its `mod.rs`, so every
//! submodule that `mod.rs` declares (`scene/ply.rs`, `language/goal.rs`, a future
//! `language/grounding.rs`, ...) comes along without changes here. If one of these modules
//! starts using another crate module (`crate::relations`, ...), add it below the same way,
//! or the fuzz build fails with "unresolved import `crate::...`".
//!
//! Nothing here is fuzz-specific: the code under test is byte-for-byte the library's.

#![allow(dead_code, unused_imports, clippy::all)]

#[path = "../../src/geometry/mod.rs"]
pub mod geometry;

#[path = "../../src/scene/mod.rs"]
pub mod scene;

#[path = "../../src/language/mod.rs"]
pub mod language;

/// `rearrange::plan::MAX_GOAL_BYTES` (src/plan/mod.rs, not compiled here: it needs the model).
/// `plan::parse_goal` rejects longer goals before they reach the language module.
pub const MAX_GOAL_BYTES: usize = 4096;
