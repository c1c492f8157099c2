//! The synthesis: numeric, decomposed, in closed form, corrected, on the paper's servo, the
//! model library and planted random systems.

mod closed;
mod correction;
mod decompose;
mod library;
mod paper_observers;
mod planted;
mod residual_check;
mod scaling;
