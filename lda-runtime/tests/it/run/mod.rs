//! Runs: detection alarms along a run.

mod detection;
