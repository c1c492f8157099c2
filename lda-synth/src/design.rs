//! One design value per model: everything a runtime needs to run the identification observers.
//!
//! For each fault with an observer, [`ObserverDesign`] holds the matrices of eq. 15–16 as
//! expressions of the model's symbols (closed forms where they exist, numbers at the operating
//! point otherwise), B* and the reconstruction of the states it needs, the residual feedback
//! (section 4), the identification law (eq. 21, 25), the correction term for time-varying
//! coefficients ([`crate::correction`]), the open-loop rows and flags. [`Design`] adds the
//! symbols those expressions use, so the JSON is self-contained: a runtime in any language
//! evaluates `parameters`, then `expressions` in order, then `rates`, then the matrices.
//!
//! Names in the expressions: parameters, signals, named expressions, rates (`H_dot`), the
//! outputs by name, and `xs1 … xsk` for the observer state x*.

use crate::correction::{correction, Correction};
use crate::expr::Expr;
use crate::feedback::{self, Complex64, FeedbackError, Gains, Scheme};
use crate::model::{FeedbackSpec, Model};
use crate::nullspace::{pinv, RANK_RTOL};
use crate::report::{linear_combination, reconstruction_in};
use crate::symbolic::closed::{closed_forms, substitute_states, ClosedForm};
use crate::symbolic::ratfun::RatFun;
use crate::symbolic::{Atoms, SymSystem};
use crate::synth::{synthesize_all, Observer};
use crate::{Evaluated, InputError, Point};
use faer::Mat;
use indexmap::IndexMap;
use serde::{Deserialize, Serialize};

/// Why a design could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DesignError {
    /// The model could not be evaluated at its operating point.
    #[error(transparent)]
    Input(#[from] InputError),
    /// A feedback specification does not fit the observer (`where` names the model path or
    /// the command-line option).
    #[error("{place}: {source}")]
    Feedback {
        /// The JSON path or option.
        place: String,
        /// What is wrong.
        source: FeedbackError,
    },
    /// A feedback override names a fault the model does not have.
    #[error("unknown fault `{0}`{1}")]
    UnknownFault(String, String),
}

/// Poles or gains given for one fault, overriding the model file.
#[derive(Debug, Clone, PartialEq)]
pub enum Override {
    /// Closed-loop poles.
    Poles(Vec<Complex64>),
    /// Gains T₀ … T_v (or T).
    Gains(Vec<f64>),
}

/// A model's identification observers, ready to run.
#[derive(Debug, Clone, Serialize, Deserialize)]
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
    pub expressions: IndexMap<String, String>,
    /// Time derivatives of named expressions used by the correction terms.
    pub rates: IndexMap<String, String>,
    /// One design per fault that has an observer.
    pub observers: Vec<ObserverDesign>,
    /// Faults without an observer, with the reason.
    pub missing: Vec<Missing>,
}

/// A fault without an observer.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Missing {
    /// Fault name.
    pub fault: String,
    /// Why.
    pub reason: String,
}

/// One identification observer: $\dot x^* = F^*x^* + G^*u + B^* + M^*y + P_x x^* + P_y y + w(r)$.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[allow(non_snake_case)]
pub struct ObserverDesign {
    /// Fault name.
    pub fault: String,
    /// Order k.
    pub order: usize,
    /// Row v (1-based) where the fault enters.
    pub entry_row: usize,
    /// Whether the matrices are closed forms (else numbers at the operating point).
    pub closed_form: bool,
    /// N: r = N y − x*₁.
    pub N: Vec<String>,
    /// Φ (k × n).
    pub Phi: Vec<Vec<String>>,
    /// M* (k × p).
    pub Mstar: Vec<Vec<String>>,
    /// G* (k × m).
    pub Gstar: Vec<Vec<String>>,
    /// B* (k), in x*, y and ρ.
    pub Bstar: Vec<String>,
    /// f_v.
    pub fv: String,
    /// The unmeasured states the observer needs, from (x*, y).
    pub reconstruction: IndexMap<String, String>,
    /// The residual feedback, where poles or gains are given.
    pub feedback: Option<FeedbackDesign>,
    /// From the feedback to the physical size.
    pub identification: IdentificationDesign,
    /// The Φ̇x correction.
    pub correction: CorrectionDesign,
    /// Rows past the integral row, which integrate their inputs open loop.
    pub open_loop: Vec<OpenLoopRow>,
    /// Warnings a user should read.
    pub flags: Vec<String>,
}

/// Residual feedback $w = k_p r + k_i z$, $z = \int r\,dt$.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[allow(non_snake_case)]
pub struct FeedbackDesign {
    /// `integral` (eq. 22–23) or `proportional` (eq. 24).
    pub scheme: String,
    /// Closed-loop poles as [re, im].
    pub poles: Vec<[f64; 2]>,
    /// T₀ … T_v, or [T].
    pub T: Vec<f64>,
    /// Rows of [k_p, k_i] (k × 2).
    pub feedback: Vec<[f64; 2]>,
    /// The row (1-based) that receives the integral, if any.
    pub integral_row: Option<usize>,
    /// Whether every pole has a negative real part.
    pub stable: bool,
}

/// The identification law of one fault.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct IdentificationDesign {
    /// Name of the physical change.
    pub size: String,
    /// Its unit.
    pub unit: String,
    /// `integral`: d = z/(f_v T₀); `residual`: d = T r / f_v.
    pub from: String,
    /// ψ with d = ψ·size, in x*, y, ρ.
    pub regressor: String,
    /// The quantity whose magnitude gates the division, in x*, y, ρ.
    pub excitation: String,
    /// Below this |excitation| the estimate is held.
    pub min_excitation: f64,
    /// Hold time after the excitation returns (s).
    pub hold_s: f64,
}

/// The Φ̇x correction: $P_x x^* + P_y y$.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CorrectionDesign {
    /// `exact`, `none_needed` (Φ constant) or `unavailable`.
    pub status: String,
    /// Why unavailable.
    pub reason: Option<String>,
    /// Φ̇ (k × n).
    pub phi_dot: Vec<Vec<String>>,
    /// P_x (k × k).
    pub px: Vec<Vec<String>>,
    /// P_y (k × p).
    pub py: Vec<Vec<String>>,
}

/// An observer row without feedback.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct OpenLoopRow {
    /// Row (1-based).
    pub row: usize,
    /// The measured signals it integrates (outputs and inputs with a nonzero coefficient).
    pub integrates: Vec<String>,
    /// x*_row computed from the closed-loop rows and y instead of integrated, where
    /// φ_row lies in their span (the alternative structure); `None` where it does not.
    pub reset: Option<String>,
    /// What the structure means for identification.
    pub note: String,
}

/// The design of every observer of `model` at `point` (closed forms hold everywhere), with feedback from the
/// model file unless `overrides` gives poles or gains for a fault.
pub fn design(
    model: &Model,
    point: &Point,
    overrides: &[(String, Override)],
) -> Result<Design, DesignError> {
    for (f, _) in overrides {
        if !model.faults.iter().any(|x| &x.name == f) {
            let hint = crate::model::suggestion(f, model.faults.iter().map(|x| x.name.as_str()));
            return Err(DesignError::UnknownFault(f.clone(), hint));
        }
    }
    let ev = model.evaluate(point)?;
    let numeric = synthesize_all(model, &ev);
    let mut sys = SymSystem::of(model);
    let forms = sys.as_mut().map(|s| closed_forms(model, s));
    let mut rates = IndexMap::new();
    let mut observers = Vec::new();
    let mut missing = Vec::new();
    for (i, res) in numeric.iter().enumerate() {
        let obs = match res {
            Ok(o) => o,
            Err(e) => {
                missing.push(Missing {
                    fault: model.faults[i].name.clone(),
                    reason: e.to_string(),
                });
                continue;
            }
        };
        let cf = match (&mut sys, &forms) {
            (Some(s), Some(f)) => f[i].as_ref().ok().map(|cf| (s, cf)),
            _ => None,
        };
        let spec = overrides
            .iter()
            .rev()
            .find(|(f, _)| *f == model.faults[i].name)
            .map(|(f, o)| (o.clone(), format!("fault {f}")));
        let d = observer_design(model, &ev, obs, cf, spec, &mut rates)?;
        observers.push(d);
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
            .map(|e| (e.name.clone(), e.entry.expr.to_string()))
            .collect(),
        rates,
        observers,
        missing,
    })
}

/// The matrices of one observer as strings, closed form or numeric.
struct Forms {
    n: Vec<String>,
    phi: Vec<Vec<String>>,
    mstar: Vec<Vec<String>>,
    gstar: Vec<Vec<String>>,
    bstar: Vec<String>,
    fv: String,
    reconstruction: Vec<(usize, Expr)>,
}

fn observer_design(
    model: &Model,
    ev: &Evaluated,
    obs: &Observer,
    cf: Option<(&mut SymSystem, &ClosedForm)>,
    spec: Option<(Override, String)>,
    rates: &mut IndexMap<String, String>,
) -> Result<ObserverDesign, DesignError> {
    let fault = &model.faults[obs.fault];
    let mut flags = Vec::new();
    let closed_form = cf.is_some();
    let (forms, corr) = match cf {
        Some((sys, cf)) => {
            let forms = closed_strings(sys, cf, obs);
            let corr = correction_design(model, sys, cf, rates);
            (forms, corr)
        }
        None => {
            flags.push(
                "no closed form: matrices are frozen at the operating point, no Φ̇ correction"
                    .into(),
            );
            (
                numeric_strings(model, obs),
                unavailable("no closed form".into()),
            )
        }
    };
    if corr.status == "unavailable" {
        flags.push(format!(
            "Φ̇x correction unavailable ({}): the observer is exact only for frozen coefficients",
            corr.reason.as_deref().unwrap_or("")
        ));
    }
    let law_expr = |e: &Expr| substitute_states(model, e, &forms.reconstruction).to_string();
    let regressor = law_expr(&fault.regressor.expr);
    let excitation = law_expr(&fault.excitation.expr);
    for (what, e) in [("regressor", &regressor), ("excitation", &excitation)] {
        if let Some(s) = unreconstructed(model, e) {
            flags.push(format!(
                "the {what} needs the state `{s}`, which this observer cannot reconstruct"
            ));
        }
    }
    let min_excitation = fault
        .min_excitation
        .unwrap_or_else(|| 1e-3 * excitation_scale(ev, &fault.excitation.expr));
    let feedback = feedback_design(model, obs, spec)?;
    let integral = feedback.as_ref().is_none_or(|f| f.scheme == "integral");
    if feedback.is_none() {
        flags.push("no feedback: give `poles` or `gains` for this fault".into());
    }
    let open_loop = open_loop_rows(model, obs, feedback.as_ref(), &forms);
    if !open_loop.is_empty() {
        let rows: Vec<String> = open_loop.iter().map(|r| r.row.to_string()).collect();
        let (noun, verb) = if rows.len() == 1 {
            ("row", "integrates")
        } else {
            ("rows", "integrate")
        };
        flags.push(format!(
            "{noun} {} {verb} open loop: a bias of what is integrated makes the estimate drift",
            rows.join(", ")
        ));
    }
    if couples(&corr, obs.entry_row + 1) {
        flags.push(
            "P_x couples the closed-loop rows: the poles hold for frozen coefficients".into(),
        );
    }
    let state_name = |s: usize| model.states[s].name.clone();
    Ok(ObserverDesign {
        fault: fault.name.clone(),
        order: obs.order,
        entry_row: obs.entry_row + 1,
        closed_form,
        N: forms.n,
        Phi: forms.phi,
        Mstar: forms.mstar,
        Gstar: forms.gstar,
        Bstar: forms.bstar,
        fv: forms.fv,
        reconstruction: forms
            .reconstruction
            .iter()
            .map(|(s, e)| (state_name(*s), e.to_string()))
            .collect(),
        feedback,
        identification: IdentificationDesign {
            size: fault.size.clone(),
            unit: fault.unit.clone(),
            from: if integral { "integral" } else { "residual" }.into(),
            regressor,
            excitation,
            min_excitation,
            hold_s: fault.hold_s,
        },
        correction: corr,
        open_loop,
        flags,
    })
}

/// |excitation| at the operating point (1 where it is zero or cannot be evaluated).
fn excitation_scale(ev: &Evaluated, e: &Expr) -> f64 {
    let v = e.eval(&|n| ev.values.get(n).copied()).unwrap_or(0.0).abs();
    if v.is_finite() && v > 0.0 {
        v
    } else {
        1.0
    }
}

/// A state name left in an expression after reconstruction.
fn unreconstructed(model: &Model, e: &str) -> Option<String> {
    let parsed = Expr::parse(e).ok()?;
    let names = parsed.names();
    model
        .states
        .iter()
        .find(|s| names.contains(&s.name) && !model.outputs.contains(&s.name))
        .map(|s| s.name.clone())
}

fn show(atoms: &Atoms, rows: &[Vec<RatFun>]) -> Vec<Vec<String>> {
    rows.iter()
        .map(|r| r.iter().map(|x| atoms.show(x)).collect())
        .collect()
}

fn closed_strings(sys: &SymSystem, cf: &ClosedForm, obs: &Observer) -> Forms {
    let own = &sys.e[obs.fault];
    let fv = cf.phi[obs.entry_row]
        .iter()
        .zip(own)
        .fold(RatFun::zero(), |acc, (a, b)| acc.add(&a.mul(b)));
    Forms {
        n: cf.n.iter().map(|x| sys.atoms.show(x)).collect(),
        phi: show(&sys.atoms, &cf.phi),
        mstar: show(&sys.atoms, &cf.mstar),
        gstar: show(&sys.atoms, &cf.gstar),
        bstar: cf.bstar.iter().map(Expr::to_string).collect(),
        fv: sys.atoms.show(&fv),
        reconstruction: cf.reconstruction.clone(),
    }
}

fn numbers(m: &Mat<f64>) -> Vec<Vec<String>> {
    (0..m.nrows())
        .map(|i| (0..m.ncols()).map(|j| format!("{:e}", m[(i, j)])).collect())
        .collect()
}

fn numeric_strings(model: &Model, obs: &Observer) -> Forms {
    let reconstruction: Vec<(usize, Expr)> = obs
        .reconstruction
        .iter()
        .filter(|r| !model.outputs.contains(&model.states[r.state].name))
        .map(|r| (r.state, reconstruction_in(r, &model.outputs)))
        .collect();
    let bstar = crate::report::bstar(model, &obs.phi)
        .iter()
        .map(|e| substitute_states(model, e, &reconstruction).to_string())
        .collect();
    Forms {
        n: obs.n.iter().map(|x| format!("{x:e}")).collect(),
        phi: numbers(&obs.phi),
        mstar: numbers(&obs.mstar),
        gstar: numbers(&obs.gstar),
        bstar,
        fv: format!("{:e}", obs.fv),
        reconstruction,
    }
}

fn unavailable(reason: String) -> CorrectionDesign {
    CorrectionDesign {
        status: "unavailable".into(),
        reason: Some(reason),
        phi_dot: Vec::new(),
        px: Vec::new(),
        py: Vec::new(),
    }
}

fn correction_design(
    model: &Model,
    sys: &mut SymSystem,
    cf: &ClosedForm,
    rates: &mut IndexMap<String, String>,
) -> CorrectionDesign {
    match correction(model, sys, cf) {
        Ok(c) => {
            for (n, e) in &c.rates {
                rates.insert(n.clone(), e.to_string());
            }
            let status = if c.is_zero() { "none_needed" } else { "exact" };
            correction_strings(&sys.atoms, &c, status)
        }
        Err(e) => unavailable(e.to_string()),
    }
}

fn correction_strings(atoms: &Atoms, c: &Correction, status: &str) -> CorrectionDesign {
    CorrectionDesign {
        status: status.into(),
        reason: None,
        phi_dot: show(atoms, &c.phi_dot),
        px: show(atoms, &c.px),
        py: show(atoms, &c.py),
    }
}

/// Whether P_x feeds x* into the closed-loop rows 1…v.
fn couples(c: &CorrectionDesign, v: usize) -> bool {
    c.px.iter().take(v).flatten().any(|s| s != "0")
}

/// The feedback of one observer from an override or the model file.
fn feedback_design(
    model: &Model,
    obs: &Observer,
    spec: Option<(Override, String)>,
) -> Result<Option<FeedbackDesign>, DesignError> {
    let spec = spec.or_else(|| {
        model.faults[obs.fault].feedback.as_ref().map(|f| match f {
            FeedbackSpec::Poles(p, path) => (Override::Poles(p.clone()), path.clone()),
            FeedbackSpec::Gains(g, path) => (Override::Gains(g.clone()), path.clone()),
        })
    });
    let Some((spec, place)) = spec else {
        return Ok(None);
    };
    let err = |source| DesignError::Feedback {
        place: place.clone(),
        source,
    };
    let (k, v) = (obs.order, obs.entry_row + 1);
    let count = match &spec {
        Override::Poles(p) => p.len(),
        Override::Gains(g) => g.len(),
    };
    let scheme = scheme_for(k, count);
    let (gains, poles) = match spec {
        Override::Poles(p) => (feedback::place(&p, k, v, scheme).map_err(err)?, p),
        Override::Gains(t) => {
            let g = Gains { scheme, t };
            let p = feedback::poles(&g).map_err(err)?;
            (g, p)
        }
    };
    let fb = feedback::feedback(&gains, k, v).map_err(err)?;
    Ok(Some(FeedbackDesign {
        scheme: match scheme {
            Scheme::Integral => "integral",
            Scheme::Proportional => "proportional",
        }
        .into(),
        stable: feedback::is_stable(&poles),
        poles: poles.iter().map(|p| [p.re, p.im]).collect(),
        T: gains.t.clone(),
        feedback: fb.kp.iter().zip(&fb.ki).map(|(a, b)| [*a, *b]).collect(),
        integral_row: fb.integral_row.map(|r| r + 1),
    }))
}

/// The paper's schemes: proportional for a first-order observer given one pole or gain,
/// integral otherwise.
pub fn scheme_for(order: usize, count: usize) -> Scheme {
    if order == 1 && count == 1 {
        Scheme::Proportional
    } else {
        Scheme::Integral
    }
}

const OPEN_LOOP_NOTE: &str = "a constant fault entering row v and a constant error in row v+1 reach the residual only as their sum, so no feedback of r can stabilise this row without losing the identification of constant faults (with an integral in a later row, z → 0 for a constant fault); the paper's scheme relies on matched initial values";

/// The rows past the feedback, what they integrate, and whether they can be reset from y.
fn open_loop_rows(
    model: &Model,
    obs: &Observer,
    fb: Option<&FeedbackDesign>,
    forms: &Forms,
) -> Vec<OpenLoopRow> {
    let last_fed = fb.map_or(obs.entry_row, |f| {
        f.feedback
            .iter()
            .rposition(|r| r[0] != 0.0 || r[1] != 0.0)
            .unwrap_or(0)
    });
    ((last_fed + 1)..obs.order)
        .map(|row| {
            let integrates = forms.mstar[row]
                .iter()
                .zip(&model.outputs)
                .chain(forms.gstar[row].iter().zip(model.inputs.iter().map(|u| &u.name)))
                .filter(|(c, _)| nonzero(c))
                .map(|(_, n)| n.clone())
                .collect();
            let reset = reset_expr(model, obs, row, last_fed);
            OpenLoopRow {
                row: row + 1,
                integrates,
                note: if reset.is_some() {
                    "alternative: compute this row from the closed-loop rows and y (no integration, no drift, identification unchanged)".into()
                } else {
                    OPEN_LOOP_NOTE.into()
                },
                reset,
            }
        })
        .collect()
}

/// Whether an entry string (a closed form or a number) is not zero.
fn nonzero(c: &str) -> bool {
    match c.parse::<f64>() {
        Ok(v) => v != 0.0,
        Err(_) => true,
    }
}

/// x*_row = α·x*_{1..=last_fed} + β·y if φ_row lies in the span of those rows and C.
fn reset_expr(model: &Model, obs: &Observer, row: usize, last_fed: usize) -> Option<String> {
    let n = model.n();
    let rows = last_fed + 1;
    let p = model.p();
    let basis = Mat::from_fn(rows + p, n, |i, j| {
        if i < rows {
            obs.phi[(i, j)]
        } else {
            model.c[(i - rows, j)]
        }
    });
    let target = Mat::from_fn(1, n, |_, j| obs.phi[(row, j)]);
    let coef = &target * pinv(&basis, RANK_RTOL);
    let resid = &target - &coef * &basis;
    let norm = |m: &Mat<f64>| m.norm_l2();
    if norm(&resid) > 1e-9 * norm(&target) {
        return None;
    }
    let names = (0..rows)
        .map(|i| format!("xs{}", i + 1))
        .chain(model.outputs.iter().cloned());
    let terms = (0..rows + p)
        .map(|i| coef[(0, i)])
        .zip(names.map(Expr::Name));
    Some(linear_combination(terms).to_string())
}

/// The gains of one observer, as `lda gains` reports them.
#[derive(Debug, Clone, Serialize)]
pub struct GainsEntry {
    /// Fault name.
    pub fault: String,
    /// Order k.
    pub order: usize,
    /// Row v (1-based) where the fault enters.
    pub entry_row: usize,
    /// Scheme, poles, gains, feedback rows, integral row, stability.
    #[serde(flatten)]
    pub feedback: FeedbackDesign,
    /// Rows (1-based) without feedback.
    pub open_loop_rows: Vec<usize>,
}

/// The report of `lda gains`.
#[derive(Debug, Clone, Serialize)]
pub struct GainsReport {
    /// Model name.
    pub model: String,
    /// One entry per observer with a feedback design.
    pub observers: Vec<GainsEntry>,
    /// Faults without an observer or without poles/gains, with the reason.
    pub missing: Vec<Missing>,
}

impl GainsReport {
    /// The gains part of a design.
    pub fn new(d: &Design) -> GainsReport {
        let mut missing = d.missing.clone();
        let mut observers = Vec::new();
        for o in &d.observers {
            let Some(f) = &o.feedback else {
                missing.push(Missing {
                    fault: o.fault.clone(),
                    reason: "no `poles` or `gains` in the model file and none given".into(),
                });
                continue;
            };
            observers.push(GainsEntry {
                fault: o.fault.clone(),
                order: o.order,
                entry_row: o.entry_row,
                feedback: f.clone(),
                open_loop_rows: o.open_loop.iter().map(|r| r.row).collect(),
            });
        }
        GainsReport {
            model: d.model.clone(),
            observers,
            missing,
        }
    }
}
