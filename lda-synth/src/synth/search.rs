//! Numeric LDA synthesis: the least-order diagnostic observer of each fault (eq. 6–8).
//!
//! For k = 1, 2, …, n the chain end and the decoupling conditions $\Phi E_j = 0$ (every other
//! fault j and every unknown input) form one homogeneous system $A_k v = 0$ in
//! $v = [N, m_1, \dots, m_k]$ (see [`crate::linalg::chain`]). Its null space, computed on the
//! equilibrated system so that rank decisions do not depend on units, holds every linear
//! observer of order k. The logic-dynamic condition then decides each nonlinear row $b_r$ of B:
//! it is *annihilated* when $\Phi_{:,r} = 0$, *admissible* when every state it depends on
//! lies in the row space of $[\Phi; C]$ (so $B^{\ast} = \Phi B$ is a function of $(x^{\ast}, y, \rho)$),
//! and *blocking* otherwise. The least k with a solution that sees its own fault
//! ($\Phi E_i \ne 0$) and has no blocking term is the observer's order.
//!
//! **Choices.** Where the null space at the least order has more than one dimension, rows
//! whose terms depend on unmeasured states are first annihilated where that keeps the fault
//! visible (larger sets of rows first, then by row order), and within what remains the
//! direction of greatest sensitivity to the own fault is taken: the leading right singular
//! vector of $v \mapsto \Phi E_i$ on the null space. N is scaled so that its first nonzero
//! entry is 1.
//!
//! **Checks and bounds.** An observer is accepted only if it satisfies eq. 8 to
//! [`Tolerances::eq8`] (relative, column by column, to the size of the terms, so independent
//! of units); otherwise the order fails with [`Why::Residual`], which names the residual and the
//! conditioning, and the search goes on. The work is bounded at scale: the Krylov blocks of
//! the chain are computed once ([`crate::linalg::chain::Krylov`]); solutions of order k are solutions
//! of order k + 1, so the least order with any is found by bisection on the rank; and where
//! every solution is a multiple $c(s)\,b(s)$ of a single one (one output, or two and a
//! decoupled column that reaches them), a structural failure of b settles every higher order.

use crate::lang::expr::{linear_combination, Expr};
use crate::linalg::chain::{shift_matrix, Chain, Krylov};
use crate::linalg::nullspace::{
    equilibrate, null_space, null_space_equilibrated, pinv, rank_equilibrated, NullSpace, RANK_RTOL,
};
use crate::model::{Evaluated, Model};
use faer::Mat;
use std::collections::BTreeSet;
use std::fmt;

/// Relative tolerance below which a computed quantity (a column of Φ, the fault's image
/// ΦE, a reconstruction residual) counts as zero.
pub const ZERO_RTOL: f64 = 1e-9;

/// Largest relative eq. 8 residual ([`Eq8Residual::max`]) of an accepted observer. A correct
/// observer's residual is rounding (1e-16 … 1e-13 on the servo); a residual of 1e-9 and
/// more means that the rank or zero decisions were wrong for the scales of the problem.
pub const EQ8_RTOL: f64 = 1e-9;

/// The tolerances of the synthesis, relative and so independent of the units of the states.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerances {
    /// Rank decisions on equilibrated matrices: a singular value below `rank · s_max` is zero.
    pub rank: f64,
    /// A computed entry (of Φ, ΦE, a reconstruction residual) below `zero` times the size of
    /// its terms is zero.
    pub zero: f64,
    /// An observer whose relative eq. 8 residual exceeds `eq8` is not accepted.
    pub eq8: f64,
}

impl Default for Tolerances {
    fn default() -> Self {
        Tolerances {
            rank: RANK_RTOL,
            zero: ZERO_RTOL,
            eq8: EQ8_RTOL,
        }
    }
}

/// How a nonlinear row of B enters an observer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum TermStatus {
    /// $\Phi_{:,r} = 0$: the term does not enter the observer.
    Annihilated,
    /// The term enters, and every state it depends on is computable from $(x^{\ast}, y)$.
    Admissible,
    /// The term enters and depends on a state the observer cannot compute.
    Blocking,
}

impl fmt::Display for TermStatus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl TermStatus {
    /// Lower-case name for output.
    pub fn as_str(self) -> &'static str {
        match self {
            TermStatus::Annihilated => "annihilated",
            TermStatus::Admissible => "admissible",
            TermStatus::Blocking => "blocking",
        }
    }
}

/// One nonlinear row of B in one observer.
#[derive(Debug, Clone, PartialEq)]
pub struct Term {
    /// State row r of B (0-based).
    pub row: usize,
    /// Its status.
    pub status: TermStatus,
    /// States the term depends on (0-based).
    pub depends_on: Vec<usize>,
    /// States it depends on that the observer cannot compute (blocking terms).
    pub missing: Vec<usize>,
}

/// A state computed from the observer: $x_s = \alpha x^{\ast} + \beta y$.
#[derive(Debug, Clone, PartialEq)]
pub struct Reconstruction {
    /// The state (0-based).
    pub state: usize,
    /// Coefficients of $x^{\ast}$ (length k).
    pub xstar: Vec<f64>,
    /// Coefficients of y (length p).
    pub y: Vec<f64>,
}

/// Residuals of eq. 8, each relative, column by column, to the size of its terms (so that
/// they do not depend on the units of the states).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Eq8Residual {
    /// $C^{\ast}\Phi - NC$.
    pub output: f64,
    /// $\Phi F - F^{\ast}\Phi - M^{\ast}C$.
    pub dynamics: f64,
    /// $G^{\ast} - \Phi G$.
    pub input: f64,
}

impl Eq8Residual {
    /// The largest of the three.
    pub fn max(&self) -> f64 {
        self.output.max(self.dynamics).max(self.input)
    }
}

/// A diagnostic observer of one fault at one point.
#[derive(Debug, Clone)]
pub struct Observer {
    /// Index of the fault in the model.
    pub fault: usize,
    /// Order k.
    pub order: usize,
    /// N (length p), first nonzero entry 1.
    pub n: Vec<f64>,
    /// Φ (k × n).
    pub phi: Mat<f64>,
    /// F* (k × k shift).
    pub fstar: Mat<f64>,
    /// M* (k × p).
    pub mstar: Mat<f64>,
    /// G* = ΦG (k × m).
    pub gstar: Mat<f64>,
    /// ΦE_i, the image of the own fault (length k).
    pub fault_image: Vec<f64>,
    /// First chain row (0-based) where the fault enters: v − 1 in the paper's numbering.
    pub entry_row: usize,
    /// $f_v$, the fault's coefficient in that row.
    pub fv: f64,
    /// Every nonlinear row of B.
    pub nonlinear: Vec<Term>,
    /// The states that admissible terms need, computed from $(x^{\ast}, y)$.
    pub reconstruction: Vec<Reconstruction>,
    /// Residuals of eq. 8.
    pub eq8: Eq8Residual,
    /// Dimension of the null space of the chain and decoupling equations at this order.
    pub null_dim: usize,
    /// Dimension left after the chosen annihilations; > 1 means a choice was made.
    pub feasible_dim: usize,
    /// Rows of B annihilated by choice rather than by the decoupling itself.
    pub annihilated_by_choice: Vec<usize>,
    /// Smallest kept and largest dropped singular value (relative) of the final system:
    /// the margin of the rank decision.
    pub rank_gap: (f64, f64),
    /// The faults its residual sees (0-based): ΦE_j ≠ 0, or, for a sensor fault, the output
    /// used in N or M*.
    pub sees: Vec<usize>,
    /// The faults it was made blind to (0-based).
    pub blind: Vec<usize>,
    /// The outputs it may use (0-based); N and M* are zero elsewhere.
    pub outputs: Vec<usize>,
    /// Where the solutions formed a space of this dimension, the sparsest observer was taken
    /// in it (entries of N and M* set to zero one at a time while an observer remained), which
    /// is unique and so a rational function of the model's symbols.
    pub sparsest_of: Option<usize>,
}

/// What one observer must do: a row of Varga's structure matrix (the faults it must be blind
/// to, those it must see) with the outputs it may use.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Spec {
    /// Faults it must be blind to (0-based). Blind to a sensor fault, it does not use the output.
    pub blind: Vec<usize>,
    /// Faults it must see (0-based).
    pub sensitive: Vec<usize>,
    /// The outputs it may use (0-based); `None`: every output.
    pub outputs: Option<Vec<usize>>,
    /// Unknown inputs it need not be blind to (0-based); it is blind to every other one.
    pub unknown_inputs_seen: Vec<usize>,
    /// Rows of B (0-based) taken as absent: what-ifs that explain a failure.
    pub without_terms: Vec<usize>,
    /// The fault whose size it identifies: the states of its regressor are reconstructed and,
    /// for a sensor fault, a constant bias must reach the last chain row.
    pub identifies: Option<usize>,
}

impl Spec {
    /// The identification observer of `fault`: blind to every other fault and unknown input,
    /// on the outputs the model file allows it.
    pub fn identification(model: &Model, fault: usize) -> Spec {
        Spec {
            blind: (0..model.faults.len()).filter(|&j| j != fault).collect(),
            sensitive: vec![fault],
            outputs: model.faults.get(fault).and_then(|f| f.outputs.clone()),
            identifies: Some(fault),
            ..Spec::default()
        }
    }

    /// A residual blind to `blind` (and every unknown input) and sensitive to every other fault.
    pub fn residual(model: &Model, blind: &[usize], outputs: Option<Vec<usize>>) -> Spec {
        Spec {
            blind: blind.to_vec(),
            sensitive: (0..model.faults.len())
                .filter(|j| !blind.contains(j))
                .collect(),
            outputs,
            ..Spec::default()
        }
    }

    /// A detection observer of `fault`: blind to the unknown inputs only.
    pub fn detection(fault: usize) -> Spec {
        Spec {
            sensitive: vec![fault],
            ..Spec::default()
        }
    }

    /// The outputs an observer of this spec may use (0-based, ascending): its own, less those
    /// of the sensor faults it must be blind to.
    pub fn allowed_outputs(&self, model: &Model) -> Vec<usize> {
        let dropped: Vec<usize> = self
            .blind
            .iter()
            .filter_map(|&j| model.faults.get(j).and_then(|f| f.sensor))
            .collect();
        let mut all = self
            .outputs
            .clone()
            .unwrap_or_else(|| (0..model.p()).collect());
        all.retain(|j| !dropped.contains(j) && *j < model.p());
        all.sort_unstable();
        all.dedup();
        all
    }

    /// The fault an observer of this spec is reported under.
    fn primary(&self) -> usize {
        self.identifies
            .or_else(|| self.sensitive.first().copied())
            .unwrap_or(0)
    }
}

/// Why no observer of some order exists.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Why {
    /// The chain end and the decoupling conditions admit only v = 0.
    ZeroSolution,
    /// Annihilating these rows of B (0-based) leaves only v = 0.
    NothingLeft(Vec<usize>),
    /// Every solution has N = 0: a lower-order observer shifted down the chain.
    OnlyShifted,
    /// Every solution is blind to the fault (ΦE_i = 0).
    Blind,
    /// Annihilating these rows of B (0-based) makes the fault unseen.
    BlindAfter(Vec<usize>),
    /// Row `row` of B (0-based) enters the observer and needs states it cannot compute.
    Blocking {
        /// The row of B.
        row: usize,
        /// The states it needs that are not computable from (x*, y).
        states: Vec<String>,
    },
    /// The observer found does not satisfy eq. 8 to the tolerance: the numbers of the
    /// problem are too badly conditioned for the rank and zero decisions at this order.
    Residual(Conditioning),
    /// Every solution is a polynomial multiple of the single one of this lower order, which
    /// failed for a structural reason: the same reason holds here.
    MultipleOf(usize),
    /// Every solution is blind to this fault, which the observer must see.
    BlindTo(String),
    /// The observer must see a fault of this output but may not use the output.
    SensorUnused(String),
    /// A constant bias of this output leaves no steady residual (the output does not enter
    /// the last row of M*), so its size cannot be identified at this order.
    BiasUnseen(String),
}

impl Why {
    /// Whether the reason is structural (it holds for every multiple of the solution), not
    /// numerical ([`Why::Residual`]) or a matter of the direction chosen ([`Why::OnlyShifted`]).
    pub fn is_structural(&self) -> bool {
        !matches!(
            self,
            Why::Residual(_) | Why::OnlyShifted | Why::ZeroSolution | Why::BiasUnseen(_)
        )
    }
}

/// The numbers behind a rejected observer: its eq. 8 residual and why it may be large.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Conditioning {
    /// The relative eq. 8 residual ([`Eq8Residual::max`]).
    pub residual: f64,
    /// The tolerance it exceeds ([`Tolerances::eq8`]).
    pub tolerance: f64,
    /// Condition number of the equilibrated chain and decoupling equations on the rows kept
    /// (the inverse of the smallest singular value kept, relative to the largest).
    pub condition: f64,
    /// Largest over smallest magnitude of the nonzero entries of F at the point.
    pub spread: f64,
}

// Reasons are compared to merge repeats; a NaN residual (never produced) would stay unmerged.
impl Eq for Conditioning {}

impl fmt::Display for Why {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Why::ZeroSolution => {
                f.write_str("the chain and decoupling equations have only the zero solution")
            }
            Why::NothingLeft(rows) => write!(
                f,
                "annihilating rows {} of B leaves no solution",
                rows_1based(rows)
            ),
            Why::OnlyShifted => {
                f.write_str("only N = 0 solutions (a lower-order observer shifted down the chain)")
            }
            Why::Blind => f.write_str("every solution is blind to the fault"),
            Why::BlindAfter(rows) => write!(
                f,
                "annihilating rows {} of B leaves the fault unseen",
                rows_1based(rows)
            ),
            Why::Blocking { row, states } => write!(
                f,
                "row {} of B is blocking ({} cannot be computed from x* and y)",
                row + 1,
                states.join(", ")
            ),
            Why::Residual(c) => write!(f, "{c}"),
            Why::MultipleOf(k) => write!(
                f,
                "every solution is a multiple of the single one of order {k}, so the reasons there hold"
            ),
            Why::BlindTo(fault) => write!(f, "every solution is blind to `{fault}`"),
            Why::SensorUnused(output) => write!(
                f,
                "the fault of output `{output}` cannot be seen by an observer that may not use it"
            ),
            Why::BiasUnseen(output) => write!(
                f,
                "a constant bias of `{output}` leaves no steady residual (it does not enter the \
                 last row of M*), so its size cannot be identified"
            ),
        }
    }
}

impl fmt::Display for Conditioning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "the observer found violates eq. 8 (relative residual {:.1e} > tolerance {:.0e}; \
             condition number {:.1e} of the equilibrated equations, entries of F spanning \
             {:.1e}): the rank and zero decisions at this order do not hold at these scales",
            self.residual, self.tolerance, self.condition, self.spread
        )
    }
}

/// What failed at one observer order: one reason per choice of annihilated rows tried.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Attempt {
    /// The order k.
    pub order: usize,
    /// Why each choice failed (consecutive repeats merged).
    pub reasons: Vec<Why>,
}

/// Why a fault has no observer: what failed at each order 1…n.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NoObserver {
    /// Index of the fault in the model.
    pub fault: usize,
    /// One entry per order tried.
    pub attempts: Vec<Attempt>,
}

impl fmt::Display for Attempt {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "order {}: ", self.order)?;
        for (j, why) in self.reasons.iter().enumerate() {
            if j > 0 {
                f.write_str(", ")?;
            }
            write!(f, "{why}")?;
        }
        Ok(())
    }
}

impl fmt::Display for NoObserver {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "no observer up to order {}: ", self.attempts.len())?;
        for (i, a) in self.attempts.iter().enumerate() {
            if i > 0 {
                f.write_str("; ")?;
            }
            write!(f, "{a}")?;
        }
        Ok(())
    }
}

impl std::error::Error for NoObserver {}

/// The least-order observer of fault `fault` on the whole model, undecomposed, or the
/// reasons why there is none up to order n.
///
/// Every solution of order k is one of order k + 1 (shifted down the chain with N = 0), so
/// the orders with only the zero solution come first: the least order with a solution is
/// found by a doubling and bisection search on the rank alone, and only from there on is
/// every order examined in full.
pub fn synthesize_whole(
    model: &Model,
    ev: &Evaluated,
    fault: usize,
    tol: &Tolerances,
) -> Result<Observer, NoObserver> {
    synthesize_spec(model, ev, &Spec::identification(model, fault), tol)
}

/// The least-order observer that does what `spec` asks, or the reasons why there is none up
/// to order n (as [`super::synthesize`], which is the identification spec of one fault).
pub fn synthesize_spec(
    model: &Model,
    ev: &Evaluated,
    spec: &Spec,
    tol: &Tolerances,
) -> Result<Observer, NoObserver> {
    let fault = spec.primary();
    let problem = Problem::new(model, ev, spec, *tol);
    let n = model.n();
    if let Some(output) = problem.unusable_sensor(model) {
        return Err(NoObserver {
            fault,
            attempts: (1..=n)
                .map(|order| Attempt {
                    order,
                    reasons: vec![Why::SensorUnused(output.clone())],
                })
                .collect(),
        });
    }
    let first = problem.least_solvable_order().unwrap_or(n + 1);
    let mut attempts: Vec<Attempt> = (1..first.min(n + 1))
        .map(|order| Attempt {
            order,
            reasons: vec![Why::ZeroSolution],
        })
        .collect();
    let single = problem.single_generator();
    for k in first..=n {
        let (reasons, dim) = match problem.at_order(k) {
            Ok(obs) => return Ok(obs),
            Err(failure) => failure,
        };
        // With a single generator b of least order, every solution c(s)·b of a higher order
        // has the rows of Φ(b) combined (a Toeplitz matrix of c of full column rank): the same
        // row space, annihilated columns and image of the fault, so the same structural
        // verdict. Numerical failures (a residual) may still go at a higher order.
        let settled = single && dim == 1 && reasons.iter().all(Why::is_structural);
        attempts.push(Attempt { order: k, reasons });
        if settled {
            attempts.extend((k + 1..=n).map(|order| Attempt {
                order,
                reasons: vec![Why::MultipleOf(k)],
            }));
            break;
        }
    }
    Err(NoObserver { fault, attempts })
}

/// B* = ΦB, row by row, as expressions of the model's symbols with Φ's numbers.
pub fn bstar(model: &Model, phi: &Mat<f64>) -> Vec<Expr> {
    (0..phi.nrows())
        .map(|i| {
            linear_combination(
                model
                    .b
                    .iter()
                    .enumerate()
                    .filter(|(_, b)| !b.expr.is_zero())
                    .map(|(r, b)| (phi[(i, r)], b.expr.clone())),
            )
        })
        .collect()
}

impl Observer {
    /// B* = ΦB as expressions of the states ([`bstar`]).
    pub fn bstar(&self, model: &Model) -> Vec<Expr> {
        bstar(model, &self.phi)
    }

    /// The reconstructions of the states that are not outputs themselves, as expressions of
    /// `xs1 … xsk` and the output names.
    pub fn reconstructions(&self, model: &Model) -> Vec<(usize, Expr)> {
        self.reconstruction
            .iter()
            .filter(|r| !model.outputs.contains(&model.states[r.state].name))
            .map(|r| (r.state, r.expr(&model.outputs)))
            .collect()
    }
}

impl Reconstruction {
    /// $\alpha x^{\ast} + \beta y$ in the names `xs_i` (x*_i) and `outputs` (y), coefficients
    /// within 1e-12 of 0 or ±1 rounded to them.
    pub fn expr(&self, outputs: &[String]) -> Expr {
        let xs = self
            .xstar
            .iter()
            .enumerate()
            .map(|(i, c)| (*c, Expr::Name(format!("xs{}", i + 1))));
        let ys = self
            .y
            .iter()
            .zip(outputs)
            .map(|(c, n)| (*c, Expr::Name(n.clone())));
        let scale = self
            .xstar
            .iter()
            .chain(&self.y)
            .fold(0.0f64, |a, c| a.max(c.abs()));
        linear_combination(xs.chain(ys).map(|(c, e)| (clean(c, scale), e)))
    }
}

/// Round away floating dust for display: |c| below 1e-12 of the largest coefficient becomes 0,
/// and c within 1e-12 of ±1 becomes ±1.
fn clean(c: f64, scale: f64) -> f64 {
    if c.abs() < 1e-12 * scale {
        0.0
    } else if (c.abs() - 1.0).abs() < 1e-12 {
        c.signum()
    } else {
        c
    }
}

/// How a fault reaches an observer of the outputs it may use.
#[derive(Debug, Clone)]
enum Target {
    /// An actuator fault: its column of E.
    Column(Vec<f64>),
    /// A sensor fault of the output with this index among the observer's outputs.
    Output(usize),
    /// A sensor fault of an output the observer may not use.
    Unused,
}

/// The data of one observer's synthesis.
struct Problem<'a> {
    ev: &'a Evaluated,
    fault: usize,
    spec: Spec,
    /// The outputs the observer may use (indices into the model's) and their rows of C.
    outputs: Vec<usize>,
    c: Mat<f64>,
    /// Columns the observer must be decoupled from (faults, unknown inputs).
    others: Vec<Vec<f64>>,
    /// How each fault of the model reaches the observer.
    targets: Vec<Target>,
    output_names: Vec<String>,
    fault_names: Vec<String>,
    /// Nonlinear rows of B with the states they depend on.
    terms: Vec<(usize, Vec<usize>)>,
    /// States of the own fault's regressor and excitation.
    law_states: Vec<usize>,
    state_names: Vec<String>,
    tol: Tolerances,
    /// $K_0 \dots K_n$ of (F, C), shared by every order.
    krylov: Krylov,
    /// Largest over smallest nonzero magnitude in F, for the report of a rejected observer.
    spread: f64,
}

fn column(m: &Mat<f64>, j: usize) -> Vec<f64> {
    (0..m.nrows()).map(|i| m[(i, j)]).collect()
}

fn unit(n: usize, r: usize) -> Vec<f64> {
    (0..n).map(|i| if i == r { 1.0 } else { 0.0 }).collect()
}

fn stack(blocks: &[&Mat<f64>], ncols: usize) -> Mat<f64> {
    let nrows = blocks.iter().map(|b| b.nrows()).sum();
    let mut out = Mat::zeros(nrows, ncols);
    let mut at = 0;
    for b in blocks {
        for i in 0..b.nrows() {
            for j in 0..ncols {
                out[(at + i, j)] = b[(i, j)];
            }
        }
        at += b.nrows();
    }
    out
}

/// Largest over smallest magnitude of the nonzero entries of `m` (1 without any).
fn spread(m: &Mat<f64>) -> f64 {
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for j in 0..m.ncols() {
        for x in m
            .col_as_slice(j)
            .iter()
            .map(|x| x.abs())
            .filter(|x| *x > 0.0)
        {
            lo = lo.min(x);
            hi = hi.max(x);
        }
    }
    if hi > 0.0 {
        hi / lo
    } else {
        1.0
    }
}

/// Frobenius norm.
fn frob(m: &Mat<f64>) -> f64 {
    let mut s = 0.0;
    for j in 0..m.ncols() {
        for i in 0..m.nrows() {
            s += m[(i, j)] * m[(i, j)];
        }
    }
    s.sqrt()
}

/// The leading right singular vector of `m` (the first unit vector if m has no rows).
fn leading_right_vector(m: &Mat<f64>) -> Vec<f64> {
    match m.svd() {
        Ok(svd) if m.nrows() > 0 => column(&svd.V().to_owned(), 0),
        _ => unit(m.ncols(), 0),
    }
}

impl<'a> Problem<'a> {
    fn new(model: &'a Model, ev: &'a Evaluated, spec: &Spec, tol: Tolerances) -> Self {
        let sensor = |j: usize| model.faults.get(j).and_then(|f| f.sensor);
        let outputs = spec.allowed_outputs(model);
        let c = Mat::from_fn(outputs.len(), ev.c.ncols(), |i, s| ev.c[(outputs[i], s)]);
        let others = spec
            .blind
            .iter()
            .filter(|&&j| sensor(j).is_none() && j < ev.e.ncols())
            .map(|&j| column(&ev.e, j))
            .chain(
                (0..ev.w.ncols())
                    .filter(|j| !spec.unknown_inputs_seen.contains(j))
                    .map(|j| column(&ev.w, j)),
            )
            .collect();
        let targets = (0..ev.e.ncols())
            .map(|j| match sensor(j) {
                Some(o) => outputs
                    .iter()
                    .position(|x| *x == o)
                    .map_or(Target::Unused, Target::Output),
                None => Target::Column(column(&ev.e, j)),
            })
            .collect();
        let terms = model
            .b
            .iter()
            .enumerate()
            .filter(|(r, e)| !e.expr.is_zero() && !spec.without_terms.contains(r))
            .map(|(r, e)| (r, model.state_deps(&e.expr).into_iter().collect()))
            .collect();
        let mut law_states = BTreeSet::new();
        if let Some(law) = spec.identifies.and_then(|f| model.faults.get(f)) {
            law_states.extend(model.state_deps(&law.regressor.expr));
            law_states.extend(model.state_deps(&law.excitation.expr));
        }
        Problem {
            ev,
            fault: spec.primary(),
            spec: spec.clone(),
            krylov: Krylov::new(&ev.f, &c, ev.f.nrows()),
            outputs,
            c,
            law_states: law_states.into_iter().collect(),
            others,
            targets,
            output_names: model.outputs.clone(),
            fault_names: model.faults.iter().map(|f| f.name.clone()).collect(),
            terms,
            state_names: model.states.iter().map(|s| s.name.clone()).collect(),
            tol,
            spread: spread(&ev.f),
        }
    }

    /// The output of a sensor fault the observer must see but may not use, if any.
    fn unusable_sensor(&self, model: &Model) -> Option<String> {
        self.spec
            .sensitive
            .iter()
            .find_map(|&f| match self.targets.get(f) {
                Some(Target::Unused) => model.faults[f].sensor.map(|o| model.outputs[o].clone()),
                _ => None,
            })
    }

    /// The rows of `v ↦` (what fault `f` adds to the residual) at the chain's order: ΦE_f
    /// for an actuator fault; for a sensor fault the unknowns of its output in N and M*, or,
    /// where its constant size is identified, in the last row of M* alone.
    fn sens_rows(&self, chain: &Chain, f: usize) -> Mat<f64> {
        let nv = chain.unknowns();
        match &self.targets[f] {
            Target::Column(w) => chain.column_rows(w),
            Target::Output(j) => {
                let blocks: Vec<usize> = if self.spec.identifies == Some(f) {
                    vec![chain.k]
                } else {
                    (0..=chain.k).collect()
                };
                Mat::from_fn(blocks.len(), nv, |i, c| {
                    if c == blocks[i] * chain.p + j {
                        1.0
                    } else {
                        0.0
                    }
                })
            }
            Target::Unused => Mat::zeros(0, nv),
        }
    }

    fn n(&self) -> usize {
        self.ev.f.nrows()
    }

    /// Whether state s is measured directly (a row of C proportional to e_s).
    fn measured(&self, s: usize) -> bool {
        let c = &self.c;
        (0..c.nrows())
            .any(|i| c[(i, s)] != 0.0 && (0..c.ncols()).all(|j| j == s || c[(i, j)] == 0.0))
    }

    /// Rows of B that may need annihilating: those depending on an unmeasured state.
    fn candidates(&self) -> Vec<usize> {
        self.terms
            .iter()
            .filter(|(_, deps)| deps.iter().any(|&s| !self.measured(s)))
            .map(|(r, _)| *r)
            .collect()
    }

    /// The chain of order k with the chain-end and decoupling rows stacked.
    fn base(&self, k: usize) -> (Chain, Mat<f64>) {
        let chain = Chain::from_krylov(&self.krylov, k);
        let decoupling: Vec<Mat<f64>> = self.others.iter().map(|w| chain.column_rows(w)).collect();
        let mut blocks: Vec<&Mat<f64>> = vec![chain.end_rows()];
        blocks.extend(decoupling.iter());
        let base = stack(&blocks, chain.unknowns());
        (chain, base)
    }

    /// Whether the chain and decoupling equations of order k have a nonzero solution.
    fn solvable(&self, k: usize) -> bool {
        let (_, base) = self.base(k);
        rank_equilibrated(&base, self.tol.rank) < base.ncols()
    }

    /// The least order in 1…n with a nonzero solution; solutions at order k are solutions at
    /// k + 1, so doubling finds an order with one and bisection the least.
    fn least_solvable_order(&self) -> Option<usize> {
        let n = self.n();
        let (mut lo, mut hi) = (0, 1);
        while !self.solvable(hi) {
            if hi >= n {
                return None;
            }
            lo = hi;
            hi = (2 * hi).min(n);
        }
        while hi - lo > 1 {
            let mid = lo + (hi - lo) / 2;
            if self.solvable(mid) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        Some(hi)
    }

    /// The observer of order k, or why there is none with the dimension of the solutions of
    /// the chain and decoupling equations.
    fn at_order(&self, k: usize) -> Result<Observer, (Vec<Why>, usize)> {
        let (chain, base) = self.base(k);
        let nv = chain.unknowns();
        let base_ns = null_space_equilibrated(&base, self.tol.rank);
        if base_ns.basis.ncols() == 0 {
            return Err((vec![Why::ZeroSolution], 0));
        }
        let sens: Vec<Mat<f64>> = self
            .spec
            .sensitive
            .iter()
            .map(|&f| self.sens_rows(&chain, f))
            .collect();
        let mut reasons = Vec::new();
        // With one solution up to scale, annihilating rows leaves it or nothing: it is the
        // only candidate (and the 2^m subsets of m candidate rows need no null space each).
        let subsets = if base_ns.basis.ncols() == 1 {
            vec![Vec::new()]
        } else {
            subsets_largest_first(&self.candidates())
        };
        for subset in subsets {
            // The empty subset adds no rows: its null space is the base one.
            let (ns, system) = if subset.is_empty() {
                (base_ns.clone(), base.clone())
            } else {
                let ann: Vec<Mat<f64>> = subset
                    .iter()
                    .map(|&r| chain.column_rows(&unit(self.n(), r)))
                    .collect();
                let mut all: Vec<&Mat<f64>> = vec![&base];
                all.extend(ann.iter());
                let system = stack(&all, nv);
                (null_space_equilibrated(&system, self.tol.rank), system)
            };
            let space = Space {
                ns: &ns,
                system: &system,
            };
            match self.candidate(&chain, space, &sens, base_ns.basis.ncols(), &subset) {
                Ok(obs) => return Ok(obs),
                Err(why) => reasons.push(why),
            }
        }
        reasons.dedup();
        Err((reasons, base_ns.basis.ncols()))
    }

    /// Whether the solutions of every order are provably the polynomial multiples
    /// $c(s)\,b(s)$ of a single one: their module over $\mathbb{R}[s]$ has rank
    /// p − (normal rank of the transfer from the decoupled columns to y), at most p − 1 when
    /// one of those columns reaches an output (a Markov parameter $C F^t w \ne 0$), so at
    /// most 1 for one output, or two outputs and a visible decoupled column.
    fn single_generator(&self) -> bool {
        let p = self.c.nrows();
        let visible = self.others.iter().any(|w| {
            (0..self.n()).any(|t| {
                let kt = self.krylov.block(t);
                (0..p).any(|j| {
                    let terms = w.iter().enumerate().map(|(r, wr)| wr * kt[(r, j)]);
                    let (h, size) = terms.fold((0.0, 0.0), |(h, s), x| (h + x, s + x.abs()));
                    h.abs() > self.tol.zero * size
                })
            })
        });
        p <= 1 || (p == 2 && visible)
    }

    /// Pick the observer in the null space of `space` and check it; where the space has more
    /// than one dimension, the sparsest one in it ([`Problem::sparsest`]).
    fn candidate(
        &self,
        chain: &Chain,
        space: Space,
        sens: &[Mat<f64>],
        null_dim: usize,
        forced: &[usize],
    ) -> Result<Observer, Why> {
        let first = self.pick(chain, space, sens, null_dim, forced)?;
        if space.ns.basis.ncols() <= 1 {
            return Ok(first);
        }
        Ok(self.sparsest(chain, space, sens, null_dim, forced, first))
    }

    /// The sparsest observer in a space of solutions: zeros imposed one group at a time,
    /// kept wherever an observer remains, until the space has one dimension (or nothing more
    /// can go). First columns of Φ (state by state: an observer of physical states, not of
    /// mixtures such as a_m + 0.4·a_m_dot), then whole outputs (the last back: N and M* keep
    /// the first outputs they can), then single entries of N (the last back) and of M*. The
    /// result is unique in its space, so a rational function of the model's symbols, and the
    /// same choice at every generic point (the order of the groups does not depend on values).
    fn sparsest(
        &self,
        chain: &Chain,
        space: Space,
        sens: &[Mat<f64>],
        null_dim: usize,
        forced: &[usize],
        first: Observer,
    ) -> Observer {
        let (p, nv) = (chain.p, chain.unknowns());
        let dim = space.ns.basis.ncols();
        let select = |cols: Vec<usize>| {
            Mat::from_fn(cols.len(), nv, |a, j| if j == cols[a] { 1.0 } else { 0.0 })
        };
        let of_output = |j: usize| select((0..=chain.k).map(|b| b * p + j).collect());
        let groups = (0..self.n())
            .map(|s| chain.column_rows(&unit(self.n(), s)))
            .chain((0..p).rev().map(of_output))
            .chain((0..p).rev().map(|j| select(vec![j])))
            .chain((p..nv).map(|c| select(vec![c])));
        let (mut system, mut ns, mut best) = (space.system.clone(), space.ns.clone(), first);
        for zeros in groups {
            if ns.basis.ncols() <= 1 {
                break;
            }
            let trial = stack(&[&system, &zeros], nv);
            let tns = null_space_equilibrated(&trial, self.tol.rank);
            if tns.basis.ncols() == ns.basis.ncols() {
                // Already zero on every solution: nothing chosen.
                continue;
            }
            if tns.basis.ncols() == 0 {
                continue;
            }
            let tspace = Space {
                ns: &tns,
                system: &trial,
            };
            if let Ok(obs) = self.pick(chain, tspace, sens, null_dim, forced) {
                best = obs;
                system = trial;
                ns = tns;
            }
        }
        best.sparsest_of = Some(dim);
        best
    }

    /// The observer of the direction that sees every fault it must (greatest sensitivity),
    /// checked.
    fn pick(
        &self,
        chain: &Chain,
        space: Space,
        sens: &[Mat<f64>],
        null_dim: usize,
        forced: &[usize],
    ) -> Result<Observer, Why> {
        let ns = space.ns;
        if ns.basis.ncols() == 0 {
            return Err(Why::NothingLeft(forced.to_vec()));
        }
        let dir = self.direction(ns, sens);
        let z: Vec<f64> = (0..ns.z_basis.nrows())
            .map(|i| (0..dir.len()).map(|j| ns.z_basis[(i, j)] * dir[j]).sum())
            .collect();
        let v: Vec<f64> = z.iter().zip(&ns.col_scale).map(|(z, c)| z * c).collect();
        let mut v = snap_null_vector(space.system, &z, &v, self.tol.zero);
        let Some(first) = v[..chain.p].iter().position(|x| *x != 0.0) else {
            return Err(Why::OnlyShifted);
        };
        let s = v[first];
        v.iter_mut().for_each(|x| *x /= s);
        let v = polish(space.system, &v, first, &self.tol).unwrap_or(v);
        self.observer(chain, &v, ns, null_dim, forced)
    }

    /// In the null space's own coordinates, the direction of greatest sensitivity to the
    /// faults it must see (each fault's rows weighted alike, in equilibrated, unit-free
    /// coordinates); where that direction misses one of them, its own best direction is added,
    /// so that every fault some solution sees is seen.
    fn direction(&self, ns: &NullSpace, sens: &[Mat<f64>]) -> Vec<f64> {
        let on_space = |m: &Mat<f64>| {
            let mz = Mat::from_fn(m.nrows(), m.ncols(), |i, j| m[(i, j)] * ns.col_scale[j]);
            let s = &mz * &ns.z_basis;
            let norm = frob(&s);
            if norm > 0.0 {
                Mat::from_fn(s.nrows(), s.ncols(), |i, j| s[(i, j)] / norm)
            } else {
                s
            }
        };
        let blocks: Vec<Mat<f64>> = sens.iter().map(on_space).collect();
        let refs: Vec<&Mat<f64>> = blocks.iter().collect();
        let d = ns.z_basis.ncols();
        let mut dir = leading_right_vector(&stack(&refs, d));
        if blocks.len() > 1 {
            for b in &blocks {
                let seen = (0..b.nrows())
                    .any(|i| (0..d).map(|j| b[(i, j)] * dir[j]).sum::<f64>().abs() > 1e-3);
                if !seen && frob(b) > 0.0 {
                    let own = leading_right_vector(b);
                    dir.iter_mut().zip(&own).for_each(|(x, o)| *x += 0.5 * o);
                }
            }
        }
        dir
    }

    fn observer(
        &self,
        chain: &Chain,
        v: &[f64],
        ns: &NullSpace,
        null_dim: usize,
        forced: &[usize],
    ) -> Result<Observer, Why> {
        let zero = self.tol.zero;
        let phi = snap(&chain.phi(v), &chain.phi_magnitude(v), zero);
        let local_m = mstar_from_phi(&phi, &self.ev.f, &self.c, &chain.m_star(v), &self.tol);
        let (n_vec, mstar) = self.embed(&chain.n_vec(v), &local_m);
        let fstar = shift_matrix(chain.k);
        let gstar = snap(&(&phi * &self.ev.g), &abs_product(&phi, &self.ev.g), zero);
        let eq8 = eq8_residuals(&phi, &n_vec, &fstar, &mstar, &gstar, self.ev);
        // First whether it is an observer at all, so that every later verdict is about one.
        let residual = eq8.max();
        if residual.is_nan() || residual > self.tol.eq8 {
            return Err(Why::Residual(Conditioning {
                residual,
                tolerance: self.tol.eq8,
                condition: 1.0 / ns.smallest_kept,
                spread: self.spread,
            }));
        }
        let sees: Vec<usize> = (0..self.targets.len())
            .filter(|&f| self.seen(f, &phi, &n_vec, &mstar))
            .collect();
        let blind_why = |f: usize| {
            if f != self.fault {
                Why::BlindTo(self.fault_names[f].clone())
            } else if forced.is_empty() {
                Why::Blind
            } else {
                Why::BlindAfter(forced.to_vec())
            }
        };
        if let Some(&f) = self.spec.sensitive.iter().find(|f| !sees.contains(f)) {
            return Err(blind_why(f));
        }
        let (fault_image, entry_row) = self.entry(&phi, &mstar).ok_or_else(|| {
            let output = self.sensor_output(self.fault).unwrap_or_default();
            Why::BiasUnseen(output)
        })?;
        let nonlinear = self.terms(&phi);
        if let Some(t) = nonlinear.iter().find(|t| t.status == TermStatus::Blocking) {
            return Err(Why::Blocking {
                row: t.row,
                states: t
                    .missing
                    .iter()
                    .map(|&s| self.state_names[s].clone())
                    .collect(),
            });
        }
        let reconstruction = self.reconstructions(&phi, &nonlinear);
        Ok(Observer {
            fault: self.fault,
            order: chain.k,
            n: n_vec,
            phi,
            fstar,
            mstar,
            gstar,
            fv: fault_image[entry_row],
            fault_image,
            entry_row,
            nonlinear,
            reconstruction,
            eq8,
            null_dim,
            feasible_dim: ns.basis.ncols(),
            annihilated_by_choice: forced.to_vec(),
            rank_gap: (ns.smallest_kept, ns.largest_dropped),
            sees,
            blind: self.spec.blind.clone(),
            outputs: self.outputs.clone(),
            sparsest_of: None,
        })
    }

    /// N and M* of the observer's outputs as the model's (zeros for the outputs not used).
    fn embed(&self, n_local: &[f64], m_local: &Mat<f64>) -> (Vec<f64>, Mat<f64>) {
        let p = self.ev.c.nrows();
        let mut n = vec![0.0; p];
        let mut m = Mat::zeros(m_local.nrows(), p);
        for (l, &j) in self.outputs.iter().enumerate() {
            n[j] = n_local[l];
            for i in 0..m_local.nrows() {
                m[(i, j)] = m_local[(i, l)];
            }
        }
        (n, m)
    }

    /// The name of the output of a sensor fault.
    fn sensor_output(&self, f: usize) -> Option<String> {
        match self.targets.get(f)? {
            Target::Output(l) => Some(self.output_names[self.outputs[*l]].clone()),
            _ => None,
        }
    }

    /// Whether the residual sees fault `f`: ΦE_f ≠ 0, or the sensor's output in N or M*
    /// (the transfer $N_j - C^{\ast}(sI - F^{\ast})^{-1} M^{\ast}_{:,j}$ is a polynomial in 1/s with
    /// these coefficients).
    fn seen(&self, f: usize, phi: &Mat<f64>, n: &[f64], mstar: &Mat<f64>) -> bool {
        match &self.targets[f] {
            Target::Column(w) => image(phi, w, self.tol.zero).iter().any(|x| *x != 0.0),
            Target::Output(l) => {
                let j = self.outputs[*l];
                n[j] != 0.0 || (0..mstar.nrows()).any(|i| mstar[(i, j)] != 0.0)
            }
            Target::Unused => false,
        }
    }

    /// The image of the reported fault and its first chain row. A sensor fault of constant
    /// size b acts, once $\tilde e = e + c\,b$ absorbs it ($c_1 = N_j$,
    /// $c_{i+1} = -M^{\ast}_{i,j}$), as an actuator fault of the last row with
    /// $f_k = -M^{\ast}_{k,j}$; `None` where that is zero.
    fn entry(&self, phi: &Mat<f64>, mstar: &Mat<f64>) -> Option<(Vec<f64>, usize)> {
        match self.targets.get(self.fault)? {
            Target::Column(w) => {
                let img = image(phi, w, self.tol.zero);
                let row = img.iter().position(|x| *x != 0.0)?;
                Some((img, row))
            }
            Target::Output(l) => {
                let k = mstar.nrows();
                let f = -mstar[(k - 1, self.outputs[*l])];
                let mut img = vec![0.0; k];
                img[k - 1] = f;
                // Only the identification of the size needs the steady effect.
                (f != 0.0 || self.spec.identifies != Some(self.fault)).then_some((img, k - 1))
            }
            Target::Unused => None,
        }
    }

    /// Status of every nonlinear row of B for the observer Φ (entries already snapped).
    fn terms(&self, phi: &Mat<f64>) -> Vec<Term> {
        self.terms
            .iter()
            .map(|(r, deps)| {
                let annihilated = (0..phi.nrows()).all(|i| phi[(i, *r)] == 0.0);
                let missing: Vec<usize> = if annihilated {
                    Vec::new()
                } else {
                    deps.iter()
                        .copied()
                        .filter(|&s| reconstruct(phi, &self.c, s, &self.tol).is_none())
                        .collect()
                };
                let status = match (annihilated, missing.is_empty()) {
                    (true, _) => TermStatus::Annihilated,
                    (false, true) => TermStatus::Admissible,
                    (false, false) => TermStatus::Blocking,
                };
                Term {
                    row: *r,
                    status,
                    depends_on: deps.clone(),
                    missing,
                }
            })
            .collect()
    }

    /// The states that admissible terms and the own fault's identification law need.
    fn reconstructions(&self, phi: &Mat<f64>, terms: &[Term]) -> Vec<Reconstruction> {
        let mut states: Vec<usize> = terms
            .iter()
            .filter(|t| t.status == TermStatus::Admissible)
            .flat_map(|t| t.depends_on.iter().copied())
            .chain(self.law_states.iter().copied())
            .collect();
        states.sort_unstable();
        states.dedup();
        states
            .into_iter()
            .filter_map(|s| {
                reconstruct(phi, &self.c, s, &self.tol).map(|(xstar, y_local)| {
                    let mut y = vec![0.0; self.ev.c.nrows()];
                    for (l, &j) in self.outputs.iter().enumerate() {
                        y[j] = y_local[l];
                    }
                    Reconstruction { state: s, xstar, y }
                })
            })
            .collect()
    }
}

fn rows_1based(rows: &[usize]) -> String {
    rows.iter()
        .map(|r| (r + 1).to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

/// M* from Φ by eq. 8, row by row $m_i = (\varphi_i F - \varphi_{i+1})\,C_{S_i}^+$ on the
/// outputs $S_i$ the null vector's $m_i$ uses, entries of rounding size set to zero.
///
/// The null vector carries the blocks $m_i$ with an error relative to the whole vector, whose
/// N block enters through $F^k$ and may be orders of magnitude larger; Φ itself (its zeros
/// snapped) is accurate, so solving eq. 8 for M* brings its residual down to rounding level.
/// Solving on the outputs the vector uses keeps its choice where outputs are redundant (twin
/// sensors): the pseudo-inverse of the whole C would share each row among them.
fn mstar_from_phi(
    phi: &Mat<f64>,
    f: &Mat<f64>,
    c: &Mat<f64>,
    v_mstar: &Mat<f64>,
    tol: &Tolerances,
) -> Mat<f64> {
    let fstar = shift_matrix(phi.nrows());
    let lhs = phi * f - &fstar * phi;
    let size = abs_product(phi, f) + abs_product(&fstar, phi);
    let mut out = Mat::zeros(phi.nrows(), c.nrows());
    for i in 0..phi.nrows() {
        let used: Vec<usize> = (0..c.nrows()).filter(|&j| v_mstar[(i, j)] != 0.0).collect();
        if used.is_empty() {
            continue;
        }
        let cs = Mat::from_fn(used.len(), c.ncols(), |a, s| c[(used[a], s)]);
        let cs_pinv = pinv(&cs, tol.rank);
        let row = |m: &Mat<f64>| Mat::from_fn(1, m.ncols(), |_, j| m[(i, j)]);
        let m = snap(
            &(&row(&lhs) * &cs_pinv),
            &abs_product(&row(&size), &cs_pinv),
            tol.zero,
        );
        for (a, &j) in used.iter().enumerate() {
            out[(i, j)] = m[(0, a)];
        }
    }
    out
}

/// Set to zero the entries of `m` that are rounding dust: |m_ij| ≤ zero · size_ij, where
/// `size` holds the magnitudes of the terms summed into each entry. Both scale alike with
/// the units of the states, so the decision does not depend on them.
fn snap(m: &Mat<f64>, size: &Mat<f64>, zero: f64) -> Mat<f64> {
    Mat::from_fn(m.nrows(), m.ncols(), |i, j| {
        if m[(i, j)].abs() <= zero * size[(i, j)] {
            0.0
        } else {
            m[(i, j)]
        }
    })
}

/// A null space with the equations it solves.
#[derive(Clone, Copy)]
struct Space<'s> {
    ns: &'s NullSpace,
    system: &'s Mat<f64>,
}

/// The null vector `v` of `a` (`z` in equilibrated coordinates) with its rounding dust set
/// to zero: the entries small against the whole vector (|z_j| ≤ `zero`·max|z|), except those
/// an equation needs: where zeroing them would leave an equation of the equilibrated system
/// unsatisfied (a residual above `zero` times the size of its terms and above rounding), the
/// entries that carry a share of it above `zero` are kept.
///
/// Smallness alone is not enough: where the scales of a model spread widely (R/L = 5·10¹¹
/// beside 1), the equilibrated system keeps entries of 10⁻¹⁰ that carry an equation, and a
/// coefficient of M* that balances them is small in those coordinates yet not dust. A change
/// of rounding size (a model built in floating point has such entries where it means zeros)
/// violates nothing.
fn snap_null_vector(a: &Mat<f64>, z: &[f64], v: &[f64], zero: f64) -> Vec<f64> {
    let s = equilibrate(a).scaled;
    let zmax = z.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let n = s.ncols();
    let rounding = ROUNDING_ROWS * zmax;
    let mut keep: Vec<bool> = z.iter().map(|x| x.abs() > zero * zmax).collect();
    let (resid0, size0) = residuals(&s, z, &vec![true; n]);
    // Each pass keeps more entries, so at most n passes; one or two in practice.
    for _ in 0..n {
        let (resid, _) = residuals(&s, z, &keep);
        let violated: Vec<usize> = (0..s.nrows())
            .filter(|&i| resid[i].abs() > zero * size0[i] + resid0[i].abs() + rounding)
            .collect();
        let mut changed = false;
        for j in 0..n {
            let carries = |i: &usize| (s[(*i, j)] * z[j]).abs() > zero * size0[*i];
            if !keep[j] && violated.iter().any(carries) {
                keep[j] = true;
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    (0..n).map(|j| if keep[j] { v[j] } else { 0.0 }).collect()
}

/// Residuals of the equilibrated system (entries ≤ 1) below this, relative to the largest
/// entry of the null vector, are rounding.
const ROUNDING_ROWS: f64 = 1e-13;

/// The null vector with the support and normalisation of `v` (`v[pivot]` = 1) solved again
/// from the equations on that support alone, where they determine it: the SVD of the whole
/// system carries the small entries of a badly scaled problem with an error relative to the
/// largest, which the smaller, re-equilibrated least-squares problem does not. `None` where
/// the support leaves a free direction or the result fits the equations no better.
fn polish(a: &Mat<f64>, v: &[f64], pivot: usize, tol: &Tolerances) -> Option<Vec<f64>> {
    let free: Vec<usize> = (0..v.len())
        .filter(|&j| j != pivot && v[j] != 0.0)
        .collect();
    if free.is_empty() {
        return None;
    }
    let sub = Mat::from_fn(a.nrows(), free.len() + 1, |i, c| {
        if c < free.len() {
            a[(i, free[c])]
        } else {
            a[(i, pivot)]
        }
    });
    // Rows of unit norm, columns scaled by Ruiz; the rank decided there.
    let eq = equilibrate(&sub);
    let ns = null_space(&eq.scaled, tol.rank);
    if ns.basis.ncols() != 1 {
        return None;
    }
    let z: Vec<f64> = (0..=free.len())
        .map(|c| ns.basis[(c, 0)] * eq.col[c])
        .collect();
    if z[free.len()] == 0.0 {
        return None;
    }
    let mut out = vec![0.0; v.len()];
    out[pivot] = 1.0;
    for (c, &j) in free.iter().enumerate() {
        out[j] = z[c] / z[free.len()];
    }
    let fit = |x: &[f64]| {
        let (r, s) = residuals(a, x, &vec![true; x.len()]);
        r.iter()
            .zip(&s)
            .map(|(r, s)| if *s > 0.0 { r.abs() / s } else { 0.0 })
            .fold(0.0, f64::max)
    };
    (fit(&out) < fit(v)).then_some(out)
}

/// A·v over the kept entries of v, and the sizes Σ|a_ij v_j| of the terms, row by row.
fn residuals(a: &Mat<f64>, v: &[f64], keep: &[bool]) -> (Vec<f64>, Vec<f64>) {
    let mut resid = vec![0.0f64; a.nrows()];
    let mut size = vec![0.0f64; a.nrows()];
    for (j, vj) in v.iter().enumerate().filter(|(j, _)| keep[*j]) {
        for (i, aij) in a.col_as_slice(j).iter().enumerate() {
            resid[i] += aij * vj;
            size[i] += (aij * vj).abs();
        }
    }
    (resid, size)
}

/// Φw with dust removed.
fn image(phi: &Mat<f64>, w: &[f64], zero: f64) -> Vec<f64> {
    let wm = Mat::from_fn(w.len(), 1, |i, _| w[i]);
    let out = snap(&(phi * &wm), &abs_product(phi, &wm), zero);
    column(&out, 0)
}

/// Every subset of `items`, larger subsets first, each in lexicographic order; the empty set last.
fn subsets_largest_first(items: &[usize]) -> Vec<Vec<usize>> {
    let m = items.len().min(16);
    let mut all: Vec<Vec<usize>> = (0u32..(1 << m))
        .map(|mask| {
            (0..m)
                .filter(|b| mask & (1 << b) != 0)
                .map(|b| items[b])
                .collect()
        })
        .collect();
    all.sort_by(|a: &Vec<usize>, b: &Vec<usize>| b.len().cmp(&a.len()).then(a.cmp(b)));
    all
}

/// Express state s as $x_s = \alpha x^{\ast} + \beta y$ from $x^{\ast} = \Phi x$, $y = Cx$, or `None`.
///
/// Columns are equilibrated first (so the decision does not depend on units). Among the many
/// solutions where $[\Phi; C]$ has dependent rows, measurements are preferred: α is the
/// least-norm solution on the part of the state space that C does not see, and β takes the rest.
pub fn reconstruct(
    phi: &Mat<f64>,
    c: &Mat<f64>,
    s: usize,
    tol: &Tolerances,
) -> Option<(Vec<f64>, Vec<f64>)> {
    let n = c.ncols();
    let w: Vec<f64> = (0..n)
        .map(|j| {
            let norm = (0..phi.nrows()).map(|i| phi[(i, j)].powi(2)).sum::<f64>()
                + (0..c.nrows()).map(|i| c[(i, j)].powi(2)).sum::<f64>();
            if norm > 0.0 {
                1.0 / norm.sqrt()
            } else {
                1.0
            }
        })
        .collect();
    let phiw = Mat::from_fn(phi.nrows(), n, |i, j| phi[(i, j)] * w[j]);
    let cw = Mat::from_fn(c.nrows(), n, |i, j| c[(i, j)] * w[j]);
    let t = Mat::from_fn(1, n, |_, j| if j == s { w[j] } else { 0.0 });
    let cw_pinv = pinv(&cw, tol.rank);
    let proj = Mat::<f64>::identity(n, n) - &cw_pinv * &cw;
    let alpha = &(&t * &proj) * &pinv(&(&phiw * &proj), tol.rank);
    let beta = &(&t - &alpha * &phiw) * &cw_pinv;
    let resid = &t - &alpha * &phiw - &beta * &cw;
    if frob(&resid) > tol.zero * frob(&t) {
        return None;
    }
    Some((
        column(&alpha.transpose().to_owned(), 0),
        column(&beta.transpose().to_owned(), 0),
    ))
}

/// Entrywise |a|·|b|: the size of the terms of a product, for relative residuals.
fn abs_product(a: &Mat<f64>, b: &Mat<f64>) -> Mat<f64> {
    Mat::from_fn(a.nrows(), b.ncols(), |i, j| {
        (0..a.ncols()).map(|l| (a[(i, l)] * b[(l, j)]).abs()).sum()
    })
}

/// Max over columns of (max |residual| in the column) / (max size of the terms in the column).
fn column_relative(resid: &Mat<f64>, size: &Mat<f64>) -> f64 {
    (0..resid.ncols())
        .map(|j| {
            let r = (0..resid.nrows())
                .map(|i| resid[(i, j)].abs())
                .fold(0.0, f64::max);
            let s = (0..size.nrows()).map(|i| size[(i, j)]).fold(0.0, f64::max);
            match (r == 0.0, s > 0.0) {
                (true, _) => 0.0,
                (false, true) => r / s,
                (false, false) => f64::INFINITY,
            }
        })
        .fold(0.0, f64::max)
}

/// Residuals of eq. 8 for given observer matrices at an evaluated point.
pub fn eq8_residuals(
    phi: &Mat<f64>,
    n_vec: &[f64],
    fstar: &Mat<f64>,
    mstar: &Mat<f64>,
    gstar: &Mat<f64>,
    ev: &Evaluated,
) -> Eq8Residual {
    let nrow = Mat::from_fn(1, n_vec.len(), |_, j| n_vec[j]);
    let nc = &nrow * &ev.c;
    let phi1 = Mat::from_fn(1, phi.ncols(), |_, j| phi[(0, j)]);
    let output = column_relative(&(&phi1 - &nc), &{
        let a = abs_product(&nrow, &ev.c);
        Mat::from_fn(1, phi.ncols(), |_, j| a[(0, j)] + phi1[(0, j)].abs())
    });
    let dyn_resid = phi * &ev.f - fstar * phi - mstar * &ev.c;
    let dyn_size = abs_product(phi, &ev.f) + abs_product(fstar, phi) + abs_product(mstar, &ev.c);
    let pg = phi * &ev.g;
    let in_size = abs_product(phi, &ev.g)
        + Mat::from_fn(gstar.nrows(), gstar.ncols(), |i, j| gstar[(i, j)].abs());
    Eq8Residual {
        output,
        dynamics: column_relative(&dyn_resid, &dyn_size),
        input: column_relative(&(gstar - &pg), &in_size),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model(json: &str) -> (Model, Evaluated) {
        let m = Model::from_json_str(json, "test.json").unwrap_or_else(|e| panic!("{e}"));
        let ev = m
            .evaluate(&m.default_point())
            .unwrap_or_else(|e| panic!("{e}"));
        (m, ev)
    }

    /// An oscillator x1' = x2, x2' = -x1 + d measured twice by the same sensor.
    const TWIN_SENSORS: &str = r#"{
        "name": "twin", "states": [{"name": "x1"}, {"name": "x2"}],
        "outputs": ["y1", "y2"], "C": [[1, 0], [1, 0]],
        "F": [[0, 1], [-1, 0]],
        "faults": [{"name": "d", "enters": "x2", "size": "s", "regressor": "1"}]
    }"#;

    #[test]
    fn a_many_dimensional_solution_space_is_reported_and_resolved_by_sparsity() {
        // By hand: with s = n1 + n2, φ1 = s e1, φ2 = s e2 − (m11 + m12) e1, and the chain end
        // gives m11 + m12 = 0 and m21 + m22 = −s: 6 unknowns, rank 2, a 4-dimensional space.
        // Order 1 only has N = [1, −1] (Φ = 0), blind to d. Dropping the second sensor
        // (n2 = m12 = m22 = 0, so m11 = 0 and m21 = −n1) leaves one observer, on the first
        // sensor alone: N = [1, 0], M* = [[0, 0], [−1, 0]], Φ = I, the fault in row 2 with
        // f_v = 1.
        let (m, ev) = model(TWIN_SENSORS);
        let o =
            synthesize_whole(&m, &ev, 0, &Tolerances::default()).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!((o.order, o.null_dim, o.feasible_dim), (2, 4, 1));
        assert_eq!(o.sparsest_of, Some(4));
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        assert!(close(o.n[0], 1.0) && close(o.n[1], 0.0), "N = {:?}", o.n);
        let want_m = [[0.0, 0.0], [-1.0, 0.0]];
        for (i, row) in want_m.iter().enumerate() {
            for (j, w) in row.iter().enumerate() {
                assert!(
                    close(o.mstar[(i, j)], *w),
                    "M*[{i}][{j}] = {}",
                    o.mstar[(i, j)]
                );
            }
        }
        assert!(close(o.phi[(0, 0)], 1.0) && close(o.phi[(1, 1)], 1.0));
        assert!(close(o.phi[(0, 1)], 0.0) && close(o.phi[(1, 0)], 0.0));
        assert!(
            o.entry_row == 1 && close(o.fv, 1.0),
            "v = {}, f_v = {}",
            o.entry_row + 1,
            o.fv
        );
        assert!(o.eq8.max() < 1e-14);
    }

    #[test]
    fn two_faults_in_one_equation_have_no_observer_and_every_order_says_why() {
        let json = r#"{
            "name": "same-row", "states": [{"name": "x1"}, {"name": "x2"}],
            "outputs": ["x1"], "F": [[0, 1], [-1, -0.5]],
            "faults": [
                {"name": "d1", "enters": "x2", "size": "s1", "regressor": "1"},
                {"name": "d2", "enters": "x2", "size": "s2", "regressor": "1"}
            ]
        }"#;
        let (m, ev) = model(json);
        for fault in 0..2 {
            let err = synthesize_whole(&m, &ev, fault, &Tolerances::default())
                .err()
                .unwrap_or_else(|| panic!("fault {fault} has an observer"));
            assert_eq!(err.attempts.len(), 2);
            assert_eq!((err.attempts[0].order, err.attempts[1].order), (1, 2));
        }
    }

    #[test]
    fn a_term_of_an_unmeasured_state_is_admissible_once_phi_spans_it() {
        // x1' = x2 + d, x2' = −x1 + x3 + sign(x3), x3' = −x3, y = x1. By hand: orders 1 and 2
        // have only the zero solution (e1F = e2 and φ2F ∋ e3 leave C's span); at order 3
        // m1 = −1, m2 = −1, m3 = −1 and Φ = [[1,0,0],[1,1,0],[0,1,1]] spans R³, so x3 =
        // xs3 − xs2 + y1 and sign(x3) is admissible.
        let json = r#"{
            "name": "admissible", "states": [{"name": "x1"}, {"name": "x2"}, {"name": "x3"}],
            "outputs": ["x1"], "F": [[0, 1, 0], [-1, 0, 1], [0, 0, -1]],
            "B": [0, "sign(x3)", 0],
            "faults": [{"name": "d", "enters": "x1", "size": "s", "regressor": "1"}]
        }"#;
        let (m, ev) = model(json);
        let o =
            synthesize_whole(&m, &ev, 0, &Tolerances::default()).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(o.order, 3);
        assert_eq!(o.nonlinear[0].status, TermStatus::Admissible);
        let want_phi = [[1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 1.0]];
        for (i, row) in want_phi.iter().enumerate() {
            for (j, w) in row.iter().enumerate() {
                assert!(
                    (o.phi[(i, j)] - w).abs() < 1e-12,
                    "Φ[{i}][{j}] = {}",
                    o.phi[(i, j)]
                );
            }
        }
        let r = &o.reconstruction[0];
        assert_eq!((o.reconstruction.len(), r.state), (1, 2));
        // x3 = xs3 − xs2 + y1 is not the only form (xs1 = y1): check it computes x3 at a point.
        let got = [r.xstar[0], r.xstar[1], r.xstar[2], r.y[0]];
        let x = [0.3, -1.7, 2.9];
        let xs: Vec<f64> = (0..3)
            .map(|i| (0..3).map(|j| want_phi[i][j] * x[j]).sum())
            .collect();
        let value = got[0] * xs[0] + got[1] * xs[1] + got[2] * xs[2] + got[3] * x[0];
        assert!(
            (value - x[2]).abs() < 1e-12,
            "reconstruction {got:?} gives {value}, not {}",
            x[2]
        );
    }

    #[test]
    fn an_unobservable_state_in_an_unremovable_term_blocks_at_every_order() {
        // As above but x3' = −x3 + x1 and x3 absent from x2': x3 never enters Φ, and sign(x3)
        // in row 2 cannot be annihilated (φ1 = e1 forces e2 into φ2): no observer. By hand:
        // order 1 has no solution (e1F = e2 is not a multiple of C = e1); order 2 has the one
        // Φ = [e1; e2], M* = [0; −1], blocking. With one output every solution of order 3 is
        // a multiple c(s)·b of that one (Φ's rows recombined, e2 still among them), so the
        // search stops there and says so.
        let json = r#"{
            "name": "blocking", "states": [{"name": "x1"}, {"name": "x2"}, {"name": "x3"}],
            "outputs": ["x1"], "F": [[0, 1, 0], [-1, 0, 0], [1, 0, -1]],
            "B": [0, "sign(x3)", 0],
            "faults": [{"name": "d", "enters": "x1", "size": "s", "regressor": "1"}]
        }"#;
        let (m, ev) = model(json);
        let err = synthesize_whole(&m, &ev, 0, &Tolerances::default())
            .err()
            .unwrap_or_else(|| panic!("an observer was found"));
        assert_eq!(err.attempts.len(), 3);
        assert_eq!(err.attempts[0].reasons, vec![Why::ZeroSolution]);
        assert!(
            err.attempts[1]
                .reasons
                .iter()
                .any(|w| w.to_string().contains("row 2 of B is blocking (x3")),
            "{err}"
        );
        assert_eq!(err.attempts[2].reasons, vec![Why::MultipleOf(2)], "{err}");
    }
}
