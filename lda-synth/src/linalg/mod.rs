//! Numerical linear algebra (faer): rank, null spaces and pseudo-inverses decided on
//! equilibrated matrices ([`nullspace`]), the LDA chain as linear maps of its unknowns
//! ([`chain`]), and the matrix exponential and discrete Lyapunov equation
//! ([`matrix_functions`]).

pub mod chain;
pub mod matrix_functions;
pub mod nullspace;
