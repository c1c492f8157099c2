//! Predictions against runs of the closed loop, and at one point from a table.

mod at_point;
mod prediction;
mod quantise;
