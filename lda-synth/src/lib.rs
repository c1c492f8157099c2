//! # lda-synth
//!
//! Model files, an expression language, and the synthesis of diagnostic observers by the
//! logic-dynamic approach (LDA) of Filaretov, Zuev, Zhirabok and Protsenko (2017): for every
//! fault of a nonlinear actuator model, the least-order observer
//! $$\dot x^{\ast} = F^{\ast} x^{\ast} + G^{\ast} u + B^{\ast}(x^{\ast}, y, \rho) + M^{\ast} y, \qquad r = N y - x^{\ast}_1,$$
//! with $C^{\ast}\Phi = NC$, $\Phi F = F^{\ast}\Phi + M^{\ast}C$, $G^{\ast} = \Phi G$, $B^{\ast} = \Phi B$ (eq. 8), found
//! by rank and null-space computations, and the same matrices as closed forms in the model's
//! own symbols; then the residual feedback that makes each observer measure the size of its
//! fault (section 4).
//!
//! Values flow one way:
//! [`Model`] (a validated file) → [`Analysis`] (evaluated at a point, every fault's
//! [`Observer`], the closed forms when first asked for, each within a [`Budget`] of exact
//! work) → [`Design`] (expression trees, feedback, identification law, Φ̇x correction; the
//! numeric observer where a closed form is refused) → views: [`report`] (JSON), [`check`](diagnose::check)
//! (reference observers), `codegen` (Rust, with the `codegen` feature).
//!
//! ```
//! use lda_synth::prelude::*;
//!
//! let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../models/servo.json");
//! let model = Model::from_file(path.as_ref())?;
//! let analysis = Analysis::of(&model)?;
//! let design = Design::new(&analysis)?;
//!
//! // O1–O3 of eq. 9–11: orders 3, 2, 1, the faults in chain rows 2, 1, 1 (0-based 1, 0, 0).
//! for (fault, order, row) in [("d1", 3, 1), ("d2", 2, 0), ("d3", 1, 0)] {
//!     let o = design.observer(fault).ok_or("no observer")?;
//!     assert_eq!((o.order, o.entry_row), (order, row), "{fault}");
//! }
//! let o1 = design.observer("d1").ok_or("no observer of d1")?;
//!
//! // Φ₂₁ as a closed form in the model's symbols, and as a number at the operating point.
//! assert_eq!(o1.phi[1][0].to_string(), "(k_vg + h)/H");
//! let numeric = match analysis.observer("d1") {
//!     Some(Ok(o)) => o.phi[(1, 0)],
//!     _ => return Err("no numeric observer of d1".into()),
//! };
//! let values = &analysis.evaluated.values;
//! let closed = o1.phi[1][0].eval(&|n| values.get(n).copied())?;
//! assert!((closed - numeric).abs() <= 1e-12 * numeric.abs());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! Rows and faults are 0-based in Rust; only printed text and JSON number rows from 1, as the
//! paper does. The lower-level pieces ([`linalg`], [`symbolic`]) are public for
//! users who set up their own problems.
#![deny(missing_docs)]

#[cfg(feature = "codegen")]
pub mod codegen;
pub mod design;
pub mod diagnose;
pub mod input;
pub mod lang;
pub mod linalg;
pub mod model;
pub mod report;
pub mod symbolic;
pub mod synth;
mod wire;

pub use design::analysis::{Analysis, DesignError, Options};
pub use design::{Design, ObserverDesign};
pub use input::error::{InputError, InputErrorKind, Location};
pub use input::InputLimits;
pub use model::{Evaluated, Model, Point};
pub use symbolic::budget::Budget;
pub use synth::{
    synthesize, synthesize_all, synthesize_spec, NoObserver, Observer, Spec, TermStatus, Tolerances,
};

/// The types of a typical use: read a model, analyse it, design its observers.
pub mod prelude {
    pub use crate::design::analysis::{Analysis, DesignError, Options};
    pub use crate::design::feedback::{FeedbackDesign, Scheme};
    pub use crate::design::{Design, ObserverDesign};
    pub use crate::lang::expr::Expr;
    pub use crate::model::FeedbackSpec;
    pub use crate::model::{Model, Point};
    pub use crate::synth::{NoObserver, Observer, Tolerances};
    pub use crate::{InputError, InputErrorKind};
}
