//! What the numeric synthesis computes and is asked for: the [`Observer`] of a fault with its
//! terms, reconstructions and eq. 8 residuals; the [`Spec`] of an observer (the faults it must
//! see and be blind to, the outputs it may use); the [`Tolerances`] of the decisions; and
//! [`NoObserver`], the reasons ([`Why`]) order by order where there is none.

use crate::lang::expr::{linear_combination, Expr};
use crate::linalg::nullspace::RANK_RTOL;
use crate::model::Model;
use faer::Mat;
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
    pub(super) fn primary(&self) -> usize {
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

/// B* = ΦB, row by row, as expressions of the model's symbols with Φ's numbers.
pub fn bstar(model: &Model, phi: &Mat<f64>) -> Vec<Expr> {
    (0..phi.nrows())
        .map(|i| {
            linear_combination(
                model
                    .b
                    .iter()
                    .enumerate()
                    // Only the rows Φ meets are cloned (most, in a model of many parts, not).
                    .filter(|(r, b)| phi[(i, *r)] != 0.0 && !b.expr.is_zero())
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
        let scale = self
            .xstar
            .iter()
            .chain(&self.y)
            .fold(0.0f64, |a, c| a.max(c.abs()));
        // Names only for the coefficients that stay (a model of many parts has many outputs).
        let xs = self
            .xstar
            .iter()
            .enumerate()
            .map(|(i, c)| (clean(*c, scale), i))
            .filter(|(c, _)| *c != 0.0)
            .map(|(c, i)| (c, Expr::Name(format!("xs{}", i + 1))));
        let ys = self
            .y
            .iter()
            .zip(outputs)
            .map(|(c, n)| (clean(*c, scale), n))
            .filter(|(c, _)| *c != 0.0)
            .map(|(c, n)| (c, Expr::Name(n.clone())));
        linear_combination(xs.chain(ys))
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

fn rows_1based(rows: &[usize]) -> String {
    rows.iter()
        .map(|r| (r + 1).to_string())
        .collect::<Vec<_>>()
        .join(", ")
}
