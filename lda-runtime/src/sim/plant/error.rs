//! Why a plant could not be built: the signals given do not match the model's, an
//! expression names something it may not, an injection is invalid, or the model reserves `t`.

use crate::eval::UnknownName;

/// Why a plant could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlantError {
    /// A model signal without an expression.
    #[error("no expression given for signal `{0}`")]
    MissingSignal(String),
    /// An expression for a name that is not a signal of the model.
    #[error("`{name}` is not a signal of the model (signals: {known})")]
    ExtraSignal {
        /// The name given.
        name: String,
        /// The model's signals, comma-separated.
        known: String,
    },
    /// Two expressions for one signal.
    #[error("signal `{0}` is given twice")]
    DuplicateSignal(String),
    /// A signal expression uses a name other than `t` and the parameters.
    #[error("signal `{signal}`: {source} (signals may use `t` and the parameters)")]
    Signal {
        /// The signal.
        signal: String,
        /// The unknown name.
        source: UnknownName,
    },
    /// The model uses `t`, which the plant reserves for time.
    #[error("the model defines `t`, which is reserved for time")]
    ReservedTime,
    /// A fault injection names a fault the model does not have.
    #[error("fault injection {injection}: no fault {fault} (the model has {count})")]
    UnknownFault {
        /// Index of the injection.
        injection: usize,
        /// The fault index given.
        fault: usize,
        /// Number of model faults.
        count: usize,
    },
    /// A fault window with NaN or `start > end`.
    #[error("fault injection {injection}: invalid window [{start}, {end})")]
    Window {
        /// Index of the injection.
        injection: usize,
        /// Start time.
        start: f64,
        /// End time.
        end: f64,
    },
    /// A fault size uses a name other than `t` and the parameters.
    #[error("fault injection {injection} size: {source} (sizes may use `t` and the parameters)")]
    Size {
        /// Index of the injection.
        injection: usize,
        /// The unknown name.
        source: UnknownName,
    },
    /// A model entry did not compile (the model was not validated).
    #[error("{path}: {source}")]
    Model {
        /// JSON path of the entry.
        path: String,
        /// The unknown name.
        source: UnknownName,
    },
}
