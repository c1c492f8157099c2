//! Model files: the actuator $\dot x = F(\rho)x + G(\rho)u + B(x,\rho) + E d + W w$,
//! $y = Cx$, read from JSON and validated.
//!
//! The schema is documented in `models/README.md`. Validation resolves every name, keeps
//! states out of F, G and the fault columns (they belong in B), follows named expressions
//! down to the states they depend on, and reports every problem with the file, the JSON path
//! and, inside an expression, the column.
//!
//! This file holds the validated types and the queries of a [`Model`]; `raw` is the file as
//! written, `validate` makes a [`Model`] of it, `evaluate` evaluates one at a [`Point`], `graph`
//! orders named expressions and finds cycles, `suggest` proposes a known name for an unknown one.

use crate::lang::expr::Expr;
use faer::Mat;
use std::collections::{BTreeSet, HashMap};

mod evaluate;
pub mod feedback;
mod graph;
pub mod parts;
mod raw;
mod suggest;
#[cfg(test)]
mod tests;
mod validate;

pub use evaluate::{Evaluated, Point};
pub use feedback::FeedbackSpec;
pub use parts::Part;
pub use suggest::suggestion;
pub use validate::MAX_WRITTEN_OUT;

pub use crate::input::error::InputErrorKind;

/// A matrix entry as written in a file (a JSON number or an expression string), before
/// parsing; reference files use it too.
pub use raw::Entry as RawEntry;

/// A state or an input.
#[derive(Debug, Clone, PartialEq)]
pub struct Variable {
    /// Name used in expressions.
    pub name: String,
    /// Physical unit.
    pub unit: String,
    /// One-line description.
    pub description: String,
    /// Operating-point value (0 by default): of a state where B or a named expression depends
    /// on it, of an input where a fault's regressor or excitation does (their scale).
    pub value: f64,
}

/// A parameter or an exogenous signal with its operating-point value.
#[derive(Debug, Clone, PartialEq)]
pub struct Quantity {
    /// Name used in expressions.
    pub name: String,
    /// Value at the model's operating point.
    pub value: f64,
    /// Physical unit.
    pub unit: String,
    /// One-line description.
    pub description: String,
    /// Why this value was chosen, where the source does not give it.
    pub note: String,
    /// For a signal: the signal that is its time derivative (`q3` → `q3_dot`), if declared.
    pub derivative: Option<String>,
}

/// A parsed expression together with its source text and JSON path.
#[derive(Debug, Clone, PartialEq)]
pub struct Entry {
    /// The text as written in the file.
    pub src: String,
    /// The parsed expression.
    pub expr: Expr,
    /// JSON path of the entry (`$.F[1][0]`).
    pub path: String,
}

/// A named intermediate expression such as H(q).
#[derive(Debug, Clone, PartialEq)]
pub struct NamedExpr {
    /// Its name.
    pub name: String,
    /// Its definition.
    pub entry: Entry,
    /// Physical unit.
    pub unit: String,
    /// One-line description.
    pub description: String,
}

/// A fault: an additive signal d entering the state equations through a column of E, or one
/// output ($y_j = C_j x + d$, a sensor fault), with its physical form d = regressor · size
/// (eq. 3).
#[derive(Debug, Clone, PartialEq)]
pub struct Fault {
    /// Name (d1, d2, …).
    pub name: String,
    /// One-line description.
    pub description: String,
    /// The column of E (n entries); all zeros for a sensor fault.
    pub column: Vec<Entry>,
    /// The state row it enters, when given by `enters`.
    pub row: Option<usize>,
    /// The output it adds to (0-based), for a sensor fault (`"sensor"`).
    pub sensor: Option<usize>,
    /// The outputs its observer may use (0-based, `"outputs"`); every output by default.
    pub outputs: Option<Vec<usize>>,
    /// Name of the physical change (ΔM_cfg0 …).
    pub size: String,
    /// Unit of the physical change.
    pub unit: String,
    /// The known regressor multiplying the size.
    pub regressor: Entry,
    /// Default residual-feedback design: closed-loop poles or gains T₀…T_v (section 4).
    pub feedback: Option<FeedbackSpec>,
    /// The quantity whose magnitude says whether the size can be identified (the argument of
    /// `sign` in the regressor, a current, …); the regressor itself by default.
    pub excitation: Entry,
    /// Below this |excitation| the size estimate is held and flagged unexcited.
    pub min_excitation: Option<f64>,
    /// How long the estimate stays held after the excitation returns (s).
    pub hold_s: f64,
    /// The identification law: the division by the regressor, or the drift-free regression.
    pub law: Law,
    /// The drift-free law's time scale τ of a change of the size (s); the closed loop's by
    /// default.
    pub tracking_s: Option<f64>,
    /// The nuisance signals the drift-free law regresses on.
    pub nuisances: NuisanceSet,
}

/// One residual generator of an isolation scheme: a row of Varga's structure matrix. It is
/// blind to `blind` (and to every unknown input) and must be sensitive to every other fault.
#[derive(Debug, Clone, PartialEq)]
pub struct ResidualSpec {
    /// Its name.
    pub name: String,
    /// One-line description.
    pub description: String,
    /// The faults it must be blind to (0-based); none for a detection observer.
    pub blind: Vec<usize>,
    /// The outputs it may use (0-based); every output by default.
    pub outputs: Option<Vec<usize>>,
}

/// The nuisance signals of the drift-free law.
///
/// A bias whose effect only offsets the estimate (through closed-loop rows), and the initial
/// error of an open-loop row, look like a constant fault as long as the regressor keeps its
/// sign: regressing on them, every step of the fault between two reversals is partly taken
/// for a change of such an offset. By default the law takes the biases that drift (those an
/// open-loop row integrates), which is what ruins the estimate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum NuisanceSet {
    /// The biases an open-loop row integrates: `"drifting"`.
    #[default]
    Drifting,
    /// Every bias the observer reads and the initial error of every open-loop row: `"all"`.
    All,
}

/// How an observer turns its additive estimate into the size of its fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Law {
    /// $\hat\Delta = \hat d/\psi_f$ (eq. 25 with the lag-matched regressor): `"divide"`.
    #[default]
    Divide,
    /// The size jointly with the constant offsets of the open-loop rows and the sensor
    /// biases (`lda_kernel::drift`): `"drift_free"`.
    DriftFree,
}

impl Law {
    /// The name in files: `divide`, `drift_free`.
    pub fn as_str(self) -> &'static str {
        match self {
            Law::Divide => "divide",
            Law::DriftFree => "drift_free",
        }
    }

    /// The law named `s` in a file.
    pub fn parse(s: &str) -> Option<Law> {
        [Law::Divide, Law::DriftFree]
            .into_iter()
            .find(|l| l.as_str() == s)
    }
}

/// An unknown input that every observer must be decoupled from.
#[derive(Debug, Clone, PartialEq)]
pub struct Disturbance {
    /// Name.
    pub name: String,
    /// One-line description.
    pub description: String,
    /// Its column (n entries).
    pub column: Vec<Entry>,
}

/// What a name in an expression refers to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Symbol {
    /// State i.
    State(usize),
    /// Input i.
    Input(usize),
    /// Parameter i.
    Parameter(usize),
    /// Exogenous signal i.
    Signal(usize),
    /// Named expression i (index into `Model::expressions`, evaluation order).
    Expression(usize),
}

/// A validated model.
#[derive(Debug, Clone)]
pub struct Model {
    /// The file it was read from.
    pub file: String,
    /// Model name.
    pub name: String,
    /// What it models.
    pub description: String,
    /// Where the equations come from.
    pub source: String,
    /// The states x.
    pub states: Vec<Variable>,
    /// The inputs u.
    pub inputs: Vec<Variable>,
    /// Names of the outputs y.
    pub outputs: Vec<String>,
    /// The output matrix C (p × n).
    pub c: Mat<f64>,
    /// Parameters.
    pub parameters: Vec<Quantity>,
    /// Exogenous signals ρ.
    pub signals: Vec<Quantity>,
    /// Named expressions in evaluation order (each uses only earlier ones).
    pub expressions: Vec<NamedExpr>,
    /// F (n × n), entries of parameters and signals.
    pub f: Vec<Vec<Entry>>,
    /// G (n × m).
    pub g: Vec<Vec<Entry>>,
    /// B(x, ρ), one entry per state row.
    pub b: Vec<Entry>,
    /// The faults, one observer each.
    pub faults: Vec<Fault>,
    /// Unknown inputs.
    pub unknown_inputs: Vec<Disturbance>,
    /// Residual generators of an isolation scheme (`"isolation"`), each blind to some faults;
    /// empty when the file gives none.
    pub isolation: Vec<ResidualSpec>,
    /// Modelling decisions.
    pub notes: Vec<String>,
    symbols: HashMap<String, Symbol>,
    /// States each named expression depends on (transitively), by expression index.
    expr_states: Vec<BTreeSet<usize>>,
}

impl Model {
    /// Number of states n.
    pub fn n(&self) -> usize {
        self.states.len()
    }

    /// Number of outputs p.
    pub fn p(&self) -> usize {
        self.outputs.len()
    }

    /// The index of the fault named `name`.
    pub fn fault_index(&self, name: &str) -> Option<usize> {
        self.faults.iter().position(|f| f.name == name)
    }

    /// The fault named `name`.
    pub fn fault(&self, name: &str) -> Option<&Fault> {
        self.faults.iter().find(|f| f.name == name)
    }

    /// The index of the state named `name`.
    pub fn state_index(&self, name: &str) -> Option<usize> {
        self.states.iter().position(|s| s.name == name)
    }

    /// Where the model file gives the feedback of fault `i`: `$.faults[i].poles` or `.gains`.
    pub fn feedback_place(&self, i: usize) -> String {
        let key = match self.faults.get(i).and_then(|f| f.feedback.as_ref()) {
            Some(FeedbackSpec::Gains(_)) => "gains",
            _ => "poles",
        };
        format!("$.faults[{i}].{key}")
    }

    /// Every name an expression of this model may use.
    pub fn symbol_names(&self) -> impl Iterator<Item = &str> {
        self.symbols.keys().map(String::as_str)
    }

    /// What `name` refers to.
    pub fn symbol(&self, name: &str) -> Option<Symbol> {
        self.symbols.get(name).copied()
    }

    /// Indices of the states `expr` depends on, following named expressions.
    pub fn state_deps(&self, expr: &Expr) -> BTreeSet<usize> {
        let mut out = BTreeSet::new();
        for name in expr.names() {
            match self.symbol(&name) {
                Some(Symbol::State(i)) => {
                    out.insert(i);
                }
                Some(Symbol::Expression(i)) => out.extend(self.expr_states[i].iter().copied()),
                _ => {}
            }
        }
        out
    }

    /// The base symbols (parameters, signals, states) `expr` depends on, following named
    /// expressions down: `M_E` gives `a_g` (through `q2`) beside the link parameters.
    pub fn dependencies(&self, expr: &Expr) -> BTreeSet<String> {
        let mut out = BTreeSet::new();
        let mut stack: Vec<String> = expr.names().into_iter().collect();
        let mut seen = BTreeSet::new();
        while let Some(name) = stack.pop() {
            if !seen.insert(name.clone()) {
                continue;
            }
            match self.symbol(&name) {
                Some(Symbol::Expression(i)) => stack.extend(self.expressions[i].entry.expr.names()),
                Some(_) => {
                    out.insert(name);
                }
                None => {}
            }
        }
        out
    }

    /// The names of its parameters, signals, named expressions and states, in that order
    /// (the atoms of the model's closed forms, in the order they print).
    pub fn declared_names(&self) -> impl Iterator<Item = String> + '_ {
        let quantities = self.parameters.iter().chain(&self.signals);
        let named = self.expressions.iter().map(|e| &e.name);
        let states = self.states.iter().map(|s| &s.name);
        quantities
            .map(|q| &q.name)
            .chain(named)
            .chain(states)
            .cloned()
    }
}
