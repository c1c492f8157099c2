//! The observers that run on samples: the generic runtime bank of any design
//! ([`observer`]), the banks a run steps, generic or generated, each with its variant
//! ([`bank`]), and, with the feature `nalgebra`, banks fed with `DVector`s (`vectors`).

pub mod bank;
pub mod observer;
#[cfg(feature = "nalgebra")]
pub mod vectors;
