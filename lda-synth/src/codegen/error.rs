//! Why code could not be generated: the design's reasons ([`CodegenError`]) and the emitter's
//! ([`EmitError`]: a name the generated module cannot carry).

use crate::design::analysis::DesignError;
use crate::input::error::InputError;
use crate::synth::NoObserver;

/// Why code could not be generated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CodegenError {
    /// The model file is missing or invalid (the message `lda derive` prints).
    #[error(transparent)]
    Input(#[from] InputError),
    /// The design failed (bad poles or gains, unknown fault).
    #[error(transparent)]
    Design(#[from] DesignError),
    /// A fault has no observer.
    #[error("{file}: fault `{fault}` has no observer: {reason}{}", sentence(.explanation))]
    NoObserver {
        /// Model file.
        file: String,
        /// Fault name.
        fault: String,
        /// Why (from the synthesis).
        reason: NoObserver,
        /// What would give it one and what blocks it ([`crate::synth::explain`]); may be empty.
        explanation: String,
    },
    /// An observer has no closed form and its Φ moves with the signals, so its frozen numbers
    /// are not the observer along trajectories.
    #[error("{file}: the observer of fault `{fault}` has no closed form ({reason}), and its Φ moves with the signals, so it cannot be emitted as code")]
    NoClosedForm {
        /// Model file.
        file: String,
        /// Fault name.
        fault: String,
        /// Why.
        reason: String,
    },
    /// An observer has no feedback design.
    #[error(
        "{file}: fault `{fault}` has no feedback, so its observer cannot identify it: {reason}"
    )]
    NoFeedback {
        /// Model file.
        file: String,
        /// Fault name.
        fault: String,
        /// Why ([`crate::design::ObserverDesign::missing_feedback`]).
        reason: String,
    },
    /// Something else in the design cannot be emitted.
    #[error("{file}: {source}")]
    Unsupported {
        /// Model file.
        file: String,
        /// What.
        source: EmitError,
    },
}

/// `text` as a further sentence of an error message ("" for none).
fn sentence(text: &str) -> String {
    match text.is_empty() {
        true => String::new(),
        false => format!(". {text}"),
    }
}

/// A name or design that the emitted Rust cannot carry.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum EmitError {
    /// A model name that starts with `__`.
    #[error("the name `{0}` starts with `__`, which the generated code reserves")]
    ReservedPrefix(String),
    /// A model name that no Rust identifier can spell (`self`, `crate`, `_`, …).
    #[error("the name `{0}` cannot be a Rust identifier")]
    NotAnIdentifier(String),
    /// The module's name (the model's, or `module = NAME`) is no Rust identifier.
    #[error("the model name `{0}` is not a Rust identifier; give `module = NAME`")]
    ModuleName(String),
    /// A fault whose type name the generated module uses itself.
    #[error("fault `{fault}` would name a type `{name}`, which the generated module uses itself")]
    ReservedType {
        /// The fault.
        fault: String,
        /// The type name it would get.
        name: String,
    },
    /// An observer without a feedback design.
    #[error("fault `{0}` has no feedback design")]
    NoFeedback(String),
    /// A name the observers use that no sample gives.
    #[error("the observers use `{0}`, which no sample gives")]
    Unsampled(String),
}

/// Emitted tokens that do not parse as a Rust file: a bug of the generator.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct RenderError(pub String);
