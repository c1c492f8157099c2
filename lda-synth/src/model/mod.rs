//! Model files: the actuator $\dot x = F(\rho)x + G(\rho)u + B(x,\rho) + E d + W w$,
//! $y = Cx$, read from JSON and validated.
//!
//! The schema is documented in `models/README.md`. Validation resolves every name, keeps
//! states out of F, G and the fault columns (they belong in B), follows named expressions
//! down to the states they depend on, and reports every problem with the file, the JSON path
//! and, inside an expression, the column.

use crate::input::error::{InputError, InputErrorKind as K};
use crate::input::{self, parse_json, InputLimits};
use crate::lang::expr::{name_column, Expr, MAX_DEGREE, MAX_DEPTH};
use faer::Mat;
use indexmap::IndexMap;
use std::cmp::Reverse;
use std::collections::{BTreeSet, BinaryHeap, HashMap, HashSet};
use std::path::Path;

pub mod feedback;
pub mod parts;

pub use feedback::FeedbackSpec;
pub use parts::Part;

mod raw {
    //! The file as written, before validation.
    use indexmap::IndexMap;
    use serde::Deserialize;

    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Model {
        pub name: String,
        #[serde(default)]
        pub description: String,
        #[serde(default)]
        pub source: String,
        pub states: Vec<Variable>,
        #[serde(default)]
        pub inputs: Vec<Variable>,
        pub outputs: Vec<String>,
        #[serde(rename = "C", default)]
        pub c: Option<Vec<Vec<f64>>>,
        #[serde(default)]
        pub parameters: IndexMap<String, Quantity>,
        #[serde(default)]
        pub signals: IndexMap<String, Quantity>,
        #[serde(default)]
        pub expressions: IndexMap<String, Named>,
        #[serde(rename = "F")]
        pub f: Vec<Vec<Entry>>,
        #[serde(rename = "G", default)]
        pub g: Vec<Vec<Entry>>,
        #[serde(rename = "B", default)]
        pub b: Option<Vec<Entry>>,
        pub faults: Vec<Fault>,
        #[serde(default)]
        pub unknown_inputs: Vec<Disturbance>,
        #[serde(default)]
        pub isolation: Vec<Residual>,
        #[serde(default)]
        pub notes: Vec<String>,
    }

    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Residual {
        pub name: String,
        #[serde(default)]
        pub description: String,
        #[serde(default)]
        pub blind: Vec<String>,
        #[serde(default)]
        pub outputs: Option<Vec<String>>,
    }

    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Variable {
        pub name: String,
        #[serde(default)]
        pub unit: String,
        #[serde(default)]
        pub description: String,
        #[serde(default)]
        pub value: f64,
    }

    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Quantity {
        pub value: f64,
        #[serde(default)]
        pub unit: String,
        #[serde(default)]
        pub description: String,
        #[serde(default)]
        pub note: String,
        #[serde(default)]
        pub derivative: Option<String>,
    }

    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Named {
        pub expr: Entry,
        #[serde(default)]
        pub unit: String,
        #[serde(default)]
        pub description: String,
    }

    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Fault {
        pub name: String,
        #[serde(default)]
        pub description: String,
        #[serde(default)]
        pub enters: Option<String>,
        #[serde(default)]
        pub column: Option<Vec<Entry>>,
        #[serde(default)]
        pub sensor: Option<String>,
        #[serde(default)]
        pub outputs: Option<Vec<String>>,
        pub size: String,
        #[serde(default)]
        pub unit: String,
        pub regressor: Entry,
        #[serde(default)]
        pub poles: Option<Vec<Entry>>,
        #[serde(default)]
        pub gains: Option<Vec<f64>>,
        #[serde(default)]
        pub excitation: Option<Entry>,
        #[serde(default)]
        pub min_excitation: Option<f64>,
        #[serde(default)]
        pub hold_s: Option<f64>,
        #[serde(default)]
        pub identification: Option<String>,
        #[serde(default)]
        pub tracking_s: Option<f64>,
        #[serde(default)]
        pub nuisances: Option<String>,
    }

    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Disturbance {
        pub name: String,
        #[serde(default)]
        pub description: String,
        #[serde(default)]
        pub enters: Option<String>,
        #[serde(default)]
        pub column: Option<Vec<Entry>>,
    }

    /// A matrix entry: a JSON number or an expression string.
    #[derive(Deserialize, Clone, Debug)]
    #[serde(try_from = "serde_json::Value")]
    pub struct Entry(pub String);

    impl TryFrom<serde_json::Value> for Entry {
        type Error = String;
        fn try_from(v: serde_json::Value) -> Result<Self, String> {
            match v {
                serde_json::Value::Number(n) => Ok(Entry(n.to_string())),
                serde_json::Value::String(s) => Ok(Entry(s)),
                other => Err(format!(
                    "expected a number or an expression string, found {other}"
                )),
            }
        }
    }
}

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

/// The most nodes (numbers, names, operations, calls) a named expression may have with the
/// named expressions it uses written out. The servo model's largest, `M_E`, has fewer than 100.
pub const MAX_WRITTEN_OUT: usize = 10_000;

/// Values of the base symbols (parameters, signals, states) at which a model is evaluated.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    values: IndexMap<String, f64>,
}

/// A model evaluated at a point.
#[derive(Debug, Clone)]
pub struct Evaluated {
    /// Every symbol's value: parameters, signals, states, then named expressions.
    pub values: IndexMap<String, f64>,
    /// F.
    pub f: Mat<f64>,
    /// G.
    pub g: Mat<f64>,
    /// C.
    pub c: Mat<f64>,
    /// E, one column per fault.
    pub e: Mat<f64>,
    /// W, one column per unknown input.
    pub w: Mat<f64>,
}

impl Model {
    /// Read and validate a model file (`-`: standard input) within the default
    /// [`InputLimits`].
    pub fn from_file(path: &Path) -> Result<Model, InputError> {
        Model::from_file_with(path, InputLimits::default())
    }

    /// Read and validate a model file (`-`: standard input) within `limits`.
    pub fn from_file_with(path: &Path, limits: InputLimits) -> Result<Model, InputError> {
        let raw: raw::Model = input::read_json_with(path, limits)?;
        Builder::new(&input::display_name(path)).build(raw)
    }

    /// Validate a model given as JSON text; `file` names it in errors.
    pub fn from_json_str(text: &str, file: &str) -> Result<Model, InputError> {
        let raw: raw::Model = parse_json(text, file)?;
        Builder::new(file).build(raw)
    }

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

    /// The model's operating point: every parameter, signal and state at its file value.
    pub fn default_point(&self) -> Point {
        let values = self
            .parameters
            .iter()
            .chain(&self.signals)
            .map(|q| (q.name.clone(), q.value))
            .chain(self.states.iter().map(|s| (s.name.clone(), s.value)))
            .collect();
        Point { values }
    }

    /// Evaluate named expressions, F, G, C and the fault and unknown-input columns at `point`.
    pub fn evaluate(&self, point: &Point) -> Result<Evaluated, InputError> {
        let mut values = point.values.clone();
        for ne in &self.expressions {
            let v = self.eval_entry(&ne.entry, &values)?;
            values.insert(ne.name.clone(), v);
        }
        let n = self.n();
        let mat = |rows: &[Vec<Entry>], ncols: usize| -> Result<Mat<f64>, InputError> {
            let mut m = Mat::zeros(n, ncols);
            for (i, row) in rows.iter().enumerate() {
                for (j, e) in row.iter().enumerate() {
                    m[(i, j)] = self.eval_entry(e, &values)?;
                }
            }
            Ok(m)
        };
        let columns = |cols: Vec<&Vec<Entry>>| -> Result<Mat<f64>, InputError> {
            let mut m = Mat::zeros(n, cols.len());
            for (j, col) in cols.iter().enumerate() {
                for (i, e) in col.iter().enumerate() {
                    m[(i, j)] = self.eval_entry(e, &values)?;
                }
            }
            Ok(m)
        };
        let f = mat(&self.f, n)?;
        let g = mat(&self.g, self.inputs.len())?;
        let e = columns(self.faults.iter().map(|f| &f.column).collect())?;
        let w = columns(self.unknown_inputs.iter().map(|d| &d.column).collect())?;
        Ok(Evaluated {
            values,
            f,
            g,
            c: self.c.clone(),
            e,
            w,
        })
    }

    /// Evaluate one entry with `values`; a non-finite result is an error at the entry.
    pub fn eval_entry(&self, e: &Entry, values: &IndexMap<String, f64>) -> Result<f64, InputError> {
        let lookup = |name: &str| values.get(name).copied();
        let v = e
            .expr
            .eval(&lookup)
            .map_err(|err| InputError::at(&self.file, &e.path, K::Invalid(err.to_string())))?;
        if v.is_finite() {
            return Ok(v);
        }
        let used: Vec<String> = e
            .expr
            .names()
            .iter()
            .filter_map(|n| values.get(n).map(|v| format!("{n} = {v}")))
            .collect();
        let detail = if used.is_empty() {
            String::new()
        } else {
            format!(" ({})", used.join(", "))
        };
        Err(InputError::at(
            &self.file,
            &e.path,
            K::NonFinite { value: v, detail },
        ))
    }
}

impl Point {
    /// Set a parameter, signal or state; an unknown name is an error listing the known ones.
    pub fn set(&mut self, name: &str, value: f64) -> Result<(), InputErrorKind> {
        if !value.is_finite() {
            return Err(K::NonFinite {
                value,
                detail: String::new(),
            });
        }
        match self.values.get_mut(name) {
            Some(v) => {
                *v = value;
                Ok(())
            }
            None => Err(K::UnknownName {
                name: name.to_string(),
                hint: suggestion(name, self.values.keys().map(String::as_str)),
            }),
        }
    }

    /// The value of a base symbol.
    pub fn get(&self, name: &str) -> Option<f64> {
        self.values.get(name).copied()
    }

    /// All base symbols with their values.
    pub fn iter(&self) -> impl Iterator<Item = (&str, f64)> {
        self.values.iter().map(|(k, v)| (k.as_str(), *v))
    }
}

pub use crate::input::error::InputErrorKind;

/// `; did you mean `x`?` for the closest known name, or the list of known names.
pub fn suggestion<'a>(name: &str, known: impl Iterator<Item = &'a str>) -> String {
    let known: Vec<&str> = known.collect();
    let best = known
        .iter()
        .map(|k| (edit_distance(name, k), k.len().abs_diff(name.len()), *k))
        .min_by_key(|(d, l, _)| (*d, *l));
    match best {
        Some((d, _, k)) if d <= 2 || d * 3 <= name.len() => format!("; did you mean `{k}`?"),
        _ if known.is_empty() => String::new(),
        _ => format!("; known names: {}", known.join(", ")),
    }
}

fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1];
        for (j, cb) in b.iter().enumerate() {
            let sub = prev[j] + usize::from(ca != *cb);
            cur.push(sub.min(prev[j + 1] + 1).min(cur[j] + 1));
        }
        prev = cur;
    }
    prev[b.len()]
}

/// Where a fault enters: its column of E, the state row of `enters`, the output of `sensor`.
type WhereFaultEnters = (Vec<Entry>, Option<usize>, Option<usize>);

/// Validation of a raw model, one rule at a time.
struct Builder {
    file: String,
    symbols: HashMap<String, Symbol>,
}

/// Where an expression may be used, which decides which symbols it may name.
#[derive(Clone, Copy, PartialEq)]
enum Context {
    /// F, G, fault and unknown-input columns: no states, no inputs.
    Linear,
    /// B and named expressions: states allowed, no inputs.
    Nonlinear,
    /// A fault's regressor and excitation: states and inputs (d = Δk·u/L for a gain fault).
    Law,
}

impl Builder {
    fn new(file: &str) -> Self {
        Builder {
            file: file.to_string(),
            symbols: HashMap::new(),
        }
    }

    fn err(&self, path: impl Into<String>, kind: K) -> InputError {
        InputError::at(&self.file, path, kind)
    }

    fn declare(&mut self, name: &str, sym: Symbol, path: String) -> Result<(), InputError> {
        if !is_identifier(name) {
            return Err(self.err(
                path,
                K::Invalid(format!(
                "`{name}` is not a valid name (letters, digits and `_`, not starting with a digit)"
            )),
            ));
        }
        if self.symbols.insert(name.to_string(), sym).is_some() {
            return Err(self.err(path, K::Duplicate(name.to_string())));
        }
        Ok(())
    }

    fn build(mut self, raw: raw::Model) -> Result<Model, InputError> {
        let n = raw.states.len();
        if n == 0 {
            return Err(self.err(
                "$.states",
                K::Invalid("a model needs at least one state".into()),
            ));
        }
        for (i, s) in raw.states.iter().enumerate() {
            self.declare(&s.name, Symbol::State(i), format!("$.states[{i}].name"))?;
        }
        for (i, s) in raw.inputs.iter().enumerate() {
            self.declare(&s.name, Symbol::Input(i), format!("$.inputs[{i}].name"))?;
        }
        for (i, (name, q)) in raw.parameters.iter().enumerate() {
            self.declare(name, Symbol::Parameter(i), format!("$.parameters.{name}"))?;
            if q.derivative.is_some() {
                return Err(self.err(
                    format!("$.parameters.{name}.derivative"),
                    K::Invalid("parameters are constant; `derivative` belongs to signals".into()),
                ));
            }
        }
        for (i, name) in raw.signals.keys().enumerate() {
            self.declare(name, Symbol::Signal(i), format!("$.signals.{name}"))?;
        }
        let (expressions, expr_states) = self.named_expressions(&raw.expressions)?;
        let (outputs, c) = self.outputs(&raw, n)?;
        let m = raw.inputs.len();
        let f = self.matrix(&raw.f, "F", n, n, &expr_states)?;
        let g = if raw.g.is_empty() && m == 0 {
            Vec::new()
        } else {
            self.matrix(&raw.g, "G", n, m, &expr_states)?
        };
        let b = match &raw.b {
            Some(b) => self.vector(b, "$.B", n, Context::Nonlinear, &expr_states)?,
            None => (0..n).map(|i| zero_entry(format!("$.B[{i}]"))).collect(),
        };
        let faults = self.faults(&raw, &expr_states)?;
        self.nonzero_regressors(&faults, &expressions)?;
        let unknown_inputs = raw
            .unknown_inputs
            .iter()
            .enumerate()
            .map(|(i, d)| {
                let path = format!("$.unknown_inputs[{i}]");
                let (column, _) = self.column(
                    d.enters.as_deref(),
                    d.column.as_ref(),
                    &path,
                    &raw,
                    &expr_states,
                )?;
                Ok(Disturbance {
                    name: d.name.clone(),
                    description: d.description.clone(),
                    column,
                })
            })
            .collect::<Result<_, InputError>>()?;
        let isolation = self.isolation(&raw, &faults)?;
        Ok(Model {
            file: self.file.clone(),
            name: raw.name,
            description: raw.description,
            source: raw.source,
            states: raw.states.into_iter().map(variable).collect(),
            inputs: raw.inputs.into_iter().map(variable).collect(),
            outputs,
            c,
            parameters: quantities(raw.parameters),
            signals: self.signals(raw.signals)?,
            expressions,
            f,
            g,
            b,
            faults,
            unknown_inputs,
            isolation,
            notes: raw.notes,
            symbols: self.symbols,
            expr_states,
        })
    }

    /// Parse an entry and check each name against the symbols allowed in `ctx`.
    fn entry(
        &self,
        raw: &raw::Entry,
        path: String,
        ctx: Context,
        expr_states: &[BTreeSet<usize>],
    ) -> Result<Entry, InputError> {
        let src = raw.0.clone();
        let expr = Expr::parse(&src).map_err(|e| {
            InputError::at(&self.file, &path, K::Parse(e.message.clone())).with_column(e.column)
        })?;
        let degree = expr.degree();
        if degree > MAX_DEGREE {
            return Err(self.err(
                &path,
                K::Invalid(format!(
                    "the expression has degree {degree} (integer powers multiply degrees); at most {MAX_DEGREE} is supported"
                )),
            ));
        }
        for name in expr.names() {
            let column = name_column(&src, &name).unwrap_or(1);
            let at = |kind| InputError::at(&self.file, &path, kind).with_column(column);
            match self.symbols.get(&name) {
                None => {
                    return Err(at(K::UnknownName {
                        hint: suggestion(&name, self.symbols.keys().map(String::as_str)),
                        name,
                    }))
                }
                Some(Symbol::Input(_)) if ctx != Context::Law => {
                    return Err(at(K::Invalid(format!(
                        "the input `{name}` may enter only through G and a fault's \
                         `regressor` or `excitation`"
                    ))))
                }
                Some(Symbol::State(_)) if ctx == Context::Linear => {
                    return Err(at(K::StateInLinearPart {
                        state: name,
                        via: String::new(),
                    }))
                }
                Some(Symbol::Expression(i)) if ctx == Context::Linear => {
                    if let Some(&s) = expr_states.get(*i).and_then(|s| s.iter().next()) {
                        return Err(at(K::StateInLinearPart {
                            state: self.state_name(s),
                            via: format!(" through `{name}`"),
                        }));
                    }
                }
                _ => {}
            }
        }
        Ok(Entry { src, expr, path })
    }

    fn state_name(&self, i: usize) -> String {
        self.symbols
            .iter()
            .find(|(_, s)| **s == Symbol::State(i))
            .map(|(k, _)| k.clone())
            .unwrap_or_default()
    }

    /// Named expressions in dependency order, with the states each depends on.
    fn named_expressions(
        &mut self,
        raw: &IndexMap<String, raw::Named>,
    ) -> Result<(Vec<NamedExpr>, Vec<BTreeSet<usize>>), InputError> {
        // Declare first (so expressions may refer to each other), then parse, then order.
        let names: Vec<&String> = raw.keys().collect();
        for (i, name) in names.iter().enumerate() {
            self.declare(
                name,
                Symbol::Expression(usize::MAX - i),
                format!("$.expressions.{name}"),
            )?;
        }
        let parsed: Vec<NamedExpr> = raw
            .iter()
            .map(|(name, ne)| {
                let entry = self.entry(
                    &ne.expr,
                    format!("$.expressions.{name}.expr"),
                    Context::Nonlinear,
                    &[],
                )?;
                Ok(NamedExpr {
                    name: name.clone(),
                    entry,
                    unit: ne.unit.clone(),
                    description: ne.description.clone(),
                })
            })
            .collect::<Result<_, InputError>>()?;
        let order = self.topological_order(&parsed)?;
        let mut ordered: Vec<NamedExpr> = Vec::with_capacity(parsed.len());
        let mut states: Vec<BTreeSet<usize>> = Vec::with_capacity(parsed.len());
        for (pos, &i) in order.iter().enumerate() {
            self.symbols
                .insert(parsed[i].name.clone(), Symbol::Expression(pos));
        }
        self.written_out_extents(&parsed, &order)?;
        for &i in &order {
            let mut deps = BTreeSet::new();
            for name in parsed[i].entry.expr.names() {
                match self.symbols.get(&name) {
                    Some(Symbol::State(s)) => {
                        deps.insert(*s);
                    }
                    Some(Symbol::Expression(j)) => deps.extend(states[*j].iter().copied()),
                    _ => {}
                }
            }
            states.push(deps);
            ordered.push(parsed[i].clone());
        }
        Ok((ordered, states))
    }

    /// Every named expression within [`MAX_DEPTH`] levels, a use of a named expression
    /// counting as one, and within [`MAX_WRITTEN_OUT`] nodes written out: code that follows
    /// named expressions (the Φ̇x correction) then recurses no deeper than through one
    /// parsed expression, and a chain of expressions each using the previous one twice
    /// cannot grow exponentially.
    fn written_out_extents(&self, parsed: &[NamedExpr], order: &[usize]) -> Result<(), InputError> {
        let mut extents: HashMap<&str, (usize, usize)> = HashMap::new();
        for &i in order {
            let e = &parsed[i];
            let used = |n: &str| extents.get(n).map(|&(d, s)| (d.saturating_add(1), s));
            let (depth, size) = e.entry.expr.extent(&used);
            if depth > MAX_DEPTH {
                let kind = K::NestingTooDeep {
                    found: depth,
                    limit: MAX_DEPTH,
                };
                return Err(self.err(&e.entry.path, kind));
            }
            if size > MAX_WRITTEN_OUT {
                let kind = K::WrittenOutTooLarge {
                    found: size,
                    limit: MAX_WRITTEN_OUT,
                };
                return Err(self.err(&e.entry.path, kind));
            }
            extents.insert(&e.name, (depth, size));
        }
        Ok(())
    }

    /// The named expressions in evaluation order: each after those it uses, otherwise in file
    /// order ([`kahn`], O(e log e) for e references).
    fn topological_order(&self, parsed: &[NamedExpr]) -> Result<Vec<usize>, InputError> {
        let index: HashMap<&str, usize> = parsed
            .iter()
            .enumerate()
            .map(|(i, e)| (e.name.as_str(), i))
            .collect();
        let uses: Vec<Vec<usize>> = parsed
            .iter()
            .map(|e| {
                e.entry
                    .expr
                    .names()
                    .iter()
                    .filter_map(|n| index.get(n.as_str()).copied())
                    .collect()
            })
            .collect();
        let (order, waiting) = kahn(&uses);
        if order.len() == parsed.len() {
            return Ok(order);
        }
        let cycle = expression_cycle(&uses, &waiting);
        let names: Vec<&str> = cycle.iter().map(|&i| parsed[i].name.as_str()).collect();
        let first = names.first().copied().unwrap_or_default();
        Err(self.err(
            format!("$.expressions.{first}"),
            K::Cycle(names.join(" → ")),
        ))
    }

    fn outputs(&self, raw: &raw::Model, n: usize) -> Result<(Vec<String>, Mat<f64>), InputError> {
        let p = raw.outputs.len();
        if p == 0 {
            return Err(self.err(
                "$.outputs",
                K::Invalid("a model needs at least one output".into()),
            ));
        }
        let mut seen = HashSet::new();
        if let Some(i) = raw.outputs.iter().position(|name| !seen.insert(name)) {
            return Err(self.err(
                format!("$.outputs[{i}]"),
                K::Duplicate(raw.outputs[i].clone()),
            ));
        }
        let Some(rows) = &raw.c else {
            // Measured states: C selects them.
            let mut c = Mat::zeros(p, n);
            for (i, name) in raw.outputs.iter().enumerate() {
                match self.symbols.get(name) {
                    Some(Symbol::State(j)) => c[(i, *j)] = 1.0,
                    _ => {
                        return Err(self.err(
                            format!("$.outputs[{i}]"),
                            K::UnknownName {
                                name: name.clone(),
                                hint: format!(
                                    "; outputs name measured states unless a C matrix is given{}",
                                    suggestion(name, raw.states.iter().map(|s| s.name.as_str()))
                                ),
                            },
                        ))
                    }
                }
            }
            return Ok((raw.outputs.clone(), c));
        };
        self.check_rows(rows.len(), p, "$.C", "rows (one per output)")?;
        let mut c = Mat::zeros(p, n);
        for (i, row) in rows.iter().enumerate() {
            self.check_rows(
                row.len(),
                n,
                &format!("$.C[{i}]"),
                "entries (one per state)",
            )?;
            if row.iter().all(|v| *v == 0.0) {
                return Err(self.err(
                    format!("$.C[{i}]"),
                    K::Invalid("an output row of C is all zero".into()),
                ));
            }
            for (j, v) in row.iter().enumerate() {
                c[(i, j)] = *v;
            }
        }
        Ok((raw.outputs.clone(), c))
    }

    fn check_rows(
        &self,
        found: usize,
        expected: usize,
        path: &str,
        what: &str,
    ) -> Result<(), InputError> {
        if found == expected {
            return Ok(());
        }
        Err(self.err(
            path,
            K::Dimension {
                expected: format!("{expected} {what}"),
                found: found.to_string(),
            },
        ))
    }

    fn matrix(
        &self,
        rows: &[Vec<raw::Entry>],
        name: &str,
        nrows: usize,
        ncols: usize,
        expr_states: &[BTreeSet<usize>],
    ) -> Result<Vec<Vec<Entry>>, InputError> {
        self.check_rows(
            rows.len(),
            nrows,
            &format!("$.{name}"),
            "rows (one per state)",
        )?;
        rows.iter()
            .enumerate()
            .map(|(i, row)| {
                let what = if name == "F" {
                    "entries (one per state)"
                } else {
                    "entries (one per input)"
                };
                self.check_rows(row.len(), ncols, &format!("$.{name}[{i}]"), what)?;
                row.iter()
                    .enumerate()
                    .map(|(j, e)| {
                        self.entry(
                            e,
                            format!("$.{name}[{i}][{j}]"),
                            Context::Linear,
                            expr_states,
                        )
                    })
                    .collect()
            })
            .collect()
    }

    fn vector(
        &self,
        v: &[raw::Entry],
        path: &str,
        n: usize,
        ctx: Context,
        expr_states: &[BTreeSet<usize>],
    ) -> Result<Vec<Entry>, InputError> {
        self.check_rows(v.len(), n, path, "entries (one per state)")?;
        v.iter()
            .enumerate()
            .map(|(i, e)| self.entry(e, format!("{path}[{i}]"), ctx, expr_states))
            .collect()
    }

    /// The E column of a fault or unknown input: a unit vector at `enters`, or `column`.
    fn column(
        &self,
        enters: Option<&str>,
        column: Option<&Vec<raw::Entry>>,
        path: &str,
        raw: &raw::Model,
        expr_states: &[BTreeSet<usize>],
    ) -> Result<(Vec<Entry>, Option<usize>), InputError> {
        let n = raw.states.len();
        match (enters, column) {
            (Some(state), None) => match self.symbols.get(state) {
                Some(Symbol::State(r)) => {
                    let col = (0..n)
                        .map(|i| {
                            let mut e = zero_entry(format!("{path}.enters"));
                            if i == *r {
                                e.src = "1".into();
                                e.expr = Expr::Num(1.0);
                            }
                            e
                        })
                        .collect();
                    Ok((col, Some(*r)))
                }
                _ => Err(self.err(
                    format!("{path}.enters"),
                    K::UnknownName {
                        name: state.to_string(),
                        hint: format!(
                            "; `enters` names a state{}",
                            suggestion(state, raw.states.iter().map(|s| s.name.as_str()))
                        ),
                    },
                )),
            },
            (None, Some(col)) => {
                let col = self.vector(
                    col,
                    &format!("{path}.column"),
                    n,
                    Context::Linear,
                    expr_states,
                )?;
                Ok((col, None))
            }
            _ => Err(self.err(
                path,
                K::Invalid(
                    "give exactly one of `enters` (a state name) and `column` (n entries of E)"
                        .into(),
                ),
            )),
        }
    }

    /// A sensor fault's zero column and its output, refusing `enters` or `column` beside it.
    fn sensor(
        &self,
        name: &str,
        f: &raw::Fault,
        path: &str,
        raw: &raw::Model,
    ) -> Result<WhereFaultEnters, InputError> {
        if f.enters.is_some() || f.column.is_some() {
            return Err(self.err(
                path,
                K::Invalid(
                    "give one of `enters` (a state), `column` (n entries of E) and `sensor` \
                     (an output)"
                        .into(),
                ),
            ));
        }
        let j = self.output_names(&[name.to_string()], &format!("{path}.sensor"), raw)?[0];
        let n = raw.states.len();
        let column = (0..n)
            .map(|_| zero_entry(format!("{path}.sensor")))
            .collect();
        Ok((column, None, Some(j)))
    }

    /// Output names as indices, each known and given once.
    fn output_names(
        &self,
        names: &[String],
        path: &str,
        raw: &raw::Model,
    ) -> Result<Vec<usize>, InputError> {
        let mut out: Vec<usize> = Vec::new();
        for (i, name) in names.iter().enumerate() {
            let Some(j) = raw.outputs.iter().position(|o| o == name) else {
                return Err(self.err(
                    format!("{path}[{i}]"),
                    K::UnknownName {
                        name: name.clone(),
                        hint: format!(
                            "; this names an output{}",
                            suggestion(name, raw.outputs.iter().map(String::as_str))
                        ),
                    },
                ));
            };
            if out.contains(&j) {
                return Err(self.err(format!("{path}[{i}]"), K::Duplicate(name.clone())));
            }
            out.push(j);
        }
        Ok(out)
    }

    /// The residual generators of `"isolation"`: names unique, faults and outputs known.
    fn isolation(
        &self,
        raw: &raw::Model,
        faults: &[Fault],
    ) -> Result<Vec<ResidualSpec>, InputError> {
        let mut seen = BTreeSet::new();
        raw.isolation
            .iter()
            .enumerate()
            .map(|(i, r)| {
                let path = format!("$.isolation[{i}]");
                if !seen.insert(r.name.clone()) {
                    return Err(self.err(format!("{path}.name"), K::Duplicate(r.name.clone())));
                }
                let mut blind = Vec::new();
                for (b, name) in r.blind.iter().enumerate() {
                    let Some(j) = faults.iter().position(|f| &f.name == name) else {
                        return Err(self.err(
                            format!("{path}.blind[{b}]"),
                            K::UnknownName {
                                name: name.clone(),
                                hint: format!(
                                    "; `blind` names faults{}",
                                    suggestion(name, faults.iter().map(|f| f.name.as_str()))
                                ),
                            },
                        ));
                    };
                    if blind.contains(&j) {
                        return Err(
                            self.err(format!("{path}.blind[{b}]"), K::Duplicate(name.clone()))
                        );
                    }
                    blind.push(j);
                }
                if blind.len() == faults.len() {
                    return Err(self.err(
                        format!("{path}.blind"),
                        K::Invalid("a residual blind to every fault detects nothing".into()),
                    ));
                }
                let outputs = r
                    .outputs
                    .as_ref()
                    .map(|o| self.output_names(o, &format!("{path}.outputs"), raw))
                    .transpose()?;
                Ok(ResidualSpec {
                    name: r.name.clone(),
                    description: r.description.clone(),
                    blind,
                    outputs,
                })
            })
            .collect()
    }

    fn faults(
        &self,
        raw: &raw::Model,
        expr_states: &[BTreeSet<usize>],
    ) -> Result<Vec<Fault>, InputError> {
        let mut seen = BTreeSet::new();
        raw.faults
            .iter()
            .enumerate()
            .map(|(i, f)| {
                let path = format!("$.faults[{i}]");
                if !seen.insert(f.name.clone()) {
                    return Err(self.err(format!("{path}.name"), K::Duplicate(f.name.clone())));
                }
                let (column, row, sensor) = match &f.sensor {
                    Some(name) => self.sensor(name, f, &path, raw)?,
                    None => {
                        let (column, row) = self.column(
                            f.enters.as_deref(),
                            f.column.as_ref(),
                            &path,
                            raw,
                            expr_states,
                        )?;
                        (column, row, None)
                    }
                };
                let outputs = f
                    .outputs
                    .as_ref()
                    .map(|o| self.output_names(o, &format!("{path}.outputs"), raw))
                    .transpose()?;
                let regressor = self.entry(
                    &f.regressor,
                    format!("{path}.regressor"),
                    Context::Law,
                    expr_states,
                )?;
                let excitation = match &f.excitation {
                    Some(e) => {
                        self.entry(e, format!("{path}.excitation"), Context::Law, expr_states)?
                    }
                    None => regressor.clone(),
                };
                Ok(Fault {
                    name: f.name.clone(),
                    description: f.description.clone(),
                    column,
                    row,
                    sensor,
                    outputs,
                    size: f.size.clone(),
                    unit: f.unit.clone(),
                    regressor,
                    feedback: self.feedback_spec(f, &path)?,
                    excitation,
                    min_excitation: self.nonnegative(f.min_excitation, &path, "min_excitation")?,
                    hold_s: self.nonnegative(f.hold_s, &path, "hold_s")?.unwrap_or(0.0),
                    law: self.law(f.identification.as_deref(), &path)?,
                    tracking_s: self.positive(f.tracking_s, &path, "tracking_s")?,
                    nuisances: self.nuisance_set(f.nuisances.as_deref(), &path)?,
                })
            })
            .collect()
    }
}

impl Builder {
    /// Parameters checked, signals with their declared derivatives resolved.
    fn signals(&self, m: IndexMap<String, raw::Quantity>) -> Result<Vec<Quantity>, InputError> {
        for (name, q) in &m {
            if let Some(d) = &q.derivative {
                if !m.contains_key(d) || d == name {
                    let others = m.keys().filter(|k| *k != name).map(String::as_str);
                    return Err(self.err(
                        format!("$.signals.{name}.derivative"),
                        K::Invalid(format!(
                            "the derivative of a signal must be another signal, not `{d}`{}",
                            suggestion(d, others)
                        )),
                    ));
                }
            }
        }
        if let Some(cycle) = derivative_cycle(&m) {
            return Err(self.err(
                format!("$.signals.{}.derivative", cycle[0]),
                K::DerivativeCycle(cycle.join(" → ")),
            ));
        }
        Ok(quantities(m))
    }

    /// No regressor is identically zero: the size estimate d̂/regressor would divide by 0.
    fn nonzero_regressors(
        &self,
        faults: &[Fault],
        expressions: &[NamedExpr],
    ) -> Result<(), InputError> {
        // In evaluation order, each named expression sees the zero ones before it.
        let mut zero: HashSet<&str> = HashSet::new();
        for ne in expressions {
            if ne.entry.expr.is_identically_zero(&|n| zero.contains(n)) {
                zero.insert(&ne.name);
            }
        }
        for f in faults {
            let r = &f.regressor;
            if r.expr.is_identically_zero(&|n| zero.contains(n)) {
                return Err(self.err(&r.path, K::ZeroRegressor(format!("`{}`", r.src))));
            }
        }
        Ok(())
    }

    /// A fault's `poles` or `gains`, at most one of them.
    fn feedback_spec(
        &self,
        f: &raw::Fault,
        path: &str,
    ) -> Result<Option<FeedbackSpec>, InputError> {
        match (&f.poles, &f.gains) {
            (Some(_), Some(_)) => Err(self.err(
                format!("{path}.gains"),
                K::Invalid("give `poles` or `gains`, not both".into()),
            )),
            (Some(p), None) if p.is_empty() => Err(self.err(
                format!("{path}.poles"),
                K::Invalid(
                    feedback::FeedbackParseError {
                        position: 1,
                        item: String::new(),
                        reason: "no values given".into(),
                    }
                    .to_string(),
                ),
            )),
            (Some(p), None) => {
                let poles = p
                    .iter()
                    .enumerate()
                    .map(|(i, e)| feedback::parse_pole(i, &e.0))
                    .collect::<Result<_, _>>()
                    .map_err(|e| self.err(format!("{path}.poles"), K::Invalid(e.to_string())))?;
                Ok(Some(FeedbackSpec::Poles(poles)))
            }
            (None, Some(g)) => Ok(Some(FeedbackSpec::Gains(g.clone()))),
            (None, None) => Ok(None),
        }
    }

    /// An optional field that must be finite and ≥ 0.
    fn law(&self, v: Option<&str>, path: &str) -> Result<Law, InputError> {
        match v {
            None => Ok(Law::Divide),
            Some(s) => Law::parse(s).ok_or_else(|| {
                self.err(
                    format!("{path}.identification"),
                    K::Invalid(format!(
                        "`identification` must be \"divide\" or \"drift_free\", got \"{s}\""
                    )),
                )
            }),
        }
    }

    fn nuisance_set(&self, v: Option<&str>, path: &str) -> Result<NuisanceSet, InputError> {
        match v {
            None | Some("drifting") => Ok(NuisanceSet::Drifting),
            Some("all") => Ok(NuisanceSet::All),
            Some(s) => Err(self.err(
                format!("{path}.nuisances"),
                K::Invalid(format!(
                    "`nuisances` must be \"drifting\" or \"all\", got \"{s}\""
                )),
            )),
        }
    }

    fn positive(&self, v: Option<f64>, path: &str, field: &str) -> Result<Option<f64>, InputError> {
        match v {
            Some(x) if !(x.is_finite() && x > 0.0) => Err(self.err(
                format!("{path}.{field}"),
                K::Invalid(format!("`{field}` must be a finite number > 0, got {x}")),
            )),
            _ => Ok(v),
        }
    }

    fn nonnegative(
        &self,
        v: Option<f64>,
        path: &str,
        field: &str,
    ) -> Result<Option<f64>, InputError> {
        match v {
            Some(x) if !(x.is_finite() && x >= 0.0) => Err(self.err(
                format!("{path}.{field}"),
                K::Invalid(format!("`{field}` must be a finite number ≥ 0, got {x}")),
            )),
            _ => Ok(v),
        }
    }
}

/// Kahn's algorithm on `uses[i]` (the nodes node `i` needs first), the smallest ready index
/// first: the order, and for each node how many of its uses were never done (> 0 on a cycle
/// or after one).
fn kahn(uses: &[Vec<usize>]) -> (Vec<usize>, Vec<usize>) {
    let mut used_by: Vec<Vec<usize>> = vec![Vec::new(); uses.len()];
    for (i, u) in uses.iter().enumerate() {
        for &j in u {
            used_by[j].push(i);
        }
    }
    let mut waiting: Vec<usize> = uses.iter().map(Vec::len).collect();
    let mut ready: BinaryHeap<Reverse<usize>> = (0..uses.len())
        .filter(|&i| waiting[i] == 0)
        .map(Reverse)
        .collect();
    let mut order = Vec::with_capacity(uses.len());
    while let Some(Reverse(i)) = ready.pop() {
        order.push(i);
        for &k in &used_by[i] {
            waiting[k] -= 1;
            if waiting[k] == 0 {
                ready.push(Reverse(k));
            }
        }
    }
    (order, waiting)
}

/// A cycle among the expressions left over by Kahn's algorithm (`waiting[i] > 0`): each of them
/// uses another left-over one, so following those uses from any of them closes a cycle.
/// The first index is repeated at the end.
fn expression_cycle(uses: &[Vec<usize>], waiting: &[usize]) -> Vec<usize> {
    let left = |i: usize| waiting[i] > 0;
    let Some(start) = (0..waiting.len()).find(|&i| left(i)) else {
        return Vec::new();
    };
    let mut walk = vec![start];
    let mut seen = vec![usize::MAX; waiting.len()];
    seen[start] = 0;
    let mut at = start;
    while let Some(&next) = uses[at].iter().find(|&&j| left(j)) {
        if seen[next] != usize::MAX {
            let mut cycle = walk.split_off(seen[next]);
            cycle.push(next);
            return cycle;
        }
        seen[next] = walk.len();
        walk.push(next);
        at = next;
    }
    walk
}

/// A cycle of declared signal derivatives (`a` → its derivative `b` → … → `a`), by name,
/// the first name repeated at the end. Each signal has at most one derivative, so following
/// them from every signal once finds any cycle in linear time.
fn derivative_cycle(m: &IndexMap<String, raw::Quantity>) -> Option<Vec<String>> {
    let next = |i: usize| m[i].derivative.as_ref().and_then(|d| m.get_index_of(d));
    // 0: not visited, 1: on the current walk, 2: leads to no cycle.
    let mut state = vec![0u8; m.len()];
    for start in 0..m.len() {
        let mut walk = Vec::new();
        let mut at = Some(start);
        while let Some(i) = at.filter(|&i| state[i] == 0) {
            state[i] = 1;
            walk.push(i);
            at = next(i);
        }
        if let Some(i) = at.filter(|&i| state[i] == 1) {
            let from = walk.iter().position(|&w| w == i).unwrap_or(0);
            let names = walk[from..].iter().chain([&i]);
            return Some(
                names
                    .map(|&w| m.get_index(w).map_or_else(String::new, |(k, _)| k.clone()))
                    .collect(),
            );
        }
        walk.iter().for_each(|&w| state[w] = 2);
    }
    None
}

fn zero_entry(path: String) -> Entry {
    Entry {
        src: "0".into(),
        expr: Expr::Num(0.0),
        path,
    }
}

fn is_identifier(s: &str) -> bool {
    let mut chars = s.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

fn variable(v: raw::Variable) -> Variable {
    Variable {
        name: v.name,
        unit: v.unit,
        description: v.description,
        value: v.value,
    }
}

fn quantities(m: IndexMap<String, raw::Quantity>) -> Vec<Quantity> {
    m.into_iter()
        .map(|(name, q)| Quantity {
            name,
            value: q.value,
            unit: q.unit,
            description: q.description,
            note: q.note,
            derivative: q.derivative,
        })
        .collect()
}

/// A matrix entry as written in a file (a JSON number or an expression string), before
/// parsing; reference files use it too.
pub use raw::Entry as RawEntry;

#[cfg(test)]
mod tests {
    use super::*;

    fn servo() -> Model {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/servo.json");
        match Model::from_file(&path) {
            Ok(m) => m,
            Err(e) => panic!("servo model: {e}"),
        }
    }

    /// The servo model changed by `change`, validated.
    fn changed(change: impl FnOnce(&mut serde_json::Value)) -> Result<Model, InputError> {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/servo.json");
        let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{e}"));
        let mut v: serde_json::Value =
            serde_json::from_str(&text).unwrap_or_else(|e| panic!("{e}"));
        change(&mut v);
        Model::from_json_str(&v.to_string(), "m.json")
    }

    /// The error of the servo model changed by `change`: (path, kind).
    fn refused(change: impl FnOnce(&mut serde_json::Value)) -> (Option<String>, K) {
        match changed(change) {
            Ok(_) => panic!("accepted"),
            Err(e) => (e.location.path.clone(), e.kind),
        }
    }

    #[test]
    fn the_size_limit_can_be_raised_by_the_caller() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/servo.json");
        let small = InputLimits { max_bytes: 1000 };
        let e = Model::from_file_with(&path, small)
            .err()
            .unwrap_or_else(|| panic!("read"));
        assert!(matches!(e.kind, K::TooLarge { limit: 1000, .. }), "{e}");
        let large = InputLimits { max_bytes: 1 << 30 };
        assert!(Model::from_file_with(&path, large).is_ok());
    }

    #[test]
    fn an_output_named_twice_is_refused() {
        let (path, kind) = refused(|m| m["outputs"] = serde_json::json!(["a_g", "I", "a_g"]));
        assert_eq!(path.as_deref(), Some("$.outputs[2]"));
        assert_eq!(kind, K::Duplicate("a_g".into()));
        // With C, outputs are free names, still one each.
        let (path, _) = refused(|m| {
            m["outputs"] = serde_json::json!(["y", "y"]);
            m["C"] = serde_json::json!([[1, 0, 0, 0, 0], [0, 0, 0, 0, 1]]);
        });
        assert_eq!(path.as_deref(), Some("$.outputs[1]"));
    }

    #[test]
    fn a_regressor_identically_zero_is_refused() {
        for (i, r) in [
            (0, "0"),
            (1, "a_m_dot - a_m_dot"),
            (2, "0*I/L"),
            (0, "sign(a_g_dot)*Z"),
        ] {
            let (path, kind) = refused(|m| {
                m["expressions"]["Z"] = serde_json::json!({ "expr": "H - H" });
                m["faults"][i]["regressor"] = serde_json::json!(r);
            });
            assert_eq!(path, Some(format!("$.faults[{i}].regressor")), "{r}");
            assert_eq!(kind, K::ZeroRegressor(format!("`{r}`")), "{r}");
        }
        // Zero at the operating point is not zero identically.
        assert!(changed(|m| m["faults"][0]["regressor"] = serde_json::json!("a_g - q2")).is_ok());
    }

    #[test]
    fn a_cycle_of_signal_derivatives_is_refused_and_named() {
        let (path, kind) =
            refused(|m| m["signals"]["q3_ddot"]["derivative"] = serde_json::json!("q3"));
        assert_eq!(path.as_deref(), Some("$.signals.q3.derivative"));
        assert_eq!(
            kind,
            K::DerivativeCycle("q3 → q3_dot → q3_ddot → q3".into())
        );
        let (_, kind) = refused(|m| m["signals"]["q1_dot"]["derivative"] = serde_json::json!("q1"));
        assert_eq!(kind, K::DerivativeCycle("q1 → q1_dot → q1".into()));
        // A chain that ends is fine.
        let m = changed(|m| m["signals"]["q1_dot"]["derivative"] = serde_json::json!("q3"));
        assert!(m.is_ok());
    }

    /// Named expressions `e1 … en`, `e1` = `first`, `ek` = `step` with `{}` for `e(k-1)`.
    fn chain(n: usize, first: &str, step: &str, reversed: bool) -> serde_json::Value {
        let mut items: Vec<(String, serde_json::Value)> = (1..=n)
            .map(|k| {
                let expr = if k == 1 {
                    first.to_string()
                } else {
                    step.replace("{}", &format!("e{}", k - 1))
                };
                (format!("e{k}"), serde_json::json!({ "expr": expr }))
            })
            .collect();
        if reversed {
            items.reverse();
        }
        serde_json::Value::Object(items.into_iter().collect())
    }

    #[test]
    fn named_expressions_are_ordered_in_file_order_where_free() {
        let m = changed(|m| {
            m["expressions"] = chain(200, "q1", "2*{}", true);
            m["expressions"]["H"] = serde_json::json!({ "expr": "1 + q3" });
            m["expressions"]["h"] = serde_json::json!({ "expr": "q3_dot" });
            m["expressions"]["M_E"] = serde_json::json!({ "expr": "e200*a_g" });
        });
        let m = m.unwrap_or_else(|e| panic!("{e}"));
        let names: Vec<&str> = m.expressions.iter().map(|e| e.name.as_str()).collect();
        assert_eq!(&names[..3], ["e1", "e2", "e3"]);
        assert_eq!(&names[199..], ["e200", "H", "h", "M_E"]);
    }

    #[test]
    fn a_cycle_of_named_expressions_is_named_by_its_members() {
        let (path, kind) = refused(|m| {
            m["expressions"] = chain(50, "e50 + q1", "{}", false);
            m["expressions"]["H"] = serde_json::json!({ "expr": "1 + q3" });
            m["expressions"]["h"] = serde_json::json!({ "expr": "q3_dot" });
            m["expressions"]["M_E"] = serde_json::json!({ "expr": "a_g + e7" });
        });
        assert_eq!(path.as_deref(), Some("$.expressions.e1"));
        let K::Cycle(cycle) = kind else {
            panic!("not a cycle: {kind}")
        };
        // e1 uses e50, which uses e49, …, e2 uses e1; H, h and M_E are not part of it.
        let want: Vec<String> = std::iter::once(1)
            .chain((2..=50).rev())
            .chain([1])
            .map(|k| format!("e{k}"))
            .collect();
        assert_eq!(cycle, want.join(" → "));
    }

    #[test]
    fn named_expressions_nest_at_most_max_depth_levels() {
        let model = |n: usize, step: &str| {
            changed(|m| {
                m["expressions"] = chain(n, "q3", step, false);
                m["expressions"]["H"] = serde_json::json!({ "expr": "5 + q3" });
                m["expressions"]["h"] = serde_json::json!({ "expr": "q3_dot" });
                m["expressions"]["M_E"] = serde_json::json!({ "expr": "a_g" });
            })
        };
        // e1 = q3 is 1 deep, each use one more: e1000 is 1000 deep, e1001 too deep.
        assert!(model(MAX_DEPTH, "{}").is_ok());
        let e = model(MAX_DEPTH + 1, "{}")
            .err()
            .unwrap_or_else(|| panic!("accepted"));
        assert_eq!(e.location.path.as_deref(), Some("$.expressions.e1001.expr"));
        assert_eq!(
            e.kind,
            K::NestingTooDeep {
                found: 1001,
                limit: MAX_DEPTH
            }
        );
        // Each using the previous one twice: e_k has 2^k - 1 nodes written out, e14 16383.
        let e = model(20, "{}*{}")
            .err()
            .unwrap_or_else(|| panic!("accepted"));
        assert!(
            matches!(
                e.kind,
                K::WrittenOutTooLarge {
                    limit: MAX_WRITTEN_OUT,
                    ..
                }
            ),
            "{e}"
        );
        assert_eq!(e.location.path.as_deref(), Some("$.expressions.e14.expr"));
    }

    #[test]
    fn servo_dimensions_and_outputs() {
        let m = servo();
        assert_eq!((m.n(), m.p(), m.inputs.len(), m.faults.len()), (5, 3, 1, 3));
        // C selects a_g, a_m_dot, I.
        let picks: Vec<usize> = (0..3)
            .map(|i| (0..5).find(|&j| m.c[(i, j)] == 1.0).unwrap_or(99))
            .collect();
        assert_eq!(picks, vec![0, 3, 4]);
        assert_eq!(
            m.faults.iter().map(|f| f.row).collect::<Vec<_>>(),
            vec![Some(1), Some(3), Some(4)]
        );
    }

    #[test]
    fn m_e_depends_on_the_gear_angle_through_q2() {
        let m = servo();
        let me = Expr::Name("M_E".into());
        assert_eq!(m.state_deps(&me).into_iter().collect::<Vec<_>>(), vec![0]);
        let deps = m.dependencies(&me);
        for name in [
            "a_g", "q1_dot", "q3", "q3_dot", "q3_ddot", "g", "l2", "J_s3",
        ] {
            assert!(deps.contains(name), "M_E should depend on {name}: {deps:?}");
        }
        assert!(
            !deps.contains("q2") && !deps.contains("q1"),
            "q2 is followed down, q1 unused: {deps:?}"
        );
        // B row 2 depends on a_g (through M_E) and a_g_dot (sign), nothing else among states.
        assert_eq!(
            m.state_deps(&m.b[1].expr).into_iter().collect::<Vec<_>>(),
            vec![0, 1]
        );
    }

    #[test]
    fn named_expressions_evaluate_to_eq_26() {
        let m = servo();
        let mut p = m.default_point();
        let (q3, q3d) = (0.3, -0.7);
        assert!(p.set("q3", q3).is_ok() && p.set("q3_dot", q3d).is_ok());
        let ev = match m.evaluate(&p) {
            Ok(ev) => ev,
            Err(e) => panic!("{e}"),
        };
        // Section 5 values: H = 0.14 + 0.2 + 5·0.04 + 5·0.04 + 10·0.25 + 5·0.25 + 2·0.5·(1 + 2.5) cos q3.
        let h_big = 0.14 + 0.2 + 0.2 + 0.2 + 2.5 + 1.25 + 3.5 * q3.cos();
        let h_small = -3.5 * q3d * q3.sin();
        assert!((ev.values["H"] - h_big).abs() < 1e-12 * h_big);
        assert!((ev.values["h"] - h_small).abs() < 1e-12 * h_small.abs());
        // F[1][1] = -(k_vg + h)/H.
        let want = -(0.005 + h_small) / h_big;
        assert!((ev.f[(1, 1)] - want).abs() < 1e-12 * want.abs());
    }

    #[test]
    fn suggestion_finds_close_names() {
        let known = ["c", "i_g", "k_vg", "h", "H"];
        assert_eq!(
            suggestion("k_gv", known.iter().copied()),
            "; did you mean `k_vg`?"
        );
        assert!(
            suggestion("completely_different", known.iter().copied()).starts_with("; known names:")
        );
    }
}
