//! Controllers written as expressions in the scenario file, for any model.
//!
//! At each sample $t_k$ (interval Δt) an `expressions` controller evaluates, in this order:
//! its `references` (expressions of t, `constants`, the model's parameters and earlier
//! references), its `values` (each may use t, `dt` = Δt, the measured outputs by output
//! name, the signals, the parameters, the model's named expressions that need only these,
//! constants, references, controller states and earlier values), then
//! $u_j$ for every input of the model; u is held until $t_{k+1}$. Then every controller
//! state takes its `update`, all evaluated with the values at $t_k$:
//! $$s_{k+1} = f(s_k, y_k, \rho_k, t_k),\qquad s_0 = \text{initial},$$
//! which is enough for a PI loop ($z_{k+1} = z_k + Δt\,e_k$), a backward difference
//! ($y_{\text{prev},k+1} = y_k$) or a filter. An `open_loop` controller reads no samples:
//! its u are expressions of t, constants, parameters and references only.

use super::controller::{Controller, ControllerError, RawController, SpecError};
use crate::eval::{compile, load, Program, Slots};
use lda_synth::lang::expr::{name_column, Expr};
use lda_synth::model::suggestion;
use lda_synth::Model;
use std::collections::BTreeSet;

/// One named expression as written.
#[derive(Debug, Clone)]
pub struct Written {
    /// Its name.
    pub name: String,
    /// Parsed.
    pub expr: Expr,
    /// As written (for columns).
    pub src: String,
}

/// A controller state as written.
#[derive(Debug, Clone)]
pub struct StateSpec {
    /// Its name.
    pub name: String,
    /// Its value at t = 0.
    pub initial: f64,
    /// Its update.
    pub update: Written,
}

/// A validated `open_loop` or `expressions` controller.
#[derive(Debug, Clone)]
pub struct ExpressionsSpec {
    /// `open_loop`: no samples are read.
    pub open_loop: bool,
    /// Named numbers.
    pub constants: Vec<(String, f64)>,
    /// Expressions of t, in order.
    pub references: Vec<Written>,
    /// Controller states.
    pub states: Vec<StateSpec>,
    /// Intermediate expressions, in order.
    pub values: Vec<Written>,
    /// One per input.
    pub u: Vec<Written>,
}

fn parse_group(
    group: &str,
    items: impl IntoIterator<Item = (String, String)>,
) -> Result<Vec<Written>, SpecError> {
    items
        .into_iter()
        .map(|(name, src)| {
            let expr = Expr::parse(&src)
                .map_err(|e| (format!(".{group}.{name}"), e.message, Some(e.column)))?;
            Ok(Written { name, expr, src })
        })
        .collect()
}

impl ExpressionsSpec {
    /// Parse the expressions of `raw`; names are checked against the model at
    /// [`ExpressionsSpec::build`].
    ///
    /// # Errors
    /// A path below `$.controller`, the message and the column.
    pub fn parse(raw: RawController, open_loop: bool) -> Result<Self, SpecError> {
        for (n, v) in &raw.constants {
            if !v.is_finite() {
                return Err((
                    format!(".constants.{n}"),
                    format!("must be finite, got {v}"),
                    None,
                ));
            }
        }
        let mut states = Vec::new();
        for (name, st) in raw.states {
            let path = format!(".states.{name}");
            if !st.initial.is_finite() {
                let m = format!("must be finite, got {}", st.initial);
                return Err((format!("{path}.initial"), m, None));
            }
            let expr = Expr::parse(&st.update)
                .map_err(|e| (format!("{path}.update"), e.message, Some(e.column)))?;
            let update = Written {
                name: name.clone(),
                expr,
                src: st.update,
            };
            states.push(StateSpec {
                name,
                initial: st.initial,
                update,
            });
        }
        Ok(ExpressionsSpec {
            open_loop,
            constants: raw.constants.into_iter().collect(),
            references: parse_group("references", raw.references)?,
            states,
            values: parse_group("values", raw.values)?,
            u: parse_group("u", raw.u)?,
        })
    }

    /// The controller for `model`, run every `dt` seconds.
    ///
    /// # Errors
    /// A name used is not available where it is used, a name is defined twice, an input of
    /// the model has no expression or an expression names no input.
    pub fn build(&self, model: &Model, dt: f64) -> Result<ExpressionController, ControllerError> {
        Builder::new(model, dt).finish(self, model)
    }
}

/// The compiled controller.
#[derive(Debug, Clone)]
pub struct ExpressionController {
    values: Vec<f64>,
    signals: Vec<usize>,
    outputs: Vec<usize>,
    /// Model expressions, references and values: (slot, program), in order.
    steps: Vec<(usize, Program)>,
    u: Vec<Program>,
    /// (state slot, update).
    updates: Vec<(usize, Program)>,
    next: Vec<f64>,
}

impl Controller for ExpressionController {
    fn control(&mut self, t: f64, y: &[f64], signals: &[f64], u: &mut [f64]) {
        self.values[0] = t;
        load(&mut self.values, &self.signals, signals);
        load(&mut self.values, &self.outputs, y);
        for (slot, p) in &self.steps {
            self.values[*slot] = p.eval(&self.values);
        }
        for (v, p) in u.iter_mut().zip(&self.u) {
            *v = p.eval(&self.values);
        }
        for (n, (_, p)) in self.next.iter_mut().zip(&self.updates) {
            *n = p.eval(&self.values);
        }
        for (n, (slot, _)) in self.next.iter().zip(&self.updates) {
            self.values[*slot] = *n;
        }
    }
}

/// The slot table as it grows, with what each name is, for the error messages.
struct Builder {
    slots: Slots,
    values: Vec<f64>,
    /// What every name is ("an output", "a constant", …).
    what: Vec<&'static str>,
    signals: Vec<usize>,
    outputs: Vec<usize>,
    steps: Vec<(usize, Program)>,
}

/// Where a name of a group may come from.
const BASE_FOR_REFERENCES: &[&str] = &["t", "a parameter", "a constant", "a reference"];

impl Builder {
    fn new(model: &Model, dt: f64) -> Builder {
        let mut b = Builder {
            slots: Slots::new(),
            values: Vec::new(),
            what: Vec::new(),
            signals: Vec::new(),
            outputs: Vec::new(),
            steps: Vec::new(),
        };
        b.define("t", "t", 0.0);
        b.define("dt", "dt", dt);
        for q in &model.parameters {
            b.define(&q.name, "a parameter", q.value);
        }
        b.signals = model
            .signals
            .iter()
            .map(|q| b.define(&q.name, "a signal", 0.0))
            .collect();
        b.outputs = model
            .outputs
            .iter()
            .map(|o| b.define(o, "an output", 0.0))
            .collect();
        // The model's named expressions that the samples determine (not those of an
        // unmeasured state), each after those it uses.
        for e in &model.expressions {
            if let Ok(p) = compile(&e.entry.expr, &b.slots) {
                let slot = b.define(&e.name, "a named expression of the model", 0.0);
                b.steps.push((slot, p));
            }
        }
        b
    }

    fn define(&mut self, name: &str, what: &'static str, value: f64) -> usize {
        let i = self.slots.add(name);
        self.values.push(value);
        self.what.push(what);
        i
    }

    /// Define a name of the controller; refused if the model or the controller has it.
    fn fresh(
        &mut self,
        path: &str,
        name: &str,
        what: &'static str,
        value: f64,
    ) -> Result<usize, ControllerError> {
        if let Some(i) = self.slots.get(name) {
            let m = format!("`{name}` is already {}", self.what[i]);
            return Err(invalid(path, None, m));
        }
        Ok(self.define(name, what, value))
    }

    /// Compile `w` at `path`; the names it uses must be of the kinds `allowed` (None: any).
    fn program(
        &self,
        path: &str,
        w: &Written,
        allowed: Option<&[&str]>,
    ) -> Result<Program, ControllerError> {
        let p = compile(&w.expr, &self.slots).map_err(|u| {
            let hint = suggestion(&u.name, self.slots.names().iter().map(String::as_str));
            invalid(
                path,
                name_column(&w.src, &u.name),
                format!("`{}` is not defined here{hint} (see models/scenarios/README.md for the names a controller can use)", u.name),
            )
        })?;
        if let Some(allowed) = allowed {
            let names: BTreeSet<String> = w.expr.names();
            for n in names {
                let Some(i) = self.slots.get(&n) else {
                    continue;
                };
                if !allowed.contains(&self.what[i]) {
                    return Err(invalid(
                        path,
                        name_column(&w.src, &n),
                        format!(
                            "`{n}` is {}; here only {} may be used",
                            self.what[i],
                            allowed.join(", ")
                        ),
                    ));
                }
            }
        }
        Ok(p)
    }

    fn finish(
        mut self,
        spec: &ExpressionsSpec,
        model: &Model,
    ) -> Result<ExpressionController, ControllerError> {
        for (n, v) in &spec.constants {
            self.fresh(&format!("$.controller.constants.{n}"), n, "a constant", *v)?;
        }
        for r in &spec.references {
            let path = format!("$.controller.references.{}", r.name);
            let p = self.program(&path, r, Some(BASE_FOR_REFERENCES))?;
            let slot = self.fresh(&path, &r.name, "a reference", 0.0)?;
            self.steps.push((slot, p));
        }
        let mut state_slots = Vec::new();
        for s in &spec.states {
            let path = format!("$.controller.states.{}", s.name);
            state_slots.push(self.fresh(&path, &s.name, "a controller state", s.initial)?);
        }
        for v in &spec.values {
            let path = format!("$.controller.values.{}", v.name);
            let p = self.program(&path, v, None)?;
            let slot = self.fresh(&path, &v.name, "a value", 0.0)?;
            self.steps.push((slot, p));
        }
        let open: Option<&[&str]> = spec.open_loop.then_some(BASE_FOR_REFERENCES);
        let u = self.inputs(spec, model, open)?;
        let mut updates = Vec::new();
        for (s, slot) in spec.states.iter().zip(state_slots) {
            let path = format!("$.controller.states.{}.update", s.name);
            updates.push((slot, self.program(&path, &s.update, None)?));
        }
        Ok(ExpressionController {
            next: vec![0.0; updates.len()],
            values: self.values,
            signals: self.signals,
            outputs: self.outputs,
            steps: self.steps,
            u,
            updates,
        })
    }

    /// One program per input of the model, in the model's order.
    fn inputs(
        &self,
        spec: &ExpressionsSpec,
        model: &Model,
        allowed: Option<&[&str]>,
    ) -> Result<Vec<Program>, ControllerError> {
        for w in &spec.u {
            if !model.inputs.iter().any(|i| i.name == w.name) {
                let hint = suggestion(&w.name, model.inputs.iter().map(|i| i.name.as_str()));
                return Err(invalid(
                    &format!("$.controller.u.{}", w.name),
                    None,
                    format!("`{}` is not an input of the model{hint}", w.name),
                ));
            }
        }
        model
            .inputs
            .iter()
            .map(|i| {
                let w = spec.u.iter().find(|w| w.name == i.name).ok_or_else(|| {
                    invalid(
                        "$.controller.u",
                        None,
                        format!("the model's input `{}` has no expression", i.name),
                    )
                })?;
                self.program(&format!("$.controller.u.{}", w.name), w, allowed)
            })
            .collect()
    }
}

fn invalid(path: &str, column: Option<usize>, message: String) -> ControllerError {
    ControllerError::Invalid {
        path: path.to_string(),
        column,
        message,
    }
}
