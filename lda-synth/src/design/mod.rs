//! One design per model: everything a runtime needs to run the identification observers.
//!
//! For each fault with an observer, [`ObserverDesign`] holds the matrices of eq. 15–16 as
//! expression trees in the model's symbols (closed forms where they exist, numbers at the
//! operating point otherwise), B* and the reconstruction of the states it needs, the residual
//! feedback (section 4), the identification law (eq. 21, 25), the correction term for
//! time-varying coefficients ([`crate::synth::correction`]), the open-loop rows and flags. [`Design`]
//! adds the symbols those expressions use, so its JSON is self-contained: a runtime in any
//! language evaluates `parameters`, then `expressions` in order, then `rates`, then the
//! matrices.
//!
//! Names in the expressions: parameters, signals, named expressions, rates (`H_dot`), the
//! outputs by name, and `xs1 … xsk` for the observer state x*. Rows are 0-based here and
//! 1-based in the JSON, as the paper numbers them.

pub mod analysis;
pub mod feedback;
pub mod identify;
pub mod nuisance;

use crate::design::analysis::{Analysis, DesignError, Symbolic};
use crate::design::feedback::{open_loop_rows, FeedbackDesign};
use crate::design::identify::IdentificationDesign;
use crate::design::nuisance::{NuisanceDesign, ObserverRows};
use crate::lang::expr::{linear_combination, Expr};
use crate::linalg::nullspace::pinv;
use crate::model::FeedbackSpec;
use crate::model::{Model, Symbol};
use crate::symbolic::ratfun::RatFun;
use crate::synth::closed::{substitute_states, ClosedForm, ClosedFormError};
use crate::synth::correction::{CorrectionDesign, CorrectionError, CorrectionStatus};
use crate::synth::{bstar, NoObserver, Observer, Tolerances};
use crate::wire::{display, display_all, one_based};
use faer::Mat;
use indexmap::IndexMap;
use serde::Serialize;
use std::fmt;

/// A model's identification observers, ready to run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Design {
    /// Model name.
    pub model: String,
    /// State names.
    pub states: Vec<String>,
    /// Input names.
    pub inputs: Vec<String>,
    /// Output names (the names of y in expressions).
    pub outputs: Vec<String>,
    /// Exogenous signal names, supplied by the runtime.
    pub signals: Vec<String>,
    /// Parameter values.
    pub parameters: IndexMap<String, f64>,
    /// Named expressions, in evaluation order.
    pub expressions: IndexMap<String, Expr>,
    /// Time derivatives of named expressions used by the correction terms.
    pub rates: IndexMap<String, Expr>,
    /// One design per fault that has an observer.
    pub observers: Vec<ObserverDesign>,
    /// Faults without an observer, with the reason.
    pub missing: Vec<Missing>,
}

/// A fault without an observer (or, in `lda gains`, without feedback).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Missing {
    /// Fault name.
    pub fault: String,
    /// Why.
    #[serde(serialize_with = "display")]
    pub reason: MissingReason,
}

/// Why a fault is missing.
#[derive(Debug, Clone, PartialEq)]
pub enum MissingReason {
    /// There is no observer up to order n.
    NoObserver(NoObserver),
    /// The observer has no poles or gains.
    NoFeedback,
    /// The model file's poles or gains do not fit the observer (a [`Flag::FeedbackMisfit`]).
    FeedbackMisfit(Flag),
}

impl fmt::Display for MissingReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            MissingReason::NoObserver(e) => write!(f, "{e}"),
            MissingReason::NoFeedback => {
                f.write_str("no `poles` or `gains` in the model file and none given")
            }
            MissingReason::FeedbackMisfit(flag) => write!(f, "{flag}"),
        }
    }
}

/// One identification observer: $\dot x^{\ast} = F^{\ast}x^{\ast} + G^{\ast}u + B^{\ast} + M^{\ast}y + P_x x^{\ast} + P_y y + w(r)$.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ObserverDesign {
    /// Fault name.
    pub fault: String,
    /// Order k.
    pub order: usize,
    /// Row v − 1 (0-based) where the fault enters.
    #[serde(serialize_with = "one_based")]
    pub entry_row: usize,
    /// Whether the matrices are closed forms (else numbers at the operating point).
    pub closed_form: bool,
    /// N: r = N y − x*₁.
    #[serde(rename = "N")]
    pub n: Vec<Expr>,
    /// Φ (k × n).
    #[serde(rename = "Phi")]
    pub phi: Vec<Vec<Expr>>,
    /// M* (k × p).
    #[serde(rename = "Mstar")]
    pub mstar: Vec<Vec<Expr>>,
    /// G* (k × m).
    #[serde(rename = "Gstar")]
    pub gstar: Vec<Vec<Expr>>,
    /// B* (k), in x*, y and ρ.
    #[serde(rename = "Bstar")]
    pub bstar: Vec<Expr>,
    /// f_v.
    pub fv: Expr,
    /// The unmeasured states the observer needs, from (x*, y).
    pub reconstruction: IndexMap<String, Expr>,
    /// The residual feedback, where poles or gains are given.
    pub feedback: Option<FeedbackDesign>,
    /// From the feedback to the physical size.
    pub identification: IdentificationDesign,
    /// The Φ̇x correction.
    pub correction: CorrectionDesign,
    /// Rows past the feedback, which integrate their inputs open loop.
    pub open_loop: Vec<OpenLoopRow>,
    /// The nuisance signals of the drift-free law (computed for every observer, so that any
    /// may run it).
    pub nuisance: NuisanceDesign,
    /// Warnings a user should read.
    #[serde(serialize_with = "display_all")]
    pub flags: Vec<Flag>,
}

/// A warning about one observer design.
#[derive(Debug, Clone, PartialEq)]
pub enum Flag {
    /// No closed form: the matrices are numbers at the operating point.
    NoClosedForm {
        /// Why there is none (a [`ClosedFormError`],
        /// the budget of exact work among them).
        reason: String,
        /// Whether Φ depends on time-varying coefficients, so that the numbers are exact only
        /// at the operating point (else they are exact along every trajectory).
        frozen: bool,
    },
    /// Φ moves along trajectories and Φ̇x cannot be computed.
    CorrectionUnavailable(String),
    /// The regressor or the excitation needs a state the observer cannot reconstruct.
    Unreconstructed {
        /// `regressor` or `excitation`.
        what: &'static str,
        /// The state.
        state: String,
    },
    /// No poles or gains: the observer detects but does not identify.
    NoFeedback {
        /// The model file.
        file: String,
        /// Where they would go: the fault's JSON path (`$.faults[0]`).
        place: String,
        /// What the observer needs.
        expected: Expected,
    },
    /// The model file's poles or gains do not fit the observer found (written for another
    /// order or entry row, e.g. before the sensors changed): it has no feedback, as with
    /// [`Flag::NoFeedback`].
    FeedbackMisfit {
        /// The fault.
        fault: String,
        /// Where they are given: the JSON path in the model file (`$.faults[1].gains`).
        place: String,
        /// What is given.
        given: Given,
        /// What the observer needs.
        expected: Expected,
    },
    /// These rows (0-based) integrate their inputs open loop.
    OpenLoop(Vec<usize>),
    /// P_x feeds x* into the closed-loop rows.
    Coupled,
}

impl fmt::Display for Flag {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Flag::NoClosedForm {
                reason,
                frozen: true,
            } => write!(
                f,
                "no closed form ({reason}): matrices are frozen at the operating point, no Φ̇ correction"
            ),
            Flag::NoClosedForm {
                reason,
                frozen: false,
            } => write!(
                f,
                "no closed form ({reason}): matrices are numbers at the operating point, exact along trajectories since F and the fault columns are constant"
            ),
            Flag::CorrectionUnavailable(reason) => write!(
                f,
                "Φ̇x correction unavailable ({reason}): the observer is exact only for frozen coefficients"
            ),
            Flag::Unreconstructed { what, state } => write!(
                f,
                "the {what} needs the state `{state}`, which this observer cannot reconstruct"
            ),
            Flag::NoFeedback {
                file,
                place,
                expected,
            } => write!(
                f,
                "{file}: {place}: no `poles` or `gains`, so the fault is detected but not \
                 identified; {expected}: add them there, e.g. `\"poles\": [{}]` (try them \
                 with `lda gains`)",
                example_poles(expected.counts().last().copied().unwrap_or(1))
            ),
            Flag::FeedbackMisfit {
                fault,
                place,
                given,
                expected,
            } => write!(
                f,
                "{place}: fault `{fault}`: {given}; {expected}; without feedback `{fault}` \
                 is detected but not identified"
            ),
            Flag::OpenLoop(rows) => {
                let list: Vec<String> = rows.iter().map(|r| (r + 1).to_string()).collect();
                let (noun, verb) = if rows.len() == 1 {
                    ("row", "integrates")
                } else {
                    ("rows", "integrate")
                };
                write!(
                    f,
                    "{noun} {} {verb} open loop: a bias of what is integrated makes the estimate drift",
                    list.join(", ")
                )
            }
            Flag::Coupled => {
                f.write_str("P_x couples the closed-loop rows: the poles hold for frozen coefficients")
            }
        }
    }
}

/// Poles or gains as given in a model file: which, and how many.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Given {
    /// `gains` (T₀ … T_v) rather than `poles`.
    pub gains: bool,
    /// How many.
    pub count: usize,
}

impl Given {
    /// What `spec` gives.
    pub fn of(spec: &FeedbackSpec) -> Given {
        Given {
            gains: matches!(spec, FeedbackSpec::Gains(_)),
            count: spec.len(),
        }
    }

    /// `pole` or `gain`.
    fn noun(self) -> &'static str {
        if self.gains {
            "gain"
        } else {
            "pole"
        }
    }
}

impl fmt::Display for Given {
    /// `2 gains given are for an observer with the fault in chain row 1 (v + 1 = 2, eq. 20)`:
    /// one is the proportional scheme of a first-order observer (eq. 24), c ≥ 2 the integral
    /// scheme with v = c − 1 (eq. 20).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let noun = plural(self.noun(), self.count);
        match self.count {
            0 => write!(f, "no {noun} given"),
            1 => write!(
                f,
                "1 {noun} given is for a first-order observer (proportional feedback, eq. 24)"
            ),
            c => write!(
                f,
                "{c} {noun} given are for an observer with the fault in chain row {} \
                 (v + 1 = {c}, eq. 20)",
                c - 1
            ),
        }
    }
}

/// The structure of an observer that decides how many poles or gains fit it
/// ([`crate::design::feedback::fits`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Expected {
    /// Order k.
    pub order: usize,
    /// Row v − 1 (0-based) where the fault enters.
    pub entry_row: usize,
    /// Counted as gains (else poles), as given.
    pub gains: bool,
}

impl Expected {
    /// The counts that fit: v + 1 (eq. 20), and also 1 for a first-order observer (eq. 24).
    pub fn counts(&self) -> Vec<usize> {
        let v = self.entry_row + 1;
        (1..=v + 1)
            .filter(|&c| crate::design::feedback::fits(self.order, v, c))
            .collect()
    }
}

impl fmt::Display for Expected {
    /// `the observer found is of order 2 with the fault in row 2 and needs 3 gains (v + 1,
    /// eq. 20)`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (k, v) = (self.order, self.entry_row + 1);
        let noun = if self.gains { "gain" } else { "pole" };
        write!(
            f,
            "the observer found is of order {k} with the fault in row {v} and needs "
        )?;
        if k == 1 {
            write!(f, "1 {noun} (proportional, eq. 24) or 2 (integral, eq. 20)")
        } else {
            write!(f, "{} {} (v + 1, eq. 20)", v + 1, plural(noun, v + 1))
        }
    }
}

/// `count` distinct stable real poles to start from: −20, −25, … (rad/s).
fn example_poles(count: usize) -> String {
    let poles: Vec<String> = (0..count).map(|i| format!("-{}", 20 + 5 * i)).collect();
    poles.join(", ")
}

/// `noun` for `count` of them.
fn plural(noun: &str, count: usize) -> String {
    if count == 1 {
        noun.to_string()
    } else {
        format!("{noun}s")
    }
}

impl ObserverDesign {
    /// Why the observer has no feedback, for the errors of what needs it to run (`None`
    /// where it has): "give `poles` or `gains`" where none were given, the
    /// [`Flag::FeedbackMisfit`] where the model file's do not fit.
    pub fn missing_feedback(&self) -> Option<String> {
        if self.feedback.is_some() {
            return None;
        }
        let flag = self
            .flags
            .iter()
            .find(|f| matches!(f, Flag::FeedbackMisfit { .. } | Flag::NoFeedback { .. }));
        Some(flag.map_or_else(
            || "give `poles` or `gains`".to_string(),
            ToString::to_string,
        ))
    }

    /// The [`Flag::FeedbackMisfit`] of this observer, if the model file's poles or gains do
    /// not fit it.
    pub fn feedback_misfit(&self) -> Option<&Flag> {
        self.flags
            .iter()
            .find(|f| matches!(f, Flag::FeedbackMisfit { .. }))
    }

    /// The matrices its nuisance signals are read from, with its open-loop rows `open`.
    fn rows<'a>(&'a self, open: &'a [usize]) -> ObserverRows<'a> {
        ObserverRows {
            order: self.order,
            n: &self.n,
            mstar: &self.mstar,
            bstar: &self.bstar,
            open_loop: open,
        }
    }

    /// The right-hand side of nuisance signal `i`'s sensitivity (k rows of x*, then z) and
    /// its δr, in the observer's names and the sensitivity's own `state` (k + 1 names, z
    /// last); `exact` adds the Φ̇x correction's P_x, P_y as the observer does. `None` for no
    /// such signal or an observer without feedback ([`NuisanceDesign::rows`]).
    pub fn nuisance_rows(
        &self,
        exact: bool,
        i: usize,
        state: &[String],
        outputs: usize,
    ) -> Option<(Vec<Expr>, Expr)> {
        let fb = self.feedback.as_ref()?;
        let (px, py) = self.correction.terms(exact, self.order, outputs);
        let open: Vec<usize> = self.open_loop.iter().map(|r| r.row).collect();
        self.nuisance
            .rows(self.rows(&open), fb, (&px, &py), i, state)
    }
}

/// An observer row without feedback.
#[derive(Debug, Clone, PartialEq)]
pub struct OpenLoopRow {
    /// Row (0-based).
    pub row: usize,
    /// The measured signals it integrates (outputs and inputs with a nonzero coefficient).
    pub integrates: Vec<String>,
    /// x*_row computed from the closed-loop rows and y instead of integrated, where
    /// φ_row lies in their span (the alternative structure); `None` where it does not.
    pub reset: Option<Expr>,
}

const OPEN_LOOP_NOTE: &str = "a constant fault entering row v and a constant error in row v+1 reach the residual only as their sum, so no feedback of r can stabilise this row without losing the identification of constant faults (with an integral in a later row, z → 0 for a constant fault); the paper's scheme relies on matched initial values";

const RESET_NOTE: &str = "alternative: compute this row from the closed-loop rows and y (no integration, no drift, identification unchanged)";

impl OpenLoopRow {
    /// What the structure means for identification.
    pub fn note(&self) -> &'static str {
        if self.reset.is_some() {
            RESET_NOTE
        } else {
            OPEN_LOOP_NOTE
        }
    }
}

impl Serialize for OpenLoopRow {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let mut st = s.serialize_struct("OpenLoopRow", 4)?;
        st.serialize_field("row", &(self.row + 1))?;
        st.serialize_field("integrates", &self.integrates)?;
        st.serialize_field("reset", &self.reset)?;
        st.serialize_field("note", self.note())?;
        st.end()
    }
}

impl Design {
    /// The design of every observer of the analysis: feedback from its options where they
    /// name the fault, else from the model file.
    ///
    /// # Errors
    /// Poles or gains that do not fit an observer.
    pub fn new(analysis: &Analysis) -> Result<Design, DesignError> {
        let model = analysis.model();
        let mut rates = IndexMap::new();
        let mut observers = Vec::new();
        let mut missing = Vec::new();
        let whole = Whole::new(model);
        for (i, res) in analysis.observers.iter().enumerate() {
            match res {
                Ok(obs) => observers.push(observer_design(analysis, i, obs, &mut rates, &whole)?),
                Err(e) => missing.push(Missing {
                    fault: model.faults[i].name.clone(),
                    reason: MissingReason::NoObserver(e.clone()),
                }),
            }
        }
        Ok(Design {
            model: model.name.clone(),
            states: model.states.iter().map(|s| s.name.clone()).collect(),
            inputs: model.inputs.iter().map(|s| s.name.clone()).collect(),
            outputs: model.outputs.clone(),
            signals: model.signals.iter().map(|s| s.name.clone()).collect(),
            parameters: model
                .parameters
                .iter()
                .map(|q| (q.name.clone(), q.value))
                .collect(),
            expressions: model
                .expressions
                .iter()
                .map(|e| (e.name.clone(), e.entry.expr.clone()))
                .collect(),
            rates,
            observers,
            missing,
        })
    }

    /// The design as the runtime and generated code evaluate it: every expression with its
    /// sines and cosines of sums and doubles expanded where that saves evaluations
    /// ([`crate::lang::trig::expand`]). Both evaluate this same form, so they agree bit for bit.
    pub fn for_evaluation(&self) -> Design {
        self.map_exprs(&crate::lang::trig::expand)
    }

    /// Every expression of the design replaced by `f` of it.
    pub fn map_exprs(&self, f: &dyn Fn(&Expr) -> Expr) -> Design {
        let map = |m: &IndexMap<String, Expr>| m.iter().map(|(n, e)| (n.clone(), f(e))).collect();
        let row = |r: &[Expr]| r.iter().map(f).collect::<Vec<_>>();
        let rows = |m: &[Vec<Expr>]| m.iter().map(|r| row(r)).collect::<Vec<_>>();
        Design {
            expressions: map(&self.expressions),
            rates: map(&self.rates),
            observers: self
                .observers
                .iter()
                .map(|o| {
                    let mut o = o.clone();
                    o.n = row(&o.n);
                    o.phi = rows(&o.phi);
                    o.mstar = rows(&o.mstar);
                    o.gstar = rows(&o.gstar);
                    o.bstar = row(&o.bstar);
                    o.fv = f(&o.fv);
                    o.reconstruction = map(&o.reconstruction);
                    o.identification.regressor = f(&o.identification.regressor);
                    o.identification.excitation = f(&o.identification.excitation);
                    o.correction.phi_dot = rows(&o.correction.phi_dot);
                    o.correction.px = rows(&o.correction.px);
                    o.correction.py = rows(&o.correction.py);
                    for r in &mut o.open_loop {
                        r.reset = r.reset.as_ref().map(f);
                    }
                    o.nuisance.bstar_dx = rows(&o.nuisance.bstar_dx);
                    o.nuisance.bstar_dy = rows(&o.nuisance.bstar_dy);
                    o
                })
                .collect(),
            ..self.clone()
        }
    }

    /// The observer design of the fault named `fault`.
    pub fn observer(&self, fault: &str) -> Option<&ObserverDesign> {
        self.observers.iter().find(|o| o.fault == fault)
    }

    /// The named expressions and rates, in evaluation order, that observers can evaluate:
    /// those that need no unmeasured state (the others are inlined where needed).
    pub fn derived(&self) -> Vec<(&str, &Expr)> {
        let unmeasured: Vec<&String> = self
            .states
            .iter()
            .filter(|s| !self.outputs.contains(s))
            .collect();
        self.expressions
            .iter()
            .chain(&self.rates)
            .filter(|(_, e)| !e.names().iter().any(|n| unmeasured.contains(&n)))
            .map(|(n, e)| (n.as_str(), e))
            .collect()
    }
}

/// The matrices of one observer, closed form or numeric.
struct Forms {
    n: Vec<Expr>,
    phi: Vec<Vec<Expr>>,
    mstar: Vec<Vec<Expr>>,
    gstar: Vec<Vec<Expr>>,
    bstar: Vec<Expr>,
    fv: Expr,
    reconstruction: Vec<(usize, Expr)>,
}

/// What every observer's design reads of the whole model, computed once per design (not once
/// per observer, which made a design of many parts cost their square).
struct Whole {
    /// The named expressions by name.
    named: IndexMap<String, Expr>,
    /// [`phi_varies`] of the model, on first use.
    frozen: std::cell::OnceCell<bool>,
}

impl Whole {
    fn new(model: &Model) -> Whole {
        Whole {
            named: model
                .expressions
                .iter()
                .map(|e| (e.name.clone(), e.entry.expr.clone()))
                .collect(),
            frozen: std::cell::OnceCell::new(),
        }
    }
}

fn observer_design(
    analysis: &Analysis,
    i: usize,
    obs: &Observer,
    rates: &mut IndexMap<String, Expr>,
    whole: &Whole,
) -> Result<ObserverDesign, DesignError> {
    let model = analysis.model();
    let fault = &model.faults[i];
    let mut flags = Vec::new();
    let (forms, correction, closed) = match closed_for(analysis, i, obs) {
        Ok((s, cf)) => {
            let c = &s.corrections[i];
            if let Ok(c) = c {
                rates.extend(c.rates.iter().cloned());
            }
            let correction = CorrectionDesign::new(c, &s.closed.sys);
            (
                closed_forms(s, cf, obs, model.faults[i].sensor),
                correction,
                true,
            )
        }
        Err(reason) => {
            let frozen = *whole.frozen.get_or_init(|| phi_varies(model));
            let correction = if frozen {
                let none = CorrectionError::Closed(reason.clone());
                CorrectionDesign::unavailable(Some(none))
            } else {
                CorrectionDesign::none_needed()
            };
            let reason = reason.to_string();
            flags.push(Flag::NoClosedForm { reason, frozen });
            (numeric_forms(model, obs), correction, false)
        }
    };
    if correction.status == CorrectionStatus::Unavailable {
        let reason = correction.reason.as_ref().map(ToString::to_string);
        flags.push(Flag::CorrectionUnavailable(reason.unwrap_or_default()));
    }
    let feedback = feedback_design(analysis, i, obs)?;
    let designed = match &feedback {
        Fed::Designed(f) => Some(f),
        _ => None,
    };
    let identification = IdentificationDesign::new(
        model,
        fault,
        &analysis.evaluated,
        &forms.reconstruction,
        designed,
    );
    for (what, state) in identification.unreconstructed(model) {
        flags.push(Flag::Unreconstructed { what, state });
    }
    let feedback = match feedback {
        Fed::Designed(f) => Some(f),
        Fed::NotGiven => {
            flags.push(Flag::NoFeedback {
                file: model.file.clone(),
                place: format!("$.faults[{i}]"),
                expected: Expected {
                    order: obs.order,
                    entry_row: obs.entry_row,
                    gains: false,
                },
            });
            None
        }
        Fed::Misfit(m) => {
            flags.push(m);
            None
        }
    };
    let open_loop = open_loop(
        model,
        obs,
        feedback.as_ref(),
        &forms,
        &analysis.options().tolerances,
    );
    if !open_loop.is_empty() {
        flags.push(Flag::OpenLoop(open_loop.iter().map(|r| r.row).collect()));
    }
    if correction.couples(obs.entry_row + 1) {
        flags.push(Flag::Coupled);
    }
    let mut od = ObserverDesign {
        fault: fault.name.clone(),
        order: obs.order,
        entry_row: obs.entry_row,
        closed_form: closed,
        reconstruction: forms
            .reconstruction
            .iter()
            .map(|(s, e)| (model.states[*s].name.clone(), e.clone()))
            .collect(),
        n: forms.n,
        phi: forms.phi,
        mstar: forms.mstar,
        gstar: forms.gstar,
        bstar: forms.bstar,
        fv: forms.fv,
        feedback,
        identification,
        correction,
        open_loop,
        nuisance: NuisanceDesign::default(),
        flags,
    };
    let named = &whole.named;
    let (_, py) = od.correction.terms(true, od.order, model.p());
    let open: Vec<usize> = od.open_loop.iter().map(|r| r.row).collect();
    let rows = od.rows(&open);
    od.nuisance = NuisanceDesign::new(rows, &model.outputs, named, &py, fault.nuisances).map_err(
        |source| DesignError::Nuisance {
            file: model.file.clone(),
            fault: fault.name.clone(),
            source,
        },
    )?;
    Ok(od)
}

/// The closed form of observer `i` where it is the observer at the point, else why not.
fn closed_for<'s>(
    analysis: &'s Analysis,
    i: usize,
    obs: &Observer,
) -> Result<(&'s Symbolic, &'s ClosedForm), ClosedFormError> {
    let s = analysis.symbolic().ok_or(ClosedFormError::DivisionByZero)?;
    let cf = s.closed.forms[i].as_ref().map_err(Clone::clone)?;
    if cf.order != obs.order {
        return Err(ClosedFormError::OtherOrder {
            generic: cf.order,
            here: obs.order,
            why: vanishing(analysis.model(), &analysis.evaluated),
        });
    }
    Ok((s, cf))
}

/// The entries of F and E that are zero at the point but not in general, and the symbols at
/// zero in them (`: F(2,1) = -c*i_g^2/H … vanish here (c = 0), so the chain ends sooner`), or
/// an empty string.
fn vanishing(model: &Model, ev: &crate::model::Evaluated) -> String {
    let mut entries = Vec::new();
    let mut zeros: Vec<String> = Vec::new();
    let mut note = |name: String, e: &crate::model::Entry| {
        entries.push(format!("{name} = {}", e.src));
        for d in model.dependencies(&e.expr) {
            if ev.values.get(&d) == Some(&0.0) && !zeros.contains(&d) {
                zeros.push(d);
            }
        }
    };
    for (i, row) in model.f.iter().enumerate() {
        for (j, e) in row.iter().enumerate() {
            if !e.expr.is_zero() && ev.f[(i, j)] == 0.0 {
                note(format!("F({},{})", i + 1, j + 1), e);
            }
        }
    }
    for (j, f) in model.faults.iter().enumerate() {
        for (i, e) in f.column.iter().enumerate() {
            if !e.expr.is_zero() && ev.e[(i, j)] == 0.0 {
                note(format!("E({},{})", i + 1, j + 1), e);
            }
        }
    }
    if entries.is_empty() {
        return String::new();
    }
    let at: Vec<String> = zeros.iter().map(|z| format!("{z} = 0")).collect();
    format!(
        ": {} vanish here{}, which cuts couplings of the chain that exist in general",
        entries.join(", "),
        if at.is_empty() {
            String::new()
        } else {
            format!(" ({})", at.join(", "))
        }
    )
}

/// Whether Φ may move along trajectories: F or a fault or unknown-input column depends on a
/// signal (directly or through named expressions).
fn phi_varies(model: &Model) -> bool {
    let columns = model.faults.iter().map(|f| &f.column);
    let columns = columns.chain(model.unknown_inputs.iter().map(|d| &d.column));
    model
        .f
        .iter()
        .chain(columns)
        .flatten()
        .any(|e| time_varying(model, &e.expr))
}

/// Whether `e` depends on a signal.
fn time_varying(model: &Model, e: &Expr) -> bool {
    model
        .dependencies(e)
        .iter()
        .any(|n| matches!(model.symbol(n), Some(Symbol::Signal(_))))
}

fn closed_forms(s: &Symbolic, cf: &ClosedForm, obs: &Observer, sensor: Option<usize>) -> Forms {
    let (sys, atoms) = (&s.closed.sys, &s.closed.sys.atoms);
    let rows = |m: &[Vec<RatFun>]| -> Vec<Vec<Expr>> {
        m.iter()
            .map(|r| r.iter().map(|x| atoms.expr(x)).collect())
            .collect()
    };
    // A sensor fault acts, at constant size, on the last row with f_k = −M*_{k,j}
    // (crate::synth); an actuator fault through φ_v E.
    let fv = match sensor {
        Some(j) => cf.mstar[obs.order - 1][j].neg(),
        None => cf.phi[obs.entry_row]
            .iter()
            .zip(&sys.e[obs.fault])
            // Exact zeros add nothing (and are most terms in a model of many parts).
            .filter(|(a, b)| !a.is_zero() && !b.is_zero())
            .fold(RatFun::zero(), |acc, (a, b)| acc.add(&a.mul(b))),
    };
    Forms {
        n: cf.n.iter().map(|x| atoms.expr(x)).collect(),
        phi: rows(&cf.phi),
        mstar: rows(&cf.mstar),
        gstar: rows(&cf.gstar),
        bstar: cf.bstar.clone(),
        fv: atoms.expr(&fv),
        reconstruction: cf.reconstruction.clone(),
    }
}

fn numbers(m: &Mat<f64>) -> Vec<Vec<Expr>> {
    (0..m.nrows())
        .map(|i| (0..m.ncols()).map(|j| Expr::Num(m[(i, j)])).collect())
        .collect()
}

fn numeric_forms(model: &Model, obs: &Observer) -> Forms {
    let reconstruction = obs.reconstructions(model);
    let bstar = bstar(model, &obs.phi)
        .iter()
        .map(|e| substitute_states(model, e, &reconstruction))
        .collect();
    Forms {
        n: obs.n.iter().map(|x| Expr::Num(*x)).collect(),
        phi: numbers(&obs.phi),
        mstar: numbers(&obs.mstar),
        gstar: numeric_gstar(model, obs),
        bstar,
        fv: Expr::Num(obs.fv),
        reconstruction,
    }
}

/// G* = ΦG with Φ's numbers: a number where the entries of G it combines are constant, else
/// the combination of G's expressions, which moves with the signals as G does.
fn numeric_gstar(model: &Model, obs: &Observer) -> Vec<Vec<Expr>> {
    let (k, m) = (obs.gstar.nrows(), obs.gstar.ncols());
    let entry = |i: usize, j: usize| {
        let used = (0..model.n()).filter(|&l| obs.phi[(i, l)] != 0.0);
        if !used
            .clone()
            .any(|l| time_varying(model, &model.g[l][j].expr))
        {
            return Expr::Num(obs.gstar[(i, j)]);
        }
        linear_combination(used.map(|l| (obs.phi[(i, l)], model.g[l][j].expr.clone())))
    };
    (0..k)
        .map(|i| (0..m).map(|j| entry(i, j)).collect())
        .collect()
}

/// The feedback of one observer, or why it has none.
enum Fed {
    /// Designed from the poles or gains given.
    Designed(FeedbackDesign),
    /// None given.
    NotGiven,
    /// The model file's do not fit: a [`Flag::FeedbackMisfit`].
    Misfit(Flag),
}

/// The feedback of observer `i` from the analysis options or the model file.
///
/// Poles or gains of the model file whose number does not fit the observer found
/// ([`crate::design::feedback::fits`]) are a [`Flag::FeedbackMisfit`], not an error: the file was
/// written for other sensors, and the rest of the design stands. Options (`lda gains
/// --poles`, the macro's overrides) were given for this very observer, so there a misfit,
/// like any other fault of the poles or gains, is an error.
fn feedback_design(analysis: &Analysis, i: usize, obs: &Observer) -> Result<Fed, DesignError> {
    let model = analysis.model();
    let name = &model.faults[i].name;
    let given = analysis
        .options()
        .feedback
        .iter()
        .rev()
        .find(|(f, _)| f == name)
        .map(|(f, spec)| (spec, format!("fault {f}"), false));
    let from_file = || {
        let spec: &FeedbackSpec = model.faults[i].feedback.as_ref()?;
        Some((spec, model.feedback_place(i), true))
    };
    let Some((spec, place, in_file)) = given.or_else(from_file) else {
        return Ok(Fed::NotGiven);
    };
    let fits = crate::design::feedback::fits(obs.order, obs.entry_row + 1, spec.len());
    if in_file && !fits {
        let given = Given::of(spec);
        return Ok(Fed::Misfit(Flag::FeedbackMisfit {
            fault: name.clone(),
            place,
            given,
            expected: Expected {
                order: obs.order,
                entry_row: obs.entry_row,
                gains: given.gains,
            },
        }));
    }
    FeedbackDesign::new(spec, obs.order, obs.entry_row)
        .map(Fed::Designed)
        .map_err(|source| DesignError::Feedback {
            file: model.file.clone(),
            place,
            source,
        })
}

/// The rows past the feedback, what they integrate, and whether they can be reset from y.
fn open_loop(
    model: &Model,
    obs: &Observer,
    fb: Option<&FeedbackDesign>,
    forms: &Forms,
    tol: &Tolerances,
) -> Vec<OpenLoopRow> {
    let rows = match fb {
        Some(f) => open_loop_rows(obs.order, &f.feedback),
        None => (obs.entry_row + 1..obs.order).collect(),
    };
    let last_fed = rows.first().map_or(obs.order, |r| r.saturating_sub(1));
    rows.into_iter()
        .map(|row| {
            let outputs = forms.mstar[row].iter().zip(&model.outputs);
            let inputs = forms.gstar[row]
                .iter()
                .zip(model.inputs.iter().map(|u| &u.name));
            OpenLoopRow {
                row,
                integrates: outputs
                    .chain(inputs)
                    .filter(|(c, _)| !c.is_zero())
                    .map(|(_, n)| n.clone())
                    .collect(),
                reset: reset_expr(model, obs, row, last_fed, tol),
            }
        })
        .collect()
}

/// x*_row = α·x*_{1..=last_fed} + β·y if φ_row lies in the span of those rows and C.
///
/// Solved on the states φ_row and those rows touch and the outputs that measure them (closed
/// under both): every other row of C meets only states where the target and the rest of the
/// basis vanish, so its coefficient is zero, and an observer of one part of a large model
/// costs what its part does.
fn reset_expr(
    model: &Model,
    obs: &Observer,
    row: usize,
    last_fed: usize,
    tol: &Tolerances,
) -> Option<Expr> {
    let rows = last_fed + 1;
    let (states, outputs) = reset_support(model, obs, row, rows);
    let (n, p) = (states.len(), outputs.len());
    let basis = Mat::from_fn(rows + p, n, |i, j| {
        if i < rows {
            obs.phi[(i, states[j])]
        } else {
            model.c[(outputs[i - rows], states[j])]
        }
    });
    let target = Mat::from_fn(1, n, |_, j| obs.phi[(row, states[j])]);
    let coef = &target * pinv(&basis, tol.rank);
    let resid = &target - &coef * &basis;
    if resid.norm_l2() > tol.zero * target.norm_l2() {
        return None;
    }
    let names = (0..rows)
        .map(|i| format!("xs{}", i + 1))
        .chain(outputs.iter().map(|&o| model.outputs[o].clone()));
    let terms = (0..rows + p)
        .map(|i| coef[(0, i)])
        .zip(names.map(Expr::Name));
    Some(linear_combination(terms))
}

/// The states Φ's rows `..rows` and `row` touch with the outputs measuring them, closed
/// under both (an output's other states join, and the outputs measuring those), ascending.
fn reset_support(
    model: &Model,
    obs: &Observer,
    row: usize,
    rows: usize,
) -> (Vec<usize>, Vec<usize>) {
    let (n, p) = (model.n(), model.p());
    let mut state: Vec<bool> = (0..n)
        .map(|j| obs.phi[(row, j)] != 0.0 || (0..rows).any(|i| obs.phi[(i, j)] != 0.0))
        .collect();
    let mut output = vec![false; p];
    // From each state of the support once (not every output against every state per pass):
    // the cost is that of the support's columns and rows of C.
    let mut todo: Vec<usize> = (0..n).filter(|&j| state[j]).collect();
    while let Some(j) = todo.pop() {
        for o in (0..p).filter(|&o| model.c[(o, j)] != 0.0) {
            if !std::mem::replace(&mut output[o], true) {
                let new = (0..n).filter(|&k| model.c[(o, k)] != 0.0);
                todo.extend(new.filter(|&k| !std::mem::replace(&mut state[k], true)));
            }
        }
    }
    let on = |v: &[bool]| (0..v.len()).filter(|&i| v[i]).collect();
    (on(&state), on(&output))
}
