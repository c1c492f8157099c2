//! Synthesis: the least-order diagnostic observer of every fault, numerically (eq. 6–8) and
//! in closed form, with the Φ̇x correction of time-varying coefficients.
//!
//! - [`search`]: the numeric synthesis of one observer on a whole model (the null spaces of
//!   the chain and decoupling equations, the logic-dynamic condition), its result types and
//!   the checks of eq. 8;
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
pub mod search;
pub mod system;

pub use decompose::{closed_forms, closed_forms_within, synthesize, synthesize_all};
pub use search::*;
pub use system::SymSystem;
