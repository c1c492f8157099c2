//! # lda-runtime
//!
//! Runs identification observers designed by `lda-synth` against a simulated actuator:
//! compiled expressions ([`eval`]), the plant ([`plant`]), the servo controller
//! ([`controller`]), sampled sensors ([`sensors`]), the generic observer ([`observer`]), observer banks, generic or generated ([`bank`]),
//! scenario files ([`scenario`]), the run loop ([`simulate`]), accuracy metrics
//! ([`metrics`]), figures ([`plot`]) and the files of a run ([`output`]).
#![deny(missing_docs)]

pub mod bank;
pub mod controller;
pub mod eval;
pub mod metrics;
pub mod observer;
pub mod output;
pub mod plant;
pub mod plot;
pub mod scenario;
pub mod sensors;
pub mod simulate;
