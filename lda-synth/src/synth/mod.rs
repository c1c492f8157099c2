//! Synthesis: the least-order diagnostic observer of every fault, numerically (eq. 6–8) and
//! in closed form, with the Φ̇x correction of time-varying coefficients.
//!
//! - [`search`]: the numeric synthesis of one observer on a whole model (the null spaces of
//!   the chain and decoupling equations, the logic-dynamic condition), the null vectors it
//!   picks cleaned of rounding (`polish.rs`);
//! - [`observer`]: its result and spec types: the observer, what it must do, why there is none;
//! - [`verify`]: the checks of eq. 8 and the reconstruction of states from $(x^{\ast}, y)$;
//! - [`decompose`]: every fault on its independent part of the model
//!   ([`crate::model::parts`]), numerically, in closed form and corrected;
//! - [`system`], [`closed`]: the model over $\mathbb{Q}(\text{atoms})$ and the exact
//!   solution of the same equations with the numeric structure;
//! - [`correction`]: the Φ̇x term in closed form;
//! - [`explain`]: why a fault has no observer, in conditions one can act on.

pub mod closed;
pub mod correction;
pub mod decompose;
pub mod explain;
pub mod observer;
mod polish;
pub mod search;
pub mod system;
pub mod verify;

pub use decompose::{
    closed_forms, closed_forms_within, synthesize, synthesize_all, synthesize_spec,
};
pub use observer::{
    bstar, Attempt, Conditioning, Eq8Residual, NoObserver, Observer, Reconstruction, Spec, Term,
    TermStatus, Tolerances, Why, EQ8_RTOL, ZERO_RTOL,
};
pub use search::synthesize_whole;
pub use system::SymSystem;
pub use verify::{eq8_residuals, reconstruct};
