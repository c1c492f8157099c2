//! # lda-runtime
//!
//! Runs identification observers designed by `lda-synth` against a simulated actuator:
//! compiled expressions ([`eval`]) and flat tapes of many at once ([`tape`]), the plant
//! ([`plant`]), controllers ([`controller`], the joint servo of section 5 in [`servo`]),
//! sampled sensors ([`sensors`]), the generic observers ([`observer`]) beside any bank
//! `lda-macros` generates ([`bank`]: both implement `lda_kernel::ObserverBank`), scenario
//! files ([`scenario`]), what a run may cost ([`budget`]), the run loop ([`simulate`]) and
//! what it records ([`trace`]), accuracy metrics ([`metrics`]), and the files of a run
//! ([`output`]) with their figures (`plot`, feature `plot`, on by default), in folders
//! replaced whole or not at all ([`staging`]). With the feature `nalgebra`, banks take and
//! give `DVector`s (`vectors`).
#![deny(missing_docs)]

pub mod bank;
pub mod budget;
pub mod controller;
pub mod eval;
pub mod metrics;
pub mod observer;
pub mod output;
pub mod plant;
#[cfg(feature = "plot")]
pub mod plot;
pub mod scenario;
pub mod sensors;
pub mod servo;
pub mod simulate;
pub mod staging;
pub mod tape;
pub mod trace;
#[cfg(feature = "nalgebra")]
pub mod vectors;
