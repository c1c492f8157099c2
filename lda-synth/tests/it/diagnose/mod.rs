//! Isolation and robustness.

mod isolation;
mod robustness;
