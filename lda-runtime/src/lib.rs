//! # lda-runtime
//!
//! Runs identification observers designed by `lda-synth` against a simulated actuator and
//! over recorded logs. Bottom to top:
//!
//! - [`eval`]: compiled expressions and flat tapes of many at once, evaluated without
//!   allocation;
//! - [`sim`]: the plant with located `sign()` switchings, sampled sensors with noise, bias,
//!   drift, quantization, delay and saturation, and the controllers;
//! - [`observe`]: the generic observer bank beside any bank `lda-macros` generates (both
//!   `lda_kernel::ObserverBank`s);
//! - [`assess`]: accuracy and detection metrics, offline and online;
//! - [`run`]: scenario files, a run's cost and limits, the rig, the closed loop on its own
//!   thread and the run loop;
//! - [`predict`]: the robustness prediction of a sensor spec and the choice of sensors;
//! - [`out`]: the files and figures of a run, in folders replaced whole or not at all;
//! - [`replay`]: the observers over a recorded log (CSV, Parquet, MCAP);
//! - [`campaign`]: Monte Carlo campaigns of a scenario.
#![deny(missing_docs)]

pub mod assess;
pub mod campaign;
pub mod eval;
pub mod observe;
pub mod out;
pub mod predict;
pub mod replay;
pub mod run;
pub mod sim;
