//! The integration tests of lda-synth, one binary, a module per module of the crate (the
//! folders mirror `src/`): expected values are computed another way — the paper's formulas,
//! hand derivations, random points, a second implementation.

mod common;

#[cfg(feature = "codegen")]
mod codegen;
mod design;
mod diagnose;
mod lang;
mod synth;
