//! # lda-synth
//!
//! Model files, an expression language, and the numeric synthesis of diagnostic observers
//! by the logic-dynamic approach (LDA) of Filaretov, Zuev, Zhirabok and Protsenko (2017).
//!
//! The high-level entry points are [`Model::from_file`], [`Model::evaluate`] and
//! [`synth::synthesize_all`]; [`check`] compares derived observers with reference ones.
//! The lower-level pieces ([`chain`], [`nullspace`]) are public for users who want to
//! set up their own problems.
#![deny(missing_docs)]

pub mod chain;
pub mod check;
pub mod codegen;
pub mod correction;
pub mod design;
pub mod diff;
pub mod error;
pub mod expr;
pub mod feedback;
pub mod identify;
/// The observer kernel shared with generated code (`codegen/kernel.rs`, here with
/// `Real = f64`): integer powers, `sign`, `sat`, the ENO interpolation of samples, RK4, the
/// identification law and the guarded division. One implementation for the expression
/// evaluator, the generic runtime and the code `lda-macros` emits, so they agree bit for bit.
pub mod kernel {
    /// The floating-point type of this instance of the kernel.
    pub type Real = f64;
    #[inline]
    fn m_pow(a: Real, b: Real) -> Real {
        libm::pow(a, b)
    }
    include!("codegen/kernel.rs");
}
pub mod model;
pub mod nullspace;
pub mod report;
pub mod symbolic;
pub mod synth;

pub use error::{InputError, InputErrorKind, Location};
pub use model::{Evaluated, Model, Point};
pub use synth::{synthesize, synthesize_all, NoObserver, Observer, TermStatus};
