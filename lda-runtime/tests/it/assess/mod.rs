//! Accuracy and detection metrics, batch and online.

mod metrics;
mod online_metrics;
