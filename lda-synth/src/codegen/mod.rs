//! Code generation: a model's observers as specialised, allocation-free Rust.
//!
//! [`generate`] reads a model file, designs its observers ([`Design`]) and emits a module
//! with the model's arithmetic: one observer type per fault and a bank that runs them all,
//! both `lda_kernel::Bank`s, so that the stepping, the sample window, RK4 and the
//! identification law are the kernel's. The emitted code needs `core` and the `lda-kernel`
//! crate only. `lda-macros` is a thin shell over [`generate`]; `lda derive --emit rust` prints
//! [`render`] of the same tokens.

use crate::design::analysis::{Analysis, DesignError, Options as AnalysisOptions};
use crate::design::{Design, Flag};
use crate::synth::NoObserver;
use crate::{InputError, Model};
use proc_macro2::TokenStream;

mod expr;
mod module;
mod observer;
mod options;

pub use options::{Float, Options};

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
    #[error("{file}: {message}")]
    Unsupported {
        /// Model file.
        file: String,
        /// What.
        message: String,
    },
}

/// The observers of the model file `text` (named `file` in errors) as a Rust module.
///
/// # Errors
/// An invalid model, a fault without an observer or without feedback, an observer without
/// a closed form, or overrides that do not fit.
pub fn generate(text: &str, file: &str, options: &Options) -> Result<TokenStream, CodegenError> {
    let model = Model::from_json_str(text, file)?;
    generate_model(&model, options)
}

/// As [`generate`], for a model already read.
///
/// # Errors
/// As [`generate`].
pub fn generate_model(model: &Model, options: &Options) -> Result<TokenStream, CodegenError> {
    let d = checked_design(model, options)?;
    let unsupported = |message: String| CodegenError::Unsupported {
        file: model.file.clone(),
        message,
    };
    module::module(&d, model, options).map_err(unsupported)
}

/// `text` as a further sentence of an error message ("" for none).
fn sentence(text: &str) -> String {
    match text.is_empty() {
        true => String::new(),
        false => format!(". {text}"),
    }
}

/// The design, with every fault given a closed-form observer with feedback.
fn checked_design(model: &Model, options: &Options) -> Result<Design, CodegenError> {
    let file = model.file.clone();
    let analysis = Analysis::new(
        model,
        model.default_point(),
        AnalysisOptions {
            feedback: options.feedback.clone(),
            exact: options.exact,
            ..Default::default()
        },
    )?;
    let d = Design::new(&analysis)?;
    for (i, r) in analysis.observers.iter().enumerate() {
        if let Err(reason) = r {
            return Err(CodegenError::NoObserver {
                file,
                fault: model.faults[i].name.clone(),
                reason: reason.clone(),
                explanation: analysis.explanation(i).unwrap_or_default(),
            });
        }
    }
    for o in &d.observers {
        // A numeric design is exact where Φ cannot move; frozen numbers are not the observer.
        let frozen = o.flags.iter().find_map(|f| match f {
            Flag::NoClosedForm {
                reason,
                frozen: true,
            } => Some(reason.clone()),
            _ => None,
        });
        if let Some(reason) = frozen {
            return Err(CodegenError::NoClosedForm {
                file,
                fault: o.fault.clone(),
                reason,
            });
        }
        if let Some(reason) = o.missing_feedback() {
            return Err(CodegenError::NoFeedback {
                file,
                fault: o.fault.clone(),
                reason,
            });
        }
    }
    Ok(d)
}

/// `tokens` formatted as Rust source (prettyplease).
///
/// # Errors
/// The tokens do not parse as a Rust file (a bug of the generator).
pub fn render(tokens: &TokenStream) -> Result<String, String> {
    let file: syn::File = syn::parse2(tokens.clone()).map_err(|e| e.to_string())?;
    Ok(prettyplease::unparse(&file))
}
