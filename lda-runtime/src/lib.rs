//! # lda-runtime
//!
//! Runs identification observers designed by `lda-synth` against a simulated actuator:
//! compiled expressions ([`eval`]) and flat tapes of many at once ([`tape`]), the plant
//! ([`plant`]) and its wiring to the observers' model where the two differ ([`rig`]),
//! controllers ([`controller`]: the joint servo of section 5 in [`servo`], open-loop and
//! expression controllers for any model in [`expressions`]), sampled sensors with noise,
//! bias, drift, quantization, delay and saturation ([`sensors`]), the generic observers
//! ([`observer`]) beside any bank `lda-macros` generates ([`bank`]: both implement
//! `lda_kernel::ObserverBank`), scenario files ([`scenario`]), what a run may cost
//! ([`budget`]), the run loop ([`simulate`]) with plant, sensors and controller on their own
//! thread ([`closed_loop`]) and what it records ([`trace`]), accuracy metrics ([`metrics`],
//! online over a replayed log in [`online_metrics`]),
//! and the files of a run ([`output`]) with their figures (`plot`, feature `plot`, on by
//! default), in folders replaced whole or not at all ([`staging`]). With the feature
//! `nalgebra`, banks take and give `DVector`s (`vectors`).
#![deny(missing_docs)]

pub mod bank;
pub mod budget;
pub mod campaign;
pub mod closed_loop;
pub mod controller;
pub mod eval;
pub mod expressions;
pub mod metrics;
pub mod observer;
pub mod online_metrics;
pub mod output;
pub mod plant;
#[cfg(feature = "plot")]
pub mod plot;
pub mod prediction;
pub mod replay;
pub mod rig;
pub mod scenario;
pub mod sensor_sets;
pub mod sensors;
pub mod servo;
pub mod simulate;
pub mod staging;
pub mod tape;
pub mod trace;
#[cfg(feature = "nalgebra")]
pub mod vectors;
