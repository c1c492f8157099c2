//! The expression language of model files: parsing, evaluation and printing ([`expr`]),
//! symbolic derivatives ([`diff`]) and the angle-addition rewriting of sines and cosines
//! for evaluation ([`trig`]).

pub mod diff;
pub mod expr;
pub mod trig;
