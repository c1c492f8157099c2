//! The independent parts of a model, each synthesised on its own.
//!
//! Six servos side by side are six problems, not one of 30 states: every matrix of the
//! synthesis (the Krylov blocks, the chain and decoupling equations, the 2^m choices of B rows
//! to annihilate) grows with the whole model, and its cost far faster than the number of
//! joints. So the states are split first into the parts that nothing couples, and each fault
//! is synthesised on its own part.
//!
//! **The graph.** The states are the vertices of an undirected graph with an edge i–j where
//! the model entry F(i, j) or F(j, i) is not the zero expression, where B row i depends on
//! state j, where one output (a row of C) touches both, where one fault or unknown-input column
//! touches both, or where a fault's regressor and excitation states and its column touch both.
//! The parts are the connected components, each with its outputs (the rows of C touching it),
//! its faults and its unknown inputs (their columns, and for a fault its law's states, touch
//! it). The graph is symbolic, so the parts do not depend on the point; an entry that only
//! vanishes at the point makes the parts coarser, never wrong. An output that measures no
//! state or a fault that touches none (a model file cannot have them, a model built in code
//! can) belongs to no part: the model is then one part, synthesised whole.
//!
//! **Why this is exact.** Order the states and outputs by part: F, C, E and W are block
//! diagonal, and B's rows of one part depend on its states alone. Take an observer of fault i
//! of part P, (N, M*, Φ), on the whole model. Its columns on P and its N and M* entries on P's
//! outputs satisfy eq. 8 on P alone (the blocks do not mix), see the fault as the whole one did
//! (ΦE_i involves P's columns only), are decoupled from P's other faults and unknown inputs,
//! and have each of P's terms of B annihilated, admissible or blocking as before (a state of P
//! computable from (x*, y) is computable from P's outputs, by the block structure of [Φ; C]),
//! with the same order k (or less, where the restriction leaves rows dependent). Conversely an
//! observer of P with zeros on the other states and outputs is an observer of the whole: eq. 8
//! holds block by block, and the other faults and unknown inputs, the other parts' terms of B,
//! all meet zero columns of Φ. So the least orders are the same, and the observer the
//! synthesis picks on P, embedded with zeros, is the one it picks on the whole: the other
//! parts only add null directions blind to fault i, which the direction of greatest
//! sensitivity to it does not take.
//!
//! **What differs.** Diagnostics that count the whole problem's solutions: `null_dim`,
//! `feasible_dim` and the reasons at orders below the least (where the whole model's other
//! parts have observers, the whole synthesis reports them blind; the part has none, a zero
//! solution). A fault without an observer is tried up to the order of its part's state count,
//! not the whole model's ([`NoObserver::attempts`] is that long): a higher order only repeats
//! the part's chain shifted, as it does on any model past its state count.

use crate::model::parts::{parts, Part};
use crate::model::{Evaluated, Model};
use crate::symbolic::budget::Meter;
use crate::symbolic::ratfun::RatFun;
use crate::symbolic::Atoms;
use crate::synth::closed::{
    closed_form_within, generic_point, ClosedForm, ClosedFormError, ClosedForms,
};
use crate::synth::correction::{self, Correction, CorrectionError};
use crate::synth::SymSystem;
use crate::synth::{
    synthesize_whole, Attempt, NoObserver, Observer, Reconstruction, Spec, Term, TermStatus,
    Tolerances, Why,
};
use crate::Budget;
use faer::Mat;

/// The parts of `model`, or `None` where it is one part: then the synthesis of the whole
/// is the synthesis of its part, and the whole's own code runs.
fn split(model: &Model) -> Option<Vec<Part>> {
    let parts = parts(model);
    (parts.len() > 1).then_some(parts)
}

/// The parts of a model with the model on each and the states each row of B depends on,
/// found once for every stage that works on the parts (the numeric observers, the closed
/// forms, the corrections): no parts where the model is one part.
#[derive(Debug, Clone, Default)]
pub struct Split {
    parts: Vec<Part>,
    /// The model on each part ([`Model::restricted`]).
    subs: Vec<Model>,
    /// [`term_deps`] of the whole model (empty where it is one part).
    deps: Vec<Vec<usize>>,
}

impl Split {
    /// The parts of `model` and the model on each.
    pub fn of(model: &Model) -> Split {
        let Some(parts) = split(model) else {
            return Split::default();
        };
        Split {
            subs: parts.iter().map(|p| model.restricted(p)).collect(),
            deps: term_deps(model),
            parts,
        }
    }
}

/// The model and its evaluation on `part`, for one fault's synthesis.
fn one_part(model: &Model, ev: &Evaluated, part: &Part) -> (Model, Evaluated) {
    let sub = model.restricted(part);
    let sub_ev = ev.restricted(part, &sub);
    (sub, sub_ev)
}

/// The index of fault `fault`'s part with the fault's index in it.
fn part_of(parts: &[Part], fault: usize) -> Option<(usize, usize)> {
    parts.iter().enumerate().find_map(|(k, p)| {
        let local = p.faults.iter().position(|&f| f == fault)?;
        Some((k, local))
    })
}

/// The observer of every fault of `model`, each synthesised on its part (see the module
/// documentation): what [`crate::synth::synthesize_all`] computes.
pub fn synthesize_all(
    model: &Model,
    ev: &Evaluated,
    tol: &Tolerances,
) -> Vec<Result<Observer, NoObserver>> {
    synthesize_all_on(model, &Split::of(model), ev, tol)
}

/// As [`synthesize_all`], on the parts `split` of `model` ([`Split::of`]).
pub(crate) fn synthesize_all_on(
    model: &Model,
    split: &Split,
    ev: &Evaluated,
    tol: &Tolerances,
) -> Vec<Result<Observer, NoObserver>> {
    let whole = |i| synthesize_whole(model, ev, i, tol);
    if split.parts.is_empty() {
        return (0..model.faults.len()).map(whole).collect();
    }
    let mut out: Vec<Option<Result<Observer, NoObserver>>> = vec![None; model.faults.len()];
    for (k, part) in split.parts.iter().enumerate() {
        if part.faults.is_empty() {
            continue;
        }
        let sub = &split.subs[k];
        let sub_ev = ev.restricted(part, sub);
        for (local, &fault) in part.faults.iter().enumerate() {
            let found = synthesize_whole(sub, &sub_ev, local, tol);
            out[fault] = Some(embed_result(model, part, fault, found, &split.deps));
        }
    }
    // Every fault is in a part where the model splits; the whole otherwise.
    let out = out.into_iter().enumerate();
    out.map(|(i, o)| o.unwrap_or_else(|| whole(i))).collect()
}

/// The observer of fault `fault` synthesised on its part: what [`crate::synth::synthesize`]
/// computes.
pub fn synthesize(
    model: &Model,
    ev: &Evaluated,
    fault: usize,
    tol: &Tolerances,
) -> Result<Observer, NoObserver> {
    let parts = split(model).unwrap_or_default();
    let Some((k, local)) = part_of(&parts, fault) else {
        return synthesize_whole(model, ev, fault, tol);
    };
    let part = &parts[k];
    let (sub, sub_ev) = one_part(model, ev, part);
    let found = synthesize_whole(&sub, &sub_ev, local, tol);
    embed_result(model, part, fault, found, &term_deps(model))
}

/// The observer that does what `spec` asks, synthesised on the one part holding every fault
/// it must see (see the module documentation: the other parts' faults and unknown inputs meet
/// zero columns of Φ, so blindness to them is free); on the whole model where those faults
/// span parts, where it must see none, or where the model is one part (there it is
/// [`crate::synth::search::synthesize_spec`]).
pub fn synthesize_spec(
    model: &Model,
    ev: &Evaluated,
    spec: &Spec,
    tol: &Tolerances,
) -> Result<Observer, NoObserver> {
    let parts = split(model).unwrap_or_default();
    let Some((part, local)) = spec_on_part(&parts, spec) else {
        return crate::synth::search::synthesize_spec(model, ev, spec, tol);
    };
    let (sub, sub_ev) = one_part(model, ev, part);
    let found = crate::synth::search::synthesize_spec(&sub, &sub_ev, &local, tol);
    found
        .map(|o| embed_observer(model, part, spec, o, &term_deps(model)))
        .map_err(|e| embed_no_observer(part, spec.primary(), e))
}

/// The part holding every fault `spec` must see (and the fault it identifies), with the spec
/// in the part's numbering; `None` where there is no such single part.
fn spec_on_part<'p>(parts: &'p [Part], spec: &Spec) -> Option<(&'p Part, Spec)> {
    let first = *spec.sensitive.first()?;
    let (k, _) = part_of(parts, first)?;
    let part = &parts[k];
    let local = |all: &[usize], within: &[usize]| -> Option<Vec<usize>> {
        all.iter().map(|i| within.binary_search(i).ok()).collect()
    };
    let keep = |all: &[usize], within: &[usize]| -> Vec<usize> {
        all.iter()
            .filter_map(|i| within.binary_search(i).ok())
            .collect()
    };
    let identifies = match spec.identifies {
        Some(f) => Some(part.faults.binary_search(&f).ok()?),
        None => None,
    };
    let local = Spec {
        sensitive: local(&spec.sensitive, &part.faults)?,
        blind: keep(&spec.blind, &part.faults),
        outputs: spec.outputs.as_ref().map(|o| keep(o, &part.outputs)),
        unknown_inputs_seen: keep(&spec.unknown_inputs_seen, &part.unknown_inputs),
        without_terms: keep(&spec.without_terms, &part.states),
        identifies,
    };
    Some((part, local))
}

/// A part's result in the whole model's indices.
fn embed_result(
    model: &Model,
    part: &Part,
    fault: usize,
    found: Result<Observer, NoObserver>,
    deps: &[Vec<usize>],
) -> Result<Observer, NoObserver> {
    let spec = Spec::identification(model, fault);
    found
        .map(|o| embed_observer(model, part, &spec, o, deps))
        .map_err(|e| embed_no_observer(part, fault, e))
}

/// A part's reasons in the whole model's indices (its attempts up to the part's order).
fn embed_no_observer(part: &Part, fault: usize, e: NoObserver) -> NoObserver {
    let attempts = e.attempts.into_iter().map(|a| Attempt {
        order: a.order,
        reasons: a.reasons.into_iter().map(|w| embed_why(part, w)).collect(),
    });
    NoObserver {
        fault,
        attempts: attempts.collect(),
    }
}

/// The reason with its rows of B in the whole model's numbering.
fn embed_why(part: &Part, why: Why) -> Why {
    let rows = |rows: Vec<usize>| rows.into_iter().map(|r| part.states[r]).collect();
    match why {
        Why::NothingLeft(r) => Why::NothingLeft(rows(r)),
        Why::BlindAfter(r) => Why::BlindAfter(rows(r)),
        Why::Blocking { row, states } => Why::Blocking {
            row: part.states[row],
            states,
        },
        Why::ZeroSolution
        | Why::BlindTo(_)
        | Why::SensorUnused(_)
        | Why::BiasUnseen(_)
        | Why::OnlyShifted
        | Why::Blind
        | Why::Residual(_)
        | Why::MultipleOf(_) => why,
    }
}

/// `m` (r × local) with its columns placed at `at` of `width` columns, zeros elsewhere.
fn widen(m: &Mat<f64>, at: &[usize], width: usize) -> Mat<f64> {
    let mut out = Mat::zeros(m.nrows(), width);
    for (j, &w) in at.iter().enumerate() {
        for i in 0..m.nrows() {
            out[(i, w)] = m[(i, j)];
        }
    }
    out
}

/// `v` (one entry per item of `at`) placed at `at` of `width` entries, zeros elsewhere.
fn widen_vec<T: Clone>(v: &[T], at: &[usize], width: usize, zero: T) -> Vec<T> {
    let mut out = vec![zero; width];
    for (x, &w) in v.iter().zip(at) {
        out[w] = x.clone();
    }
    out
}

/// The states each row of B depends on (empty for a zero row), for [`embed_observer`]: read
/// once per model, not once per fault.
fn term_deps(model: &Model) -> Vec<Vec<usize>> {
    let deps = |e: &crate::model::Entry| match e.expr.is_zero() {
        true => Vec::new(),
        false => model.state_deps(&e.expr).into_iter().collect(),
    };
    model.b.iter().map(deps).collect()
}

/// A part's observer in the whole model's indices: Φ, N and M* with zeros on the other
/// states and outputs, and every other part's term of B annihilated (`deps`: [`term_deps`]).
fn embed_observer(
    model: &Model,
    part: &Part,
    spec: &Spec,
    o: Observer,
    deps: &[Vec<usize>],
) -> Observer {
    let (n, p) = (model.n(), model.p());
    let fault = spec.primary();
    let states = |v: &[usize]| -> Vec<usize> { v.iter().map(|&s| part.states[s]).collect() };
    let nonlinear = (0..n)
        .filter(|&r| !model.b[r].expr.is_zero())
        .map(|r| {
            let own = part
                .local_state(r)
                .and_then(|l| o.nonlinear.iter().find(|t| t.row == l));
            match own {
                Some(t) => Term {
                    row: r,
                    status: t.status,
                    depends_on: states(&t.depends_on),
                    missing: states(&t.missing),
                },
                None => Term {
                    row: r,
                    status: TermStatus::Annihilated,
                    depends_on: deps[r].clone(),
                    missing: Vec::new(),
                },
            }
        })
        .collect();
    let reconstruction = o
        .reconstruction
        .iter()
        .map(|r| Reconstruction {
            state: part.states[r.state],
            xstar: r.xstar.clone(),
            y: widen_vec(&r.y, &part.outputs, p, 0.0),
        })
        .collect();
    Observer {
        fault,
        n: widen_vec(&o.n, &part.outputs, p, 0.0),
        phi: widen(&o.phi, &part.states, n),
        mstar: widen(&o.mstar, &part.outputs, p),
        nonlinear,
        reconstruction,
        annihilated_by_choice: states(&o.annihilated_by_choice),
        sees: o.sees.iter().map(|&j| part.faults[j]).collect(),
        blind: spec.blind.clone(),
        outputs: spec.allowed_outputs(model),
        ..o
    }
}

impl ClosedForms {
    /// The closed form of every fault's observer within the default [`Budget`] each; `None`
    /// if an entry of the model divides by zero.
    pub fn of(model: &Model, tol: &Tolerances) -> Option<ClosedForms> {
        ClosedForms::within(model, tol, &Budget::default())
    }

    /// As [`ClosedForms::of`], each fault's exact work within `budget`.
    pub fn within(model: &Model, tol: &Tolerances, budget: &Budget) -> Option<ClosedForms> {
        ClosedForms::within_on(model, &Split::of(model), tol, budget)
    }

    /// As [`ClosedForms::within`], on the parts `split` of `model` ([`Split::of`]).
    pub(crate) fn within_on(
        model: &Model,
        split: &Split,
        tol: &Tolerances,
        budget: &Budget,
    ) -> Option<ClosedForms> {
        let mut sys = SymSystem::of(model)?;
        let forms = closed_forms_within_on(model, split, &mut sys, tol, budget);
        Some(ClosedForms { sys, forms })
    }
}

/// The closed form of every fault's observer, each within the default [`Budget`]; `sys` gains
/// the opaque atoms of B.
pub fn closed_forms(
    model: &Model,
    sys: &mut SymSystem,
    tol: &Tolerances,
) -> Vec<Result<ClosedForm, ClosedFormError>> {
    closed_forms_within(model, sys, tol, &Budget::default())
}

/// As [`closed_forms`], each fault's exact work within `budget`.
pub fn closed_forms_within(
    model: &Model,
    sys: &mut SymSystem,
    tol: &Tolerances,
    budget: &Budget,
) -> Vec<Result<ClosedForm, ClosedFormError>> {
    closed_forms_within_on(model, &Split::of(model), sys, tol, budget)
}

/// As [`closed_forms_within`], on the parts `split` of `model` ([`Split::of`]).
fn closed_forms_within_on(
    model: &Model,
    split: &Split,
    sys: &mut SymSystem,
    tol: &Tolerances,
    budget: &Budget,
) -> Vec<Result<ClosedForm, ClosedFormError>> {
    let point = generic_point(model);
    let ev = match model
        .evaluate(&point)
        .or_else(|_| model.evaluate(&model.default_point()))
    {
        Ok(ev) => ev,
        Err(e) => {
            return model
                .faults
                .iter()
                .map(|_| Err(ClosedFormError::Evaluation(e.to_string())))
                .collect()
        }
    };
    // Each fault on its independent part of the model: the exact work of its own equations.
    closed_forms_at(model, split, sys, &ev, tol, budget)
}

/// The closed form of every fault's observer, each derived on its part at the evaluated
/// (generic) point `ev`, each within `budget`: what
/// [`closed_forms_within`] computes. The exact work of a part is
/// that of its own equations, so a closed form costs what it costs in a model of its part
/// alone. `sys` gains the atoms the parts intern, in the order of the faults as the whole's
/// derivation would intern them.
fn closed_forms_at(
    model: &Model,
    split: &Split,
    sys: &mut SymSystem,
    ev: &Evaluated,
    tol: &Tolerances,
    budget: &Budget,
) -> Vec<Result<ClosedForm, ClosedFormError>> {
    let parts = &split.parts;
    let mut pieces: Vec<(Evaluated, SymSystem)> = (0..parts.len())
        .map(|k| {
            let sub_ev = ev.restricted(&parts[k], &split.subs[k]);
            (sub_ev, restricted_sys(sys, &parts[k]))
        })
        .collect();
    (0..model.faults.len())
        .map(|fault| {
            let Some((k, local)) = part_of(parts, fault) else {
                return closed_form_of(model, sys, synthesize_whole(model, ev, fault, tol), budget);
            };
            let (part, sub, (sub_ev, sub_sys)) = (&parts[k], &split.subs[k], &mut pieces[k]);
            let found = synthesize_whole(sub, sub_ev, local, tol);
            let form = with_atoms(sys, sub_sys, |s| closed_form_of(sub, s, found, budget));
            form.map(|cf| embed_form(model, part, fault, cf))
                .map_err(|e| match e {
                    ClosedFormError::NoObserver(no) => {
                        ClosedFormError::NoObserver(embed_no_observer(part, fault, no))
                    }
                    other => other,
                })
        })
        .collect()
}

/// The closed form of the observer found, within `budget`.
fn closed_form_of(
    model: &Model,
    sys: &mut SymSystem,
    found: Result<Observer, NoObserver>,
    budget: &Budget,
) -> Result<ClosedForm, ClosedFormError> {
    match found {
        Ok(obs) => closed_form_within(model, sys, &obs, &mut budget.meter()),
        Err(e) => Err(ClosedFormError::NoObserver(e)),
    }
}

/// The Φ̇x correction of every closed form, each derived on its fault's part with the meter
/// `meter(cf)`: what [`crate::synth::correction::correction_within`] computes fault by fault, with
/// the row space of [Φ; C] solved on the part's states and outputs (an exact elimination
/// whose cost grows with them). `sys` gains the rate atoms, in the order of the faults.
pub(crate) fn corrections(
    model: &Model,
    split: &Split,
    sys: &mut SymSystem,
    forms: &[Result<ClosedForm, ClosedFormError>],
    meter: &dyn Fn(&ClosedForm) -> Meter,
) -> Vec<Result<Correction, CorrectionError>> {
    let parts = &split.parts;
    let mut systems: Vec<SymSystem> = parts.iter().map(|p| restricted_sys(sys, p)).collect();
    let (n, p) = (model.n(), model.p());
    let mut one = |fault: usize, cf: &ClosedForm| {
        let Some((k, local)) = part_of(parts, fault) else {
            return correction::correction_within(model, sys, cf, &mut meter(cf));
        };
        let part = &parts[k];
        let cf_part = local_form(part, local, cf);
        // The whole model names the symbols (and keeps the rates' names fresh among all).
        let found = with_atoms(sys, &mut systems[k], |s| {
            correction::correction_within(model, s, &cf_part, &mut meter(cf))
        });
        found.map(|c| Correction {
            phi_dot: widen_rows(c.phi_dot, &part.states, n),
            py: widen_rows(c.py, &part.outputs, p),
            ..c
        })
    };
    let each = forms.iter().enumerate().map(|(fault, form)| match form {
        Ok(cf) => one(fault, cf),
        Err(e) => Err(CorrectionError::Closed(e.clone())),
    });
    each.collect()
}

/// `job` on the part's system `sub` holding the whole system's atoms: a part interns into
/// the one table, so atoms keep one numbering across the parts.
fn with_atoms<T>(
    sys: &mut SymSystem,
    sub: &mut SymSystem,
    job: impl FnOnce(&mut SymSystem) -> T,
) -> T {
    sub.atoms = std::mem::take(&mut sys.atoms);
    let out = job(sub);
    sys.atoms = std::mem::take(&mut sub.atoms);
    out
}

/// The symbolic system on `part`, without atoms (they stay the whole system's).
fn restricted_sys(sys: &SymSystem, part: &Part) -> SymSystem {
    let st = &part.states;
    let rows = |col: &[RatFun]| -> Vec<RatFun> { st.iter().map(|&s| col[s].clone()).collect() };
    SymSystem {
        atoms: Atoms::default(),
        f: st.iter().map(|&i| rows(&sys.f[i])).collect(),
        g: st.iter().map(|&i| sys.g[i].clone()).collect(),
        c: part.outputs.iter().map(|&o| rows(&sys.c[o])).collect(),
        e: part.faults.iter().map(|&f| rows(&sys.e[f])).collect(),
        w: part
            .unknown_inputs
            .iter()
            .map(|&w| rows(&sys.w[w]))
            .collect(),
    }
}

/// A part's closed form in the whole model's indices, zeros on the other states and outputs.
fn embed_form(model: &Model, part: &Part, fault: usize, cf: ClosedForm) -> ClosedForm {
    let (n, p) = (model.n(), model.p());
    ClosedForm {
        fault,
        n: widen_owned(cf.n, &part.outputs, p),
        phi: widen_rows(cf.phi, &part.states, n),
        mstar: widen_rows(cf.mstar, &part.outputs, p),
        reconstruction: cf
            .reconstruction
            .into_iter()
            .map(|(s, e)| (part.states[s], e))
            .collect(),
        ..cf
    }
}

/// A closed form of the whole model on its fault's part: Φ, N, M* and the reconstructed
/// states in the part's numbering (the inverse of [`embed_form`]).
fn local_form(part: &Part, local: usize, cf: &ClosedForm) -> ClosedForm {
    let pick = |row: &[RatFun], at: &[usize]| -> Vec<RatFun> {
        at.iter().map(|&i| row[i].clone()).collect()
    };
    ClosedForm {
        fault: local,
        n: pick(&cf.n, &part.outputs),
        phi: cf.phi.iter().map(|r| pick(r, &part.states)).collect(),
        mstar: cf.mstar.iter().map(|r| pick(r, &part.outputs)).collect(),
        reconstruction: cf
            .reconstruction
            .iter()
            .filter_map(|(s, e)| Some((part.local_state(*s)?, e.clone())))
            .collect(),
        // The rest field by field: the whole's Φ, N and M* are wide, and not needed.
        order: cf.order,
        fstar: cf.fstar.clone(),
        gstar: cf.gstar.clone(),
        bstar_x: cf.bstar_x.clone(),
        bstar: cf.bstar.clone(),
        work: cf.work,
    }
}

/// Rows of a part's matrix with their entries placed at `at` of `width`, zeros elsewhere.
fn widen_rows(rows: Vec<Vec<RatFun>>, at: &[usize], width: usize) -> Vec<Vec<RatFun>> {
    rows.into_iter()
        .map(|r| widen_owned(r, at, width))
        .collect()
}

/// `v` (one entry per item of `at`) moved to `at` of `width` entries, zeros elsewhere: a
/// part's exact entries are moved, not copied.
fn widen_owned(v: Vec<RatFun>, at: &[usize], width: usize) -> Vec<RatFun> {
    let mut out: Vec<RatFun> = std::iter::repeat_with(RatFun::zero).take(width).collect();
    for (x, &w) in v.into_iter().zip(at) {
        out[w] = x;
    }
    out
}
