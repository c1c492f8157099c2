//! What a design tells beyond one observer: the isolation of faults by a bank of residual
//! generators ([`isolation`]), what real sensors do to each estimate ([`robustness`]), and
//! the comparison of derived observers with reference ones such as the paper's printed
//! O1–O3 ([`check`]).

pub mod check;
pub mod isolation;
pub mod robustness;
