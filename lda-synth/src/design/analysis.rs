//! One analysis of a model, built once and handed on: the model evaluated at a point, the
//! least-order observer of every fault there, and the closed forms with their Φ̇x
//! corrections. The [`Design`](crate::design::Design) and every report are views of it.
//!
//! The numeric part is computed by [`Analysis::new`]; the closed forms only when first asked
//! for ([`Analysis::symbolic`]: `lda derive --symbolic`, the design of the corrected observer,
//! code generation), each fault's exact work within [`Options::exact`], so that a model too
//! large for exact elimination still gets its numeric observers at once.

use crate::design::feedback::FeedbackError;
use crate::input::error::InputError;
use crate::model::FeedbackSpec;
use crate::model::{suggestion, Evaluated, Model, Point};
use crate::symbolic::budget::Budget;
use crate::synth::closed::{ClosedForm, ClosedFormError, ClosedForms};
use crate::synth::correction::{Correction, CorrectionError};
use crate::synth::decompose::{synthesize_all_on, Split};
use crate::synth::explain::explain;
use crate::synth::{NoObserver, Observer, Spec, Tolerances};
use std::sync::OnceLock;

/// What an analysis may be told beyond the model file.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Options {
    /// The tolerances of the synthesis.
    pub tolerances: Tolerances,
    /// Poles or gains per fault (by name), replacing the model file's; a later entry for the
    /// same fault wins.
    pub feedback: Vec<(String, FeedbackSpec)>,
    /// The exact work each fault's closed form and its correction may take together; past it
    /// the closed form is [`ClosedFormError::Budget`] (or the correction
    /// [`CorrectionError::Budget`]) and the design uses the numeric observer.
    pub exact: Budget,
}

/// Why a model could not be analysed or designed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DesignError {
    /// The model could not be evaluated at the point.
    #[error(transparent)]
    Input(#[from] InputError),
    /// A feedback option names a fault the model does not have.
    #[error("{file}: unknown fault `{fault}`{hint}")]
    UnknownFault {
        /// The model file.
        file: String,
        /// The name given.
        fault: String,
        /// A suggestion, starting with `; `.
        hint: String,
    },
    /// Poles or gains do not fit an observer (`place`: the JSON path in the model file, or
    /// `fault NAME` for an option).
    #[error("{file}: {place}: {source}")]
    Feedback {
        /// The model file.
        file: String,
        /// Where the poles or gains were given.
        place: String,
        /// What is wrong.
        source: FeedbackError,
    },
    /// The nuisance signals of the drift-free law cannot be written (a term of B* without
    /// a derivative).
    #[error("{file}: fault `{fault}`: the drift-free law's nuisance signals: {source}")]
    Nuisance {
        /// The model file.
        file: String,
        /// The fault.
        fault: String,
        /// What is wrong.
        source: crate::design::nuisance::NuisanceError,
    },
}

/// The closed forms of a model with each observer's Φ̇x correction.
#[derive(Debug, Clone)]
pub struct Symbolic {
    /// The closed forms (and the model's symbolic system).
    pub closed: ClosedForms,
    /// The correction of each fault's closed form.
    pub corrections: Vec<Result<Correction, CorrectionError>>,
}

/// A model analysed at one point.
#[derive(Debug, Clone)]
pub struct Analysis<'m> {
    model: &'m Model,
    point: Point,
    options: Options,
    /// The model's matrices at the point.
    pub evaluated: Evaluated,
    /// The least-order observer of every fault at the point, or why there is none.
    pub observers: Vec<Result<Observer, NoObserver>>,
    /// Closed forms and corrections, derived on first use; `None` where an entry of the
    /// model divides by zero.
    symbolic: OnceLock<Option<Symbolic>>,
    /// The model's parts, found once for the observers and the closed forms.
    split: Split,
}

impl<'m> Analysis<'m> {
    /// Evaluate `model` at `point` and synthesise every fault's observer (the closed forms
    /// follow on demand, [`Analysis::symbolic`]).
    ///
    /// # Errors
    /// A feedback option for a fault the model does not have; a value of the model that is
    /// not finite at the point.
    pub fn new(model: &'m Model, point: Point, options: Options) -> Result<Self, DesignError> {
        for (f, _) in &options.feedback {
            if model.fault_index(f).is_none() {
                return Err(DesignError::UnknownFault {
                    file: model.file.clone(),
                    fault: f.clone(),
                    hint: suggestion(f, model.faults.iter().map(|x| x.name.as_str())),
                });
            }
        }
        let evaluated = model.evaluate(&point)?;
        let split = Split::of(model);
        let observers = synthesize_all_on(model, &split, &evaluated, &options.tolerances);
        Ok(Analysis {
            model,
            point,
            options,
            evaluated,
            observers,
            symbolic: OnceLock::new(),
            split,
        })
    }

    /// The closed forms and their corrections, derived on the first call (each fault within
    /// [`Options::exact`]); `None` where an entry of the model divides by zero.
    pub fn symbolic(&self) -> Option<&Symbolic> {
        self.symbolic
            .get_or_init(|| Symbolic::of(self.model, &self.split, &self.options))
            .as_ref()
    }

    /// The model at its own operating point, with the model file's feedback.
    ///
    /// # Errors
    /// As [`Analysis::new`].
    pub fn of(model: &'m Model) -> Result<Self, DesignError> {
        Analysis::new(model, model.default_point(), Options::default())
    }

    /// The model analysed.
    pub fn model(&self) -> &'m Model {
        self.model
    }

    /// The point of the analysis.
    pub fn point(&self) -> &Point {
        &self.point
    }

    /// The options of the analysis.
    pub fn options(&self) -> &Options {
        &self.options
    }

    /// For fault `fault` (0-based) without an observer, what would give it one and what
    /// blocks it, in sentences ([`crate::synth::explain`]); `None` where it has an observer.
    pub fn explanation(&self, fault: usize) -> Option<String> {
        let failure = self.observers.get(fault)?.as_ref().err()?;
        let spec = Spec::identification(self.model, fault);
        let tol = &self.options.tolerances;
        Some(explain(self.model, &self.evaluated, &spec, failure, tol).describe(self.model))
    }

    /// The observer of the fault named `fault` at the point, or why there is none (`None`
    /// for a fault the model does not have).
    pub fn observer(&self, fault: &str) -> Option<&Result<Observer, NoObserver>> {
        self.observers.get(self.model.fault_index(fault)?)
    }

    /// The closed form of fault `i` (0-based), if it has one.
    pub fn closed_form(&self, i: usize) -> Option<&ClosedForm> {
        self.symbolic()?.closed.forms.get(i)?.as_ref().ok()
    }
}

impl Symbolic {
    /// The closed forms of `model` and their corrections, each within `options.exact`.
    fn of(model: &Model, split: &Split, options: &Options) -> Option<Symbolic> {
        let mut closed = ClosedForms::within_on(model, split, &options.tolerances, &options.exact)?;
        let ClosedForms { sys, forms } = &mut closed;
        // The correction spends what the closed form left of the budget, on the fault's part
        // of the model as the closed form was derived.
        let left = |cf: &ClosedForm| {
            let work = options.exact.work.saturating_sub(cf.work);
            Budget { work }.meter()
        };
        let corrections = crate::synth::decompose::corrections(model, split, sys, forms, &left);
        Some(Symbolic {
            closed,
            corrections,
        })
    }

    /// Why fault `i` has no closed form, if it has none.
    pub fn why_not(&self, i: usize) -> Option<&ClosedFormError> {
        self.closed.forms.get(i)?.as_ref().err()
    }
}
