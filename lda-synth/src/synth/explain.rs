//! Why an observer does not exist, in terms one can act on.
//!
//! An observer of a [`Spec`] is asked for three kinds of condition: decoupling from each fault
//! it must be blind to ($\Phi E_j = 0$, or an output not used), from each unknown input, and
//! admissibility of each nonlinear row of B. Where no observer exists, the smallest sets of
//! these conditions whose removal gives one are searched (one condition at a time, then
//! pairs), each with the order the observer would then have: "decoupling from `d2` is what
//! fails" names the colliding fault. A blocking row is further explained by the states it
//! needs: a state in the unobservable subspace of the linear part (F, C),
//! $e_s \notin \operatorname{rowspace}[C; CF; \dots; CF^{n-1}]$, can be computed by no observer
//! of any order, which is a sharper verdict than structure alone gives.

use crate::linalg::nullspace::rank_equilibrated;
use crate::model::{Evaluated, Model};
use crate::synth::{synthesize_spec, NoObserver, Spec, Tolerances, Why};
use faer::Mat;
use std::fmt::Write;

/// One condition asked of an observer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Condition {
    /// Decoupling from this fault (0-based).
    Blind(usize),
    /// Decoupling from this unknown input (0-based).
    UnknownInput(usize),
    /// Admissibility of this nonlinear row of B (0-based).
    Term(usize),
}

/// A set of conditions without which an observer exists.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Relaxation {
    /// The conditions dropped.
    pub drop: Vec<Condition>,
    /// The order of the observer that then exists.
    pub order: usize,
}

/// A row of B that blocked the observer, with the states it needs and cannot have.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Blocked {
    /// The row of B (0-based).
    pub row: usize,
    /// The states it needs that the observer could not compute (0-based).
    pub states: Vec<usize>,
    /// Those of them unobservable from the linear part: no observer of any order has them.
    pub unobservable: Vec<usize>,
}

/// Why an observer of a spec does not exist.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Explanation {
    /// The smallest sets of conditions whose removal gives an observer (empty when none up to
    /// [`Explanation::searched`] conditions does).
    pub relaxations: Vec<Relaxation>,
    /// The rows of B that blocked at some order.
    pub blocked: Vec<Blocked>,
    /// The largest number of conditions dropped together in the search.
    pub searched: usize,
    /// The faults it must see that never reach its outputs (their column lies in the
    /// unobservable subspace of (F, C)), with the outputs it may use.
    pub never_seen: Vec<usize>,
    /// The outputs the observer may use (0-based): those the sentences name.
    pub outputs: Vec<usize>,
}

/// At most this many conditions are tried in pairs (their pairs, each a synthesis).
const PAIRS_UP_TO: usize = 12;

/// The explanation of `failure`, the outcome of [`synthesize_spec`] for `spec`.
///
/// # Parameters
/// - `model`, `ev`: the model and its matrices at the point.
/// - `spec`: what was asked of the observer.
/// - `failure`: why it failed, order by order.
///
/// # Returns
/// The smallest sets of conditions without which an observer exists, and the blocking rows
/// with the states they need (and which of those are unobservable from (F, C)).
pub fn explain(
    model: &Model,
    ev: &Evaluated,
    spec: &Spec,
    failure: &NoObserver,
    tol: &Tolerances,
) -> Explanation {
    let conditions = conditions(model, spec);
    let mut relaxations = Vec::new();
    let mut searched = 0;
    for size in 1..=2 {
        if size == 2 && conditions.len() > PAIRS_UP_TO {
            break;
        }
        searched = size;
        for set in subsets_of_size(&conditions, size) {
            if let Ok(obs) = synthesize_spec(model, ev, &relaxed(spec, &set), tol) {
                relaxations.push(Relaxation {
                    drop: set,
                    order: obs.order,
                });
            }
        }
        if !relaxations.is_empty() {
            break;
        }
    }
    let outputs = spec.allowed_outputs(model);
    Explanation {
        relaxations,
        blocked: blocked(model, ev, spec, failure, tol),
        searched,
        never_seen: never_seen(model, ev, spec, &outputs, tol),
        outputs,
    }
}

/// Every condition of `spec`: its blind faults, the unknown inputs, the nonlinear rows of B.
fn conditions(model: &Model, spec: &Spec) -> Vec<Condition> {
    let blind = spec.blind.iter().map(|&j| Condition::Blind(j));
    let unknown = (0..model.unknown_inputs.len())
        .filter(|j| !spec.unknown_inputs_seen.contains(j))
        .map(Condition::UnknownInput);
    let terms = (0..model.n())
        .filter(|r| !model.b[*r].expr.is_zero() && !spec.without_terms.contains(r))
        .map(Condition::Term);
    blind.chain(unknown).chain(terms).collect()
}

/// `spec` without the conditions `drop`.
fn relaxed(spec: &Spec, drop: &[Condition]) -> Spec {
    let mut s = spec.clone();
    for c in drop {
        match *c {
            Condition::Blind(j) => s.blind.retain(|x| *x != j),
            Condition::UnknownInput(j) => s.unknown_inputs_seen.push(j),
            Condition::Term(r) => s.without_terms.push(r),
        }
    }
    s
}

fn subsets_of_size(items: &[Condition], size: usize) -> Vec<Vec<Condition>> {
    match size {
        1 => items.iter().map(|c| vec![*c]).collect(),
        _ => (0..items.len())
            .flat_map(|a| (a + 1..items.len()).map(move |b| vec![items[a], items[b]]))
            .collect(),
    }
}

/// The blocking rows named in `failure`, with the unobservable states among those they need.
fn blocked(
    model: &Model,
    ev: &Evaluated,
    spec: &Spec,
    failure: &NoObserver,
    tol: &Tolerances,
) -> Vec<Blocked> {
    let hidden = unobservable_states(ev, &spec.allowed_outputs(model), tol);
    let mut out: Vec<Blocked> = Vec::new();
    for why in failure.attempts.iter().flat_map(|a| &a.reasons) {
        let Why::Blocking { row, states } = why else {
            continue;
        };
        let states: Vec<usize> = states.iter().filter_map(|s| model.state_index(s)).collect();
        let entry = match out.iter_mut().find(|b| b.row == *row) {
            Some(b) => b,
            None => {
                out.push(Blocked {
                    row: *row,
                    states: Vec::new(),
                    unobservable: Vec::new(),
                });
                let last = out.len() - 1;
                &mut out[last]
            }
        };
        for s in states {
            if !entry.states.contains(&s) {
                entry.states.push(s);
                if hidden.contains(&s) {
                    entry.unobservable.push(s);
                }
            }
        }
    }
    out
}

/// The states in the unobservable subspace of (F, C) on `outputs`: those whose unit row is not
/// in the row space of the observability matrix $[C; CF; \dots; CF^{n-1}]$.
pub fn unobservable_states(ev: &Evaluated, outputs: &[usize], tol: &Tolerances) -> Vec<usize> {
    let n = ev.f.nrows();
    let blocks = observability_blocks(ev, outputs);
    let o: Vec<Vec<f64>> = blocks
        .iter()
        .flat_map(|b| (0..b.nrows()).map(move |i| (0..n).map(|j| b[(i, j)]).collect()))
        .collect();
    let with = |extra: Option<usize>| {
        let rows = o.len() + usize::from(extra.is_some());
        Mat::from_fn(rows, n, |i, j| match (o.get(i), extra) {
            (Some(r), _) => r[j],
            (None, Some(s)) => f64::from(u8::from(j == s)),
            (None, None) => 0.0,
        })
    };
    let base = rank_equilibrated(&with(None), tol.rank);
    (0..n)
        .filter(|&s| rank_equilibrated(&with(Some(s)), tol.rank) > base)
        .collect()
}

/// The blocks $C, CF, \dots, CF^{n-1}$ of the observability matrix on `outputs`.
fn observability_blocks(ev: &Evaluated, outputs: &[usize]) -> Vec<Mat<f64>> {
    let n = ev.f.nrows();
    let mut blocks = vec![Mat::from_fn(outputs.len(), n, |i, s| ev.c[(outputs[i], s)])];
    for _ in 1..n {
        let next = &blocks[blocks.len() - 1] * &ev.f;
        blocks.push(next);
    }
    blocks
}

/// The faults of `spec.sensitive` entering the dynamics that never reach `outputs`: their
/// column lies in the unobservable subspace, $C F^k E_j = 0$ for every k (each block relative
/// to $\lVert C F^k \rVert \lVert E_j \rVert$), so no observer of any order sees them.
fn never_seen(
    model: &Model,
    ev: &Evaluated,
    spec: &Spec,
    outputs: &[usize],
    tol: &Tolerances,
) -> Vec<usize> {
    let blocks = observability_blocks(ev, outputs);
    let dynamic = |j: &usize| model.faults.get(*j).is_some_and(|f| f.sensor.is_none());
    let hidden = |j: usize| {
        let e = Mat::from_fn(ev.e.nrows(), 1, |i, _| ev.e[(i, j)]);
        let scale = e.norm_l2();
        blocks
            .iter()
            .all(|b| (b * &e).norm_l2() <= tol.rank * b.norm_l2() * scale)
    };
    let faults = spec
        .sensitive
        .iter()
        .filter(|j| dynamic(j) && **j < ev.e.ncols());
    faults.copied().filter(|&j| hidden(j)).collect()
}

impl Condition {
    /// The condition in words.
    pub fn describe(&self, model: &Model) -> String {
        match *self {
            Condition::Blind(j) => format!("the decoupling from `{}`", model.faults[j].name),
            Condition::UnknownInput(j) => {
                format!(
                    "the decoupling from the unknown input `{}`",
                    model.unknown_inputs[j].name
                )
            }
            Condition::Term(r) => format!(
                "the nonlinear term of row {} of B ({})",
                r + 1,
                model.states[r].name
            ),
        }
    }
}

impl Explanation {
    /// The explanation in sentences (empty when there is nothing to add to the reasons).
    pub fn describe(&self, model: &Model) -> String {
        let mut out = String::new();
        let ys: Vec<&str> = self
            .outputs
            .iter()
            .map(|&j| model.outputs[j].as_str())
            .collect();
        for b in &self.blocked {
            let names = |v: &[usize]| {
                v.iter()
                    .map(|&s| format!("`{}`", model.states[s].name))
                    .collect::<Vec<_>>()
                    .join(", ")
            };
            let _ = write!(
                out,
                "row {} of B ({}) blocks: it needs {}",
                b.row + 1,
                model.states[b.row].name,
                names(&b.states)
            );
            if !b.unobservable.is_empty() {
                let _ = write!(
                    out,
                    ", and {} is unobservable from the linear part (F, C) with outputs [{}], so \
                     no observer of any order that sees this row can compute it",
                    names(&b.unobservable),
                    ys.join(", ")
                );
            }
            out.push_str(". ");
        }
        for &j in &self.never_seen {
            let _ = write!(
                out,
                "`{}` never reaches the outputs [{}]: its column lies in the unobservable \
                 subspace of (F, C), so no observer of any order sees it. ",
                model.faults[j].name,
                ys.join(", ")
            );
        }
        match self.relaxations.as_slice() {
            [] if !self.never_seen.is_empty() => {}
            [] => {
                let _ = write!(
                    out,
                    "no set of up to {} of its conditions (decouplings, nonlinear terms) is what \
                     fails: the outputs do not carry this fault apart from the others",
                    self.searched
                );
            }
            rs => {
                let what: Vec<String> = rs
                    .iter()
                    .map(|r| {
                        let conds: Vec<String> = r.drop.iter().map(|c| c.describe(model)).collect();
                        format!(
                            "without {}, an observer of order {} exists",
                            conds.join(" and "),
                            r.order
                        )
                    })
                    .collect();
                let _ = write!(out, "what fails: {}", what.join("; "));
            }
        }
        out.trim_end().to_string()
    }
}
