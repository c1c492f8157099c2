//! The correction term for time-varying coefficients: $\dot\Phi x$ from $(x^{\ast}, y)$.
//!
//! Eq. 8 makes $\Phi\dot x = F^{\ast}\Phi x + M^{\ast} y + \Phi G u + \Phi B$ exact at every instant, but
//! along a trajectory Φ(ρ(t)) moves, and
//! $$\frac{d}{dt}(\Phi x) = \Phi\dot x + \dot\Phi x .$$
//! An observer built on frozen coefficients drops $\dot\Phi x$. Where every row of
//! $\dot\Phi = \sum_a \frac{\partial \Phi}{\partial a}\ \dot a$ lies in the row space of
//! $[\Phi; C]$, that is $\dot\Phi = P_x \Phi + P_y C$, the term equals
//! $P_x x^{\ast} + P_y y$ up to $P_x e$, and adding it to the observer makes the fault-free error
//! dynamics exactly $\dot e = (F^{\ast} + P_x)e - w(r)$: zero error stays zero along any trajectory.
//!
//! Both Φ̇ and $P_x, P_y$ are derived in closed form: the atoms of Φ are differentiated in
//! time (a signal by its declared derivative, a named expression by the chain rule through
//! its definition, written as a *rate* such as `H_dot`), and $P$ is solved exactly with the
//! rows of C placed first, so that measurements are preferred to observer states where
//! $[\Phi; C]$ has dependent rows (φ₁ = NC always is).

use crate::lang::diff::time_derivative;
use crate::lang::expr::Expr;
use crate::model::{Model, Symbol};
use crate::symbolic::budget::{Budget, Exceeded, Meter, Stage};
use crate::symbolic::ratfun::RatFun;
use crate::symbolic::solve::{solve_within, SolveError};
use crate::synth::closed::{ClosedForm, ClosedFormError};
use crate::synth::SymSystem;
use serde::Serialize;

/// Why the correction term could not be derived.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CorrectionError {
    /// The observer has no closed form, so neither has Φ̇.
    #[error("no closed form")]
    NoClosedForm,
    /// The observer has no closed form, for this reason.
    #[error("no closed form: {0}")]
    Closed(ClosedFormError),
    /// The exact work passed its budget.
    #[error("no closed form: {0}")]
    Budget(Exceeded),
    /// Φ depends on a signal whose time derivative the model does not declare.
    #[error("Φ depends on the signal `{0}`, whose derivative is not declared (`\"derivative\"` in $.signals.{0})")]
    MissingRate(String),
    /// Φ depends on a state (cannot happen for validated models).
    #[error("Φ depends on the state `{0}`")]
    StateDependent(String),
    /// A rate could not be differentiated in closed form.
    #[error("no closed-form time derivative of `{0}`")]
    NoDerivative(String),
    /// A row of Φ̇ is not in the row space of [Φ; C]: the term is not computable.
    #[error("row {row} of dΦ/dt is not a combination of the rows of Φ and C, so Φ̇x cannot be computed from (x*, y)")]
    NotInRowSpace {
        /// The row (1-based).
        row: usize,
    },
    /// The exact elimination failed otherwise.
    #[error("the correction could not be solved: {0}")]
    Solve(SolveError),
}

/// The correction term of one observer in closed form.
#[derive(Debug, Clone)]
pub struct Correction {
    /// Φ̇ (k × n), in the atoms and their rates.
    pub phi_dot: Vec<Vec<RatFun>>,
    /// $P_x$ (k × k): the coefficients of x*.
    pub px: Vec<Vec<RatFun>>,
    /// $P_y$ (k × p): the coefficients of y.
    pub py: Vec<Vec<RatFun>>,
    /// The rates used, `(name, definition)`: `H_dot = -2*l2*(…)*sin(q3)*q3_dot`.
    pub rates: Vec<(String, Expr)>,
}

impl Correction {
    /// Whether Φ is constant along trajectories (no correction needed).
    pub fn is_zero(&self) -> bool {
        self.phi_dot.iter().flatten().all(RatFun::is_zero)
    }
}

/// Whether an observer carries the Φ̇x correction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CorrectionStatus {
    /// Φ moves and $P_x x^{\ast} + P_y y$ is computable: the observer is exact along trajectories.
    Exact,
    /// Φ is constant: nothing to correct.
    NoneNeeded,
    /// Φ moves and the term is not computable: exact only for frozen coefficients.
    Unavailable,
}

impl CorrectionStatus {
    /// The name in the design JSON: `exact`, `none_needed`, `unavailable`.
    pub fn as_str(self) -> &'static str {
        match self {
            CorrectionStatus::Exact => "exact",
            CorrectionStatus::NoneNeeded => "none_needed",
            CorrectionStatus::Unavailable => "unavailable",
        }
    }
}

/// The Φ̇x correction of one observer as expressions: $P_x x^{\ast} + P_y y$.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CorrectionDesign {
    /// Exact, not needed, or unavailable.
    pub status: CorrectionStatus,
    /// Why unavailable.
    #[serde(serialize_with = "crate::wire::display_opt")]
    pub reason: Option<CorrectionError>,
    /// Φ̇ (k × n); empty where unavailable.
    pub phi_dot: Vec<Vec<Expr>>,
    /// P_x (k × k); empty where unavailable.
    pub px: Vec<Vec<Expr>>,
    /// P_y (k × p); empty where unavailable.
    pub py: Vec<Vec<Expr>>,
}

impl CorrectionDesign {
    /// The design of a derived correction, or of the reason there is none.
    pub fn new(c: &Result<Correction, CorrectionError>, sys: &SymSystem) -> CorrectionDesign {
        let Ok(c) = c else {
            return CorrectionDesign::unavailable(c.as_ref().err().cloned());
        };
        let show = |rows: &[Vec<RatFun>]| -> Vec<Vec<Expr>> {
            rows.iter()
                .map(|r| r.iter().map(|x| sys.atoms.expr(x)).collect())
                .collect()
        };
        CorrectionDesign {
            status: if c.is_zero() {
                CorrectionStatus::NoneNeeded
            } else {
                CorrectionStatus::Exact
            },
            reason: None,
            phi_dot: show(&c.phi_dot),
            px: show(&c.px),
            py: show(&c.py),
        }
    }

    /// No correction needed: Φ is constant along every trajectory (the numeric design of a
    /// model whose F and fault columns do not depend on signals).
    pub fn none_needed() -> CorrectionDesign {
        CorrectionDesign {
            status: CorrectionStatus::NoneNeeded,
            ..CorrectionDesign::unavailable(None)
        }
    }

    /// No correction, for `reason`.
    pub fn unavailable(reason: Option<CorrectionError>) -> CorrectionDesign {
        CorrectionDesign {
            status: CorrectionStatus::Unavailable,
            reason,
            phi_dot: Vec::new(),
            px: Vec::new(),
            py: Vec::new(),
        }
    }

    /// $P_x$ and $P_y$ of an observer of order `k` with `p` outputs, if `apply` and the
    /// correction exists; zeros otherwise (the paper's frozen observer).
    pub fn terms(&self, apply: bool, k: usize, p: usize) -> (Vec<Vec<Expr>>, Vec<Vec<Expr>>) {
        if apply && !self.px.is_empty() {
            (self.px.clone(), self.py.clone())
        } else {
            (
                vec![vec![Expr::Num(0.0); k]; k],
                vec![vec![Expr::Num(0.0); p]; k],
            )
        }
    }

    /// Whether P_x feeds x* into the rows `..rows` (the closed-loop rows 1…v).
    pub fn couples(&self, rows: usize) -> bool {
        self.px.iter().take(rows).flatten().any(|e| !e.is_zero())
    }
}

/// The correction of the observer `cf` within the default [`Budget`]; `sys` gains the rate
/// atoms.
///
/// Parameters: the model, its symbolic system (shared with the closed forms) and one closed
/// form. Returns $\dot\Phi$, $P_x$, $P_y$ with the rate definitions, or why there is none.
pub fn correction(
    model: &Model,
    sys: &mut SymSystem,
    cf: &ClosedForm,
) -> Result<Correction, CorrectionError> {
    correction_within(model, sys, cf, &mut Budget::default().meter())
}

/// As [`correction`], the exact work counted on `meter`.
pub fn correction_within(
    model: &Model,
    sys: &mut SymSystem,
    cf: &ClosedForm,
    meter: &mut Meter,
) -> Result<Correction, CorrectionError> {
    let mut rates = Vec::new();
    let mut atom_rates: Vec<(usize, RatFun)> = Vec::new();
    let used: std::collections::BTreeSet<usize> = cf
        .phi
        .iter()
        .flatten()
        .flat_map(|r| r.num().vars().into_iter().chain(r.den().vars()))
        .collect();
    for a in used {
        if let Some(rate) = atom_rate(model, sys, a, &mut rates)? {
            atom_rates.push((a, rate));
        }
    }
    let phi_dot: Vec<Vec<RatFun>> = cf
        .phi
        .iter()
        .map(|row| row.iter().map(|r| total(r, &atom_rates, meter)).collect())
        .collect::<Result<_, _>>()
        .map_err(CorrectionError::Budget)?;
    let (px, py) = row_space(sys, &cf.phi, &phi_dot, meter)?;
    Ok(Correction {
        phi_dot,
        px,
        py,
        rates,
    })
}

/// d/dt of one entry: Σ_a ∂r/∂a · ȧ.
fn total(
    r: &RatFun,
    atom_rates: &[(usize, RatFun)],
    meter: &mut Meter,
) -> Result<RatFun, Exceeded> {
    let mut acc = RatFun::zero();
    for (a, rate) in atom_rates {
        // The quotient rule multiplies numerator and denominator crosswise.
        meter.ratfun_product(r, r, Stage::Correction)?;
        let d = r.derivative(*a);
        if !d.is_zero() {
            meter.ratfun_product(&d, rate, Stage::Correction)?;
            let t = d.mul(rate);
            meter.ratfun_product(&acc, &t, Stage::Correction)?;
            acc = acc.add(&t);
        }
    }
    Ok(acc)
}

/// The time derivative of atom `a` as a rational function of atoms, `None` for constants.
fn atom_rate(
    model: &Model,
    sys: &mut SymSystem,
    a: usize,
    rates: &mut Vec<(String, Expr)>,
) -> Result<Option<RatFun>, CorrectionError> {
    let name = sys.atoms.names()[a].clone();
    if let Some(def) = sys.atoms.definition(a).cloned() {
        let d = time_derivative(&def, &|n| symbol_rate(model, n))
            .ok_or_else(|| CorrectionError::NoDerivative(name.clone()))?;
        return sys
            .atoms
            .ratfun(&d)
            .map(Some)
            .ok_or(CorrectionError::NoDerivative(name));
    }
    match model.symbol(&name) {
        Some(Symbol::Parameter(_)) | None | Some(Symbol::Input(_)) => Ok(None),
        Some(Symbol::State(_)) => Err(CorrectionError::StateDependent(name)),
        Some(Symbol::Signal(i)) => match &model.signals[i].derivative {
            Some(d) => Ok(Some(RatFun::var(sys.atoms.var(d)))),
            None => Err(CorrectionError::MissingRate(name)),
        },
        Some(Symbol::Expression(i)) => {
            let def = &model.expressions[i].entry.expr;
            missing_rate(model, def)?;
            let d = time_derivative(def, &|n| symbol_rate(model, n))
                .ok_or_else(|| CorrectionError::NoDerivative(name.clone()))?;
            let rate_name = fresh_name(model, &format!("{name}_dot"));
            rates.push((rate_name.clone(), d));
            Ok(Some(RatFun::var(sys.atoms.var(&rate_name))))
        }
    }
}

/// The first signal under `e` (through named expressions) without a declared derivative.
fn missing_rate(model: &Model, e: &Expr) -> Result<(), CorrectionError> {
    for n in model.dependencies(e) {
        match model.symbol(&n) {
            Some(Symbol::Signal(i)) if model.signals[i].derivative.is_none() => {
                return Err(CorrectionError::MissingRate(n))
            }
            Some(Symbol::State(_)) => return Err(CorrectionError::StateDependent(n)),
            _ => {}
        }
    }
    Ok(())
}

/// d/dt of a model symbol for the chain rule: a signal's derivative, a named expression's
/// derivative through its definition, nothing for constants.
pub fn symbol_rate(model: &Model, name: &str) -> Option<Expr> {
    match model.symbol(name)? {
        Symbol::Signal(i) => model.signals[i].derivative.clone().map(Expr::Name),
        Symbol::Expression(i) => {
            time_derivative(&model.expressions[i].entry.expr, &|n| symbol_rate(model, n))
        }
        _ => None,
    }
}

/// `base` if no symbol has that name, else `base_2`, `base_3`, ….
fn fresh_name(model: &Model, base: &str) -> String {
    (1..)
        .map(|i| {
            if i == 1 {
                base.to_string()
            } else {
                format!("{base}_{i}")
            }
        })
        .find(|n| model.symbol(n).is_none())
        .unwrap_or_else(|| base.to_string())
}

/// Solve $\dot\varphi_i = \sum_l b_l C_l + \sum_j a_j \varphi_j$ row by row, C first.
#[allow(clippy::type_complexity)]
fn row_space(
    sys: &SymSystem,
    phi: &[Vec<RatFun>],
    phi_dot: &[Vec<RatFun>],
    meter: &mut Meter,
) -> Result<(Vec<Vec<RatFun>>, Vec<Vec<RatFun>>), CorrectionError> {
    let (k, p) = (phi.len(), sys.c.len());
    let n = sys.f.len();
    // Column `col` of the state space is one equation; unknowns are [b (p), a (k)].
    let a: Vec<Vec<RatFun>> = (0..n)
        .map(|col| {
            sys.c
                .iter()
                .map(|r| r[col].clone())
                .chain(phi.iter().map(|r| r[col].clone()))
                .collect()
        })
        .collect();
    let mut px = Vec::with_capacity(k);
    let mut py = Vec::with_capacity(k);
    for (i, row) in phi_dot.iter().enumerate() {
        if row.iter().all(RatFun::is_zero) {
            px.push(vec![RatFun::zero(); k]);
            py.push(vec![RatFun::zero(); p]);
            continue;
        }
        let sol = solve_within(&a, row, meter).map_err(|e| match e {
            SolveError::Inconsistent => CorrectionError::NotInRowSpace { row: i + 1 },
            SolveError::Budget(b) => CorrectionError::Budget(b),
            other => CorrectionError::Solve(other),
        })?;
        py.push(sol.x[..p].to_vec());
        px.push(sol.x[p..].to_vec());
    }
    Ok((px, py))
}
