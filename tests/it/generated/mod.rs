//! The observers `lda-macros` generates against the generic runtime: the same estimates
//! and alarms, in f64 and f32, and with nalgebra vectors.

mod detection;
mod equivalence;
mod nalgebra;
