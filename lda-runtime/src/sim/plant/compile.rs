//! The expression compiler of the right-hand side: every model entry with the parameters
//! substituted as numbers (so that parameter-only parts fold to constants), each distinct
//! `sign(a)` replaced by a slot of its own (its argument computed first, as an item of the
//! stage), and the maximal subexpressions that depend on t only moved to the time phase
//! (each distinct one once). The result is the slot table and the nonzero entries of F, G,
//! B and E with the regressors, from which [`super::code`] builds one graph.

use super::error::PlantError;
use crate::eval::{compile, Program, Slots, UnknownName};
use lda_synth::lang::expr::{Expr, Func};
use lda_synth::model::Entry;
use lda_synth::Model;

/// A matrix coefficient: a number, a slot (a time-only entry), or an expression.
#[derive(Debug, Clone)]
pub(super) enum Coef {
    Num(f64),
    Slot(usize),
    Prog(Program),
}

/// A nonzero entry `(row, column, coefficient)`.
pub(super) type Term = (usize, usize, Coef);

/// One step of the per-stage evaluation sequence.
#[derive(Debug, Clone)]
pub(super) enum Item {
    /// A named expression into its slot.
    Expr { slot: usize, prog: Program },
    /// `sign(arg)` number `k`: the argument into slot `arg`, the sign (or its frozen
    /// value) into slot `sign`.
    Sign {
        k: usize,
        arg: usize,
        sign: usize,
        prog: Program,
    },
}

/// A fault's column of E and its regressor.
#[derive(Debug, Clone)]
pub(super) struct FaultTerm {
    pub(super) column: Vec<(usize, Coef)>,
    pub(super) regressor: Program,
}

/// Where the slots of the signals, states and inputs start.
#[derive(Debug, Clone, Copy)]
pub(super) struct Layout {
    pub(super) sig_start: usize,
    pub(super) state_start: usize,
    pub(super) input_start: usize,
}

/// The compiled right-hand side: nonzero entries of F, G, B and the fault terms.
#[derive(Debug, Clone)]
pub(super) struct Rhs {
    pub(super) f: Vec<Term>,
    pub(super) g: Vec<Term>,
    pub(super) b: Vec<(usize, Coef)>,
    pub(super) faults: Vec<FaultTerm>,
}

/// What an expression depends on; the order is that of `max`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Dep {
    /// Numbers only.
    Const,
    /// t (signals, time-only named expressions and subexpressions) and numbers.
    Time,
    /// The states, inputs or a `sign()` of a switching argument.
    Stage,
}

/// Compiles model entries: parameters substituted as numbers (so parameter-only parts
/// fold), `sign()` calls replaced by slots with their items appended, and maximal
/// subexpressions that depend on t only moved to the time phase (each distinct one once).
pub(super) struct Builder {
    pub(super) slots: Slots,
    /// Whether each slot depends on t only.
    pub(super) time: Vec<bool>,
    pub(super) items: Vec<Item>,
    pub(super) time_items: Vec<(usize, Program)>,
    pub(super) signs: Vec<Expr>,
    pub(super) hoisted: Vec<Expr>,
    pub(super) params: Vec<(String, f64)>,
}

impl Builder {
    /// A builder over `base` (`[t, parameters]`, all time-only), with the slots of the
    /// signals, states, inputs and named expressions added.
    pub(super) fn new(model: &Model, base: Slots) -> (Builder, Layout) {
        let params = model.parameters.iter();
        let mut b = Builder {
            time: vec![true; base.len()],
            slots: base,
            items: Vec::new(),
            time_items: Vec::new(),
            signs: Vec::new(),
            hoisted: Vec::new(),
            params: params.map(|q| (q.name.clone(), q.value)).collect(),
        };
        let sig_start = b.slots.len();
        model.signals.iter().for_each(|q| _ = b.add(&q.name, true));
        let state_start = b.slots.len();
        model.states.iter().for_each(|v| _ = b.add(&v.name, false));
        let input_start = b.slots.len();
        model.inputs.iter().for_each(|v| _ = b.add(&v.name, false));
        let exprs = model.expressions.iter();
        exprs.for_each(|e| _ = b.add(&e.name, false));
        let layout = Layout {
            sig_start,
            state_start,
            input_start,
        };
        (b, layout)
    }

    /// Compiles the named expressions, F, G, B, the fault columns and regressors.
    pub(super) fn rhs(&mut self, model: &Model) -> Result<Rhs, PlantError> {
        for ne in &model.expressions {
            self.named(&ne.name, &ne.entry)?;
        }
        let f = self.matrix(&model.f)?;
        let g = self.matrix(&model.g)?;
        let b = self.column(&model.b)?;
        let mut faults = Vec::new();
        for fault in &model.faults {
            let column = self.column(&fault.column)?;
            let regressor = self.program(&fault.regressor)?;
            faults.push(FaultTerm { column, regressor });
        }
        Ok(Rhs { f, g, b, faults })
    }

    /// Adds a slot, depending on t only if `time`.
    fn add(&mut self, name: &str, time: bool) -> usize {
        let s = self.slots.add(name);
        self.time.resize(self.slots.len(), false);
        self.time[s] = time;
        s
    }

    /// `e` with each `sign(a)` replaced by the name of its slot (inner ones first).
    fn extract_signs(&mut self, e: &Expr) -> Result<Expr, UnknownName> {
        Ok(match e {
            Expr::Num(_) | Expr::Name(_) => e.clone(),
            Expr::Neg(a) => Expr::Neg(Box::new(self.extract_signs(a)?)),
            Expr::Bin(op, a, b) => Expr::Bin(
                *op,
                Box::new(self.extract_signs(a)?),
                Box::new(self.extract_signs(b)?),
            ),
            Expr::Call(f, args) => {
                let args = args
                    .iter()
                    .map(|a| self.extract_signs(a))
                    .collect::<Result<Vec<_>, _>>()?;
                match (f, args.as_slice()) {
                    (Func::Sign, [a]) => Expr::Name(self.sign_slot(a)?),
                    _ => Expr::Call(*f, args),
                }
            }
        })
    }

    /// The slot name of `sign(a)`, adding its item if `a` is new.
    fn sign_slot(&mut self, a: &Expr) -> Result<String, UnknownName> {
        let k = match self.signs.iter().position(|s| s == a) {
            Some(k) => k,
            None => {
                let prog = self.hoist_all(a)?;
                let k = self.signs.len();
                let arg = self.add(&format!("#arg{k}"), false);
                let sign = self.add(&format!("#sign{k}"), false);
                self.items.push(Item::Sign { k, arg, sign, prog });
                self.signs.push(a.clone());
                k
            }
        };
        Ok(format!("#sign{k}"))
    }

    /// `e` with the maximal time-only subtrees of its stage-dependent nodes replaced by
    /// time slots, and what `e` depends on.
    fn hoist(&mut self, e: &Expr) -> Result<(Expr, Dep), UnknownName> {
        Ok(match e {
            Expr::Num(_) => (e.clone(), Dep::Const),
            Expr::Name(n) => {
                let time = self.slots.get(n).is_some_and(|s| self.time[s]);
                (e.clone(), if time { Dep::Time } else { Dep::Stage })
            }
            Expr::Neg(a) => {
                let (a, d) = self.hoist(a)?;
                (Expr::Neg(Box::new(a)), d)
            }
            Expr::Bin(op, a, b) => {
                let (parts, d) = self.hoist_args([&**a, &**b])?;
                match <[Expr; 2]>::try_from(parts) {
                    Ok([a, b]) => (Expr::Bin(*op, Box::new(a), Box::new(b)), d),
                    Err(_) => (e.clone(), Dep::Stage),
                }
            }
            Expr::Call(f, args) => {
                let (args, d) = self.hoist_args(args)?;
                (Expr::Call(*f, args), d)
            }
        })
    }

    /// The operands of a node, hoisted where the node depends on the stage.
    fn hoist_args<'e>(
        &mut self,
        args: impl IntoIterator<Item = &'e Expr>,
    ) -> Result<(Vec<Expr>, Dep), UnknownName> {
        let parts = args
            .into_iter()
            .map(|a| self.hoist(a))
            .collect::<Result<Vec<_>, _>>()?;
        let d = parts.iter().map(|p| p.1).max().unwrap_or(Dep::Const);
        if d < Dep::Stage {
            return Ok((parts.into_iter().map(|p| p.0).collect(), d));
        }
        let out = parts
            .into_iter()
            .map(|(a, da)| self.time_slot(a, da))
            .collect::<Result<Vec<_>, _>>()?;
        Ok((out, d))
    }

    /// `e` itself, or, for a time-only expression that is not a leaf, the name of a time
    /// slot computing it (one per distinct expression).
    fn time_slot(&mut self, e: Expr, d: Dep) -> Result<Expr, UnknownName> {
        if d != Dep::Time || matches!(e, Expr::Name(_) | Expr::Num(_)) {
            return Ok(e);
        }
        let k = match self.hoisted.iter().position(|h| *h == e) {
            Some(k) => k,
            None => {
                let prog = compile(&e, &self.slots)?;
                let k = self.hoisted.len();
                let slot = self.add(&format!("#time{k}"), true);
                self.time_items.push((slot, prog));
                self.hoisted.push(e);
                k
            }
        };
        Ok(Expr::Name(format!("#time{k}")))
    }

    /// Hoists `e` including its root and compiles it.
    fn hoist_all(&mut self, e: &Expr) -> Result<Program, UnknownName> {
        let (e, d) = self.hoist(e)?;
        let e = self.time_slot(e, d)?;
        compile(&e, &self.slots)
    }

    /// Parameters substituted, signs extracted.
    fn prepare(&mut self, e: &Entry) -> Result<Expr, PlantError> {
        let params = &self.params;
        let value = |n: &str| params.iter().find(|p| p.0 == n).map(|p| Expr::Num(p.1));
        let e2 = e.expr.substitute(&value);
        self.extract_signs(&e2)
            .map_err(|source| model_error(e, source))
    }

    /// A named expression: into the time phase if it depends on t only, else a stage item.
    fn named(&mut self, name: &str, e: &Entry) -> Result<(), PlantError> {
        let err = |source| model_error(e, source);
        let prepared = self.prepare(e)?;
        let (hoisted, d) = self.hoist(&prepared).map_err(err)?;
        let prog = compile(&hoisted, &self.slots).map_err(err)?;
        let slot = self.add(name, d < Dep::Stage);
        if d < Dep::Stage {
            self.time_items.push((slot, prog));
        } else {
            self.items.push(Item::Expr { slot, prog });
        }
        Ok(())
    }

    /// Compiles an entry; `None` for zero.
    fn entry(&mut self, e: &Entry) -> Result<Option<Coef>, PlantError> {
        let prepared = self.prepare(e)?;
        let prog = self.hoist_all(&prepared).map_err(|s| model_error(e, s))?;
        Ok(match (prog.is_constant(), prog.is_slot()) {
            (Some(0.0), _) => None,
            (Some(v), _) => Some(Coef::Num(v)),
            (None, Some(s)) => Some(Coef::Slot(s)),
            (None, None) => Some(Coef::Prog(prog)),
        })
    }

    /// A fault's regressor (never skipped).
    fn program(&mut self, e: &Entry) -> Result<Program, PlantError> {
        let prepared = self.prepare(e)?;
        self.hoist_all(&prepared).map_err(|s| model_error(e, s))
    }

    /// Nonzero entries of a matrix given by rows.
    fn matrix(&mut self, rows: &[Vec<Entry>]) -> Result<Vec<Term>, PlantError> {
        let mut out = Vec::new();
        for (i, row) in rows.iter().enumerate() {
            for (j, e) in row.iter().enumerate() {
                if let Some(c) = self.entry(e)? {
                    out.push((i, j, c));
                }
            }
        }
        Ok(out)
    }

    /// Nonzero entries of a column.
    fn column(&mut self, col: &[Entry]) -> Result<Vec<(usize, Coef)>, PlantError> {
        let mut out = Vec::new();
        for (i, e) in col.iter().enumerate() {
            if let Some(c) = self.entry(e)? {
                out.push((i, c));
            }
        }
        Ok(out)
    }
}

/// A model entry that did not compile.
fn model_error(e: &Entry, source: UnknownName) -> PlantError {
    PlantError::Model {
        path: e.path.clone(),
        source,
    }
}
