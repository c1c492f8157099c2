//! What to emit beyond the model file's defaults: the floating-point type, the substeps, the
//! variant, the module's name and the overrides of the feedback.

use crate::model::FeedbackSpec;
use crate::symbolic::budget::Budget;

/// Floating-point type of the emitted code.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Float {
    /// `f64` (the default).
    #[default]
    F64,
    /// `f32`, for targets without a double-precision unit.
    F32,
}

/// What to emit, beyond the model file's defaults.
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    /// Poles or gains per fault, overriding the model file.
    pub feedback: Vec<(String, FeedbackSpec)>,
    /// Floating-point type.
    pub float: Float,
    /// RK4 steps per sample interval (≥ 1).
    pub substeps: usize,
    /// Emit the Φ̇x correction (`true`, the default) or the paper's frozen observer.
    pub correction: bool,
    /// Identify every fault by the drift-free law (`true`), or each by its model file's
    /// `identification` (`false`, the default).
    pub drift_free: bool,
    /// Name of the emitted module (default: the model's name).
    pub module: Option<String>,
    /// Absolute path of the model file, emitted as `include_bytes!` so that editing the
    /// file rebuilds the caller (`None`: not emitted).
    pub include_path: Option<String>,
    /// The exact work each observer's closed form may take (see
    /// [`crate::design::analysis::Options::exact`]): it bounds the time `observers!` spends at
    /// compile time on a large model.
    pub exact: Budget,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            feedback: Vec::new(),
            float: Float::F64,
            substeps: 1,
            correction: true,
            drift_free: false,
            module: None,
            include_path: None,
            exact: Budget::default(),
        }
    }
}
