//! The plant itself: its compiled code, injections, C and scratch space, built from a model,
//! the signal expressions and the fault injections; and its sizes and names.

use super::code::{Code, Parts};
use super::compile::{Builder, Layout};
use super::error::PlantError;
use super::faults::{injections, FaultInjection, Injection};
use super::scratch::Scratch;
use crate::eval::{compile, Program, Slots};
use lda_synth::lang::expr::Expr;
use lda_synth::Model;
use std::cell::RefCell;

/// The simulated actuator (see the module documentation).
#[derive(Debug, Clone)]
pub struct Plant {
    pub(super) n: usize,
    pub(super) m: usize,
    pub(super) slots: Slots,
    pub(super) layout: Layout,
    pub(super) n_signs: usize,
    /// For each `sign()`: the state that is its argument, if it is one (it can slide).
    pub(super) slide_state: Vec<Option<usize>>,
    pub(super) code: Code,
    pub(super) injections: Vec<Injection>,
    /// C, row-major p × n.
    pub(super) c: Vec<f64>,
    pub(super) state_names: Vec<String>,
    pub(super) output_names: Vec<String>,
    /// Whether `sign()` switchings are located (fault windows always are).
    pub(super) locate: bool,
    pub(super) scratch: RefCell<Scratch>,
}

/// The given signal expressions in the model's order, or the first mismatch.
fn order_signals<'a>(
    model: &Model,
    given: &'a [(String, Expr)],
) -> Result<Vec<&'a Expr>, PlantError> {
    let is_signal = |n: &str| model.signals.iter().any(|s| s.name == n);
    for (i, (name, _)) in given.iter().enumerate() {
        if !is_signal(name) {
            let known: Vec<&str> = model.signals.iter().map(|s| s.name.as_str()).collect();
            return Err(PlantError::ExtraSignal {
                name: name.clone(),
                known: known.join(", "),
            });
        }
        if given[..i].iter().any(|(n, _)| n == name) {
            return Err(PlantError::DuplicateSignal(name.clone()));
        }
    }
    model
        .signals
        .iter()
        .map(|s| match given.iter().find(|(n, _)| *n == s.name) {
            Some((_, e)) => Ok(e),
            None => Err(PlantError::MissingSignal(s.name.clone())),
        })
        .collect()
}

/// True if the model defines a symbol named `t`.
fn uses_t(model: &Model) -> bool {
    let q = model
        .parameters
        .iter()
        .chain(&model.signals)
        .map(|q| &q.name);
    let v = model.states.iter().chain(&model.inputs).map(|v| &v.name);
    let e = model.expressions.iter().map(|e| &e.name);
    q.chain(v).chain(e).any(|n| n == "t")
}

/// The index of the state `a` is, if it is a bare state name.
fn state_index(model: &Model, a: &Expr) -> Option<usize> {
    match a {
        Expr::Name(n) => model.states.iter().position(|s| s.name == *n),
        _ => None,
    }
}

impl Plant {
    /// Builds the plant of `model` with each signal given as an expression of `t` (and
    /// the parameters) and the faults to inject.
    ///
    /// # Errors
    ///
    /// A [`PlantError`] for a missing, extra or repeated signal, an unknown name in a
    /// signal or size expression, an injection of a fault the model does not have or
    /// with an invalid window, and a model that defines `t`.
    pub fn new(
        model: &Model,
        signals: &[(String, Expr)],
        faults: Vec<FaultInjection>,
    ) -> Result<Plant, PlantError> {
        if uses_t(model) {
            return Err(PlantError::ReservedTime);
        }
        let exprs = order_signals(model, signals)?;
        let mut slots = Slots::new();
        slots.add("t");
        model.parameters.iter().for_each(|q| _ = slots.add(&q.name));
        let signal_progs = Self::signal_programs(model, &exprs, &slots)?;
        let injections = injections(model, &slots, faults)?;
        let (mut b, layout) = Builder::new(model, slots);
        let rhs = b.rhs(model)?;
        let (n, m, p) = (model.n(), model.inputs.len(), model.p());
        let c = (0..p * n).map(|k| model.c[(k / n, k % n)]).collect();
        let params: Vec<f64> = model.parameters.iter().map(|q| q.value).collect();
        let (code, vals) = Code::new(&Parts {
            params: &params,
            layout,
            n,
            m,
            n_slots: b.slots.len(),
            signals: &signal_progs,
            time_items: &b.time_items,
            items: &b.items,
            rhs: &rhs,
            injections: &injections,
        });
        let scratch = Scratch::new(vals, n, m, b.signs.len(), model.faults.len());
        Ok(Plant {
            n,
            m,
            n_signs: b.signs.len(),
            slide_state: b.signs.iter().map(|a| state_index(model, a)).collect(),
            slots: b.slots,
            layout,
            code,
            injections,
            c,
            state_names: model.states.iter().map(|v| v.name.clone()).collect(),
            output_names: model.outputs.clone(),
            locate: true,
            scratch: RefCell::new(scratch),
        })
    }

    /// Compiles the signal expressions against `[t, parameters]`.
    fn signal_programs(
        model: &Model,
        exprs: &[&Expr],
        base: &Slots,
    ) -> Result<Vec<Program>, PlantError> {
        let one = |(q, e): (&lda_synth::model::Quantity, &&Expr)| {
            compile(e, base).map_err(|source| PlantError::Signal {
                signal: q.name.clone(),
                source,
            })
        };
        model.signals.iter().zip(exprs).map(one).collect()
    }

    /// Switches the location of `sign()` switchings in [`Plant::rk4_step`] on (the default)
    /// or off (plain RK4 with `sign()` evaluated at each stage, for comparison).
    pub fn set_event_location(&mut self, on: bool) {
        self.locate = on;
    }

    /// Number of states n.
    #[must_use]
    pub fn n(&self) -> usize {
        self.n
    }

    /// Number of outputs p.
    #[must_use]
    pub fn p(&self) -> usize {
        self.output_names.len()
    }

    /// Number of inputs m.
    #[must_use]
    pub fn m(&self) -> usize {
        self.m
    }

    /// Names of the states, in the model's order.
    #[must_use]
    pub fn state_names(&self) -> Vec<String> {
        self.state_names.clone()
    }

    /// Names of the outputs, in the model's order.
    #[must_use]
    pub fn output_names(&self) -> Vec<String> {
        self.output_names.clone()
    }
}
