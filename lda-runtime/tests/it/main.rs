//! The integration tests of lda-runtime, one binary, a module per module of the crate (the
//! folders mirror `src/`); the zero-allocation tests are `tests/allocations.rs`, a binary
//! of their own with a counting global allocator.

mod common;

mod assess;
mod campaign;
mod observe;
mod out;
mod predict;
mod replay;
mod run;
mod sim;
