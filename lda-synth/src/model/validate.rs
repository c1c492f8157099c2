//! Validation of a model file: the file as read (`raw`) made a [`Model`], one rule at a
//! time, every problem reported with the file, the JSON path and, inside an expression, the
//! column.

use super::feedback::{self, FeedbackSpec};
use super::graph::{derivative_cycle, expression_cycle, kahn};
use super::raw;
use super::suggest::suggestion;
use super::{
    Disturbance, Entry, Fault, Law, Model, NamedExpr, NuisanceSet, Quantity, ResidualSpec, Symbol,
    Variable,
};
use crate::input::error::{InputError, InputErrorKind as K};
use crate::input::{self, parse_json, InputLimits};
use crate::lang::expr::{name_column, Expr, MAX_DEGREE, MAX_DEPTH};
use faer::Mat;
use indexmap::IndexMap;
use std::collections::{BTreeSet, HashMap, HashSet};
use std::path::Path;

/// The most nodes (numbers, names, operations, calls) a named expression may have with the
/// named expressions it uses written out. The servo model's largest, `M_E`, has fewer than 100.
pub const MAX_WRITTEN_OUT: usize = 10_000;

impl Model {
    /// Read and validate a model file (`-`: standard input) within the default
    /// [`InputLimits`].
    pub fn from_file(path: &Path) -> Result<Model, InputError> {
        Model::from_file_with(path, InputLimits::default())
    }

    /// Read and validate a model file (`-`: standard input) within `limits`.
    pub fn from_file_with(path: &Path, limits: InputLimits) -> Result<Model, InputError> {
        let raw: raw::Model = input::read_json_with(path, limits).map_err(other_file_kind)?;
        Builder::new(&input::display_name(path)).build(raw)
    }

    /// Validate a model given as JSON text; `file` names it in errors.
    pub fn from_json_str(text: &str, file: &str) -> Result<Model, InputError> {
        let raw: raw::Model = parse_json(text, file).map_err(other_file_kind)?;
        Builder::new(file).build(raw)
    }
}

/// Where a fault enters: its column of E, the state row of `enters`, the output of `sensor`.
type WhereFaultEnters = (Vec<Entry>, Option<usize>, Option<usize>);

/// An unknown top-level field that another kind of lda file has, with what to do with such a
/// file: a scenario given to `lda derive` says to run it with `lda simulate`.
fn other_file_kind(mut e: InputError) -> InputError {
    let K::Schema(message) = &e.kind else {
        return e;
    };
    let file = &e.location.file;
    let hint = match e.location.path.as_deref() {
        Some("$.model") => format!(
            "a scenario names the `model` it runs: run it with `lda simulate {file} --out DIR`; \
             a reference file, with `lda check MODEL --reference {file}`"
        ),
        Some("$.scenario" | "$.runs") => {
            format!("a campaign names its `scenario`: run it with `lda campaign {file} --out DIR`")
        }
        Some("$.sensors") => format!(
            "a sensor spec: give it to `lda robustness MODEL --sensors {file}` or `lda sensors \
             MODEL --spec {file}`"
        ),
        Some("$.time") => {
            format!("a log mapping: give it to `lda replay --map {file} MODEL LOG`")
        }
        _ => return e,
    };
    if let Some(field) = message.strip_prefix("unknown field ") {
        let field = field.split(',').next().unwrap_or(field);
        e.kind = K::Schema(format!(
            "unknown field {field}: this is not a model file; {hint}"
        ));
    }
    e
}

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
                K::Invalid(format!(
                    "`{field}` must be a finite number > 0, got {}",
                    crate::input::number::Num(x)
                )),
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
                K::Invalid(format!(
                    "`{field}` must be a finite number ≥ 0, got {}",
                    crate::input::number::Num(x)
                )),
            )),
            _ => Ok(v),
        }
    }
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
