//! How good the estimates of a run were: accuracy and detection metrics from the sampled
//! traces ([`metrics`]), and the same computed online over a replayed log in constant
//! memory ([`online_metrics`]).

pub mod metrics;
pub mod online_metrics;
