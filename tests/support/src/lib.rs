//! What the tests, benches and tools of every crate of the workspace share, in one place
//! (no `#[path]` includes across crates).
//!
//! - [`layers`]: the module layers of every crate and the cycles among them (the
//!   architecture test and `cargo run --example layers`);
//! - [`servos`], [`sparse`]: model files built in code — servos side by side, random sparse
//!   models of any size;
//! - [`rng`]: the deterministic generator of the tests' random points;
//! - [`trajectory`]: a smooth servo trajectory with speed reversals, to step observers on
//!   without a plant;
//! - [`counting`]: a counting allocator for the zero-allocation tests (each such test binary
//!   installs it as its global allocator);
//! - `generated` (feature `banks`): the servo's observers as `lda_macros::observers!` emits
//!   them, compiled once for every test and bench that steps them;
//! - `logs` and `mcap_log` (feature `logs`): servo logs of any length as CSV, Parquet and
//!   MCAP;
//! - `fuzz` (feature `fuzz`): the fuzzers' generators, mutations, corpus and harness.
#![deny(missing_docs)]

pub mod counting;
#[cfg(feature = "fuzz")]
pub mod fuzz;
#[cfg(feature = "banks")]
pub mod generated;
pub mod layers;
#[cfg(feature = "logs")]
pub mod logs;
#[cfg(feature = "logs")]
pub mod mcap_log;
pub mod rng;
pub mod servos;
pub mod sparse;
pub mod trajectory;

use std::path::PathBuf;

/// The workspace's root folder (where `models/` is).
pub fn workspace() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
}
