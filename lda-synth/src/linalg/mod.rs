//! Numerical linear algebra (faer): rank, null spaces and pseudo-inverses decided on
//! equilibrated matrices ([`nullspace`]), and the LDA chain as linear maps of its unknowns
//! ([`chain`]).

pub mod chain;
pub mod nullspace;
