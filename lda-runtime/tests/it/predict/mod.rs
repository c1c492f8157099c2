//! Predictions against runs of the closed loop.

mod prediction;
