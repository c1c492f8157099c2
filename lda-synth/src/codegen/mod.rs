//! Code generation: a model's observers as specialised, allocation-free Rust.
//!
//! [`generate`] reads a model file, designs its observers ([`Design`]) and emits a module
//! with the model's arithmetic: one observer type per fault and a bank that runs them all,
//! both `lda_kernel::Bank`s, so that the stepping, the sample window, RK4 and the
//! identification law are the kernel's. The emitted code needs `core` and the `lda-kernel`
//! crate only. `lda-macros` is a thin shell over [`generate`]; `lda derive --emit rust` prints
//! [`render`] of the same tokens.

use crate::design::analysis::{Analysis, Options as AnalysisOptions};
use crate::design::{Design, Flag};
use crate::Model;
use proc_macro2::TokenStream;

mod error;
mod expr;
mod module;
mod observer;
mod options;

pub use error::{CodegenError, EmitError, RenderError};
pub use options::{Float, Options};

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
    let unsupported = |source: EmitError| CodegenError::Unsupported {
        file: model.file.clone(),
        source,
    };
    module::module(&d, model, options).map_err(unsupported)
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
pub fn render(tokens: &TokenStream) -> Result<String, RenderError> {
    let file: syn::File = syn::parse2(tokens.clone()).map_err(|e| RenderError(e.to_string()))?;
    Ok(prettyplease::unparse(&file))
}
