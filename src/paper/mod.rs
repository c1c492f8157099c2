//! The section-5 study of `lda paper` and its report: what it runs ([`study`]: both
//! scenarios by the runtime and the generated observers, a sample-rate sweep, the sensor
//! sets, [`real_sensors`] and [`drift_free`]), the generated observers' runs against the
//! runtime's ([`comparison`]), and `report.md` written from all of it ([`markdown`]).

pub mod comparison;
pub mod drift_free;
pub mod markdown;
pub mod real_sensors;
pub mod study;
