//! The independent parts of a model: the connected components of its coupling graph, and
//! the model on one part.
//!
//! The states are the vertices of an undirected graph with an edge i–j where the entry
//! F(i, j) or F(j, i) is not the zero expression, where B row i depends on state j, where one
//! output (a row of C) touches both, where one fault or unknown-input column touches both, or
//! where a fault's regressor and excitation states and its column touch both. Each connected
//! component is a [`Part`]; the synthesis takes each fault on its part alone
//! ([`crate::synth::decompose`]).

use super::{Disturbance, Entry, Evaluated, Fault, Model, Symbol};
use faer::Mat;
use std::collections::HashMap;

/// One connected component of the coupling graph: indices into the whole model, ascending.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Part {
    /// Its states.
    pub states: Vec<usize>,
    /// Its outputs: the rows of C touching its states.
    pub outputs: Vec<usize>,
    /// Its faults.
    pub faults: Vec<usize>,
    /// Its unknown inputs (an unknown input with a zero column is in none).
    pub unknown_inputs: Vec<usize>,
}

impl Part {
    /// The index within the part of the model's state `s`, if the part has it.
    pub fn local_state(&self, s: usize) -> Option<usize> {
        self.states.binary_search(&s).ok()
    }
}

/// Disjoint sets of states, merged by the edges of the coupling graph.
struct Components {
    parent: Vec<usize>,
}

impl Components {
    fn new(n: usize) -> Self {
        Components {
            parent: (0..n).collect(),
        }
    }

    fn root(&mut self, mut i: usize) -> usize {
        while self.parent[i] != i {
            self.parent[i] = self.parent[self.parent[i]];
            i = self.parent[i];
        }
        i
    }

    /// Merge every state of `states` into one set.
    fn join(&mut self, states: impl IntoIterator<Item = usize>) {
        let mut states = states.into_iter();
        let Some(first) = states.next() else { return };
        let a = self.root(first);
        for s in states {
            let b = self.root(s);
            self.parent[b] = a;
        }
    }
}

/// The rows of a column that are not the zero expression.
fn touched(column: &[Entry]) -> Vec<usize> {
    (0..column.len())
        .filter(|&i| !column[i].expr.is_identically_zero(&|_| false))
        .collect()
}

/// The states each output and each fault touches (the fault's column and law states).
fn reach(model: &Model) -> (Vec<Vec<usize>>, Vec<Vec<usize>>) {
    let outputs: Vec<Vec<usize>> = (0..model.p())
        .map(|o| (0..model.n()).filter(|&s| model.c[(o, s)] != 0.0).collect())
        .collect();
    let faults = model
        .faults
        .iter()
        .map(|f| {
            let mut states = touched(&f.column);
            // A sensor fault touches the states its output measures.
            states.extend(f.sensor.map_or(Vec::new(), |o| outputs[o].clone()));
            states.extend(model.state_deps(&f.regressor.expr));
            states.extend(model.state_deps(&f.excitation.expr));
            states.sort_unstable();
            states.dedup();
            states
        })
        .collect();
    (outputs, faults)
}

/// The parts of `model`: the connected components of its coupling graph (see the module
/// documentation), ordered by their first state. One part where the model is connected, or
/// has an output measuring no state or a fault touching none (which then belong to it).
pub fn parts(model: &Model) -> Vec<Part> {
    let (outputs, faults) = reach(model);
    let unknown: Vec<Vec<usize>> = model
        .unknown_inputs
        .iter()
        .map(|d| touched(&d.column))
        .collect();
    let degenerate = outputs.iter().chain(&faults).any(Vec::is_empty);
    let groups = outputs.iter().chain(&faults).chain(&unknown);
    let roots = roots(model, groups, degenerate);
    let mut order: Vec<usize> = Vec::new();
    for &r in &roots {
        if !order.contains(&r) {
            order.push(r);
        }
    }
    // An output or fault touching no state is in the one part of a degenerate model.
    let home = |states: &[usize]| states.first().map_or(roots.first(), |&s| roots.get(s));
    let within = |all: &[Vec<usize>], root: usize| -> Vec<usize> {
        (0..all.len())
            .filter(|&i| home(&all[i]) == Some(&root))
            .collect()
    };
    let on = |all: &[Vec<usize>], root: usize| -> Vec<usize> {
        (0..all.len())
            .filter(|&i| all[i].first().is_some_and(|&s| roots[s] == root))
            .collect()
    };
    order
        .into_iter()
        .map(|root| Part {
            states: (0..roots.len()).filter(|&s| roots[s] == root).collect(),
            outputs: within(&outputs, root),
            faults: within(&faults, root),
            unknown_inputs: on(&unknown, root),
        })
        .collect()
}

/// The component (a root state) of every state: states joined by the entries of F, by the
/// dependencies of B's rows and by each group of states that one output, fault or unknown
/// input touches; all of them where the model is `degenerate`.
fn roots<'g>(
    model: &Model,
    groups: impl Iterator<Item = &'g Vec<usize>>,
    degenerate: bool,
) -> Vec<usize> {
    let n = model.n();
    let mut comp = Components::new(n);
    for i in 0..n {
        comp.join(std::iter::once(i).chain(touched(&model.f[i])));
        comp.join(std::iter::once(i).chain(model.state_deps(&model.b[i].expr)));
    }
    for states in groups {
        comp.join(states.iter().copied());
    }
    if degenerate {
        comp.join(0..n);
    }
    (0..n).map(|s| comp.root(s)).collect()
}

impl Evaluated {
    /// The evaluated model on `part` (its rows of F, G, C, E, W), with the values of the
    /// symbols of `sub`, the model on the part ([`Model::restricted`]): the other parts'
    /// states and named expressions are not copied, so each part costs what it names.
    pub(crate) fn restricted(&self, part: &Part, sub: &Model) -> Evaluated {
        let ev = self;
        let (st, out) = (&part.states, &part.outputs);
        let columns = |m: &Mat<f64>, cols: &[usize]| {
            Mat::from_fn(st.len(), cols.len(), |i, j| m[(st[i], cols[j])])
        };
        let values = ev.values.iter().filter(|(n, _)| sub.symbol(n).is_some());
        Evaluated {
            values: values.map(|(n, v)| (n.clone(), *v)).collect(),
            f: columns(&ev.f, st),
            g: Mat::from_fn(st.len(), ev.g.ncols(), |i, j| ev.g[(st[i], j)]),
            c: Mat::from_fn(out.len(), st.len(), |i, j| ev.c[(out[i], st[j])]),
            e: columns(&ev.e, &part.faults),
            w: columns(&ev.w, &part.unknown_inputs),
        }
    }
}

impl Model {
    /// The model on one part of its states ([`crate::synth::decompose`]): the part's states, outputs
    /// (rows of C on its states), faults and unknown inputs (their columns on its states), its
    /// rows of F, G and B, and the named expressions its entries use; every input, parameter
    /// and signal is kept, so every entry keeps its meaning. The other states and named
    /// expressions are no symbols of it; the part's own entries do not name them.
    pub(crate) fn restricted(&self, part: &Part) -> Model {
        let rows = |col: &[Entry]| part.states.iter().map(|&s| col[s].clone()).collect();
        let faults = part
            .faults
            .iter()
            .map(|&i| {
                let f = &self.faults[i];
                let local = |o: usize| part.outputs.binary_search(&o).ok();
                // Field by field: `..f.clone()` would copy the whole model's column first.
                Fault {
                    name: f.name.clone(),
                    description: f.description.clone(),
                    column: rows(&f.column),
                    row: f.row.and_then(|r| part.local_state(r)),
                    sensor: f.sensor.and_then(local),
                    outputs: f
                        .outputs
                        .as_ref()
                        .map(|o| o.iter().filter_map(|&j| local(j)).collect()),
                    size: f.size.clone(),
                    unit: f.unit.clone(),
                    regressor: f.regressor.clone(),
                    feedback: f.feedback.clone(),
                    excitation: f.excitation.clone(),
                    min_excitation: f.min_excitation,
                    hold_s: f.hold_s,
                    law: f.law,
                    tracking_s: f.tracking_s,
                    nuisances: f.nuisances,
                }
            })
            .collect();
        let unknown_inputs = part
            .unknown_inputs
            .iter()
            .map(|&i| {
                let d = &self.unknown_inputs[i];
                Disturbance {
                    column: rows(&d.column),
                    ..d.clone()
                }
            })
            .collect();
        let named = self.expressions_used(part);
        Model {
            file: self.file.clone(),
            name: self.name.clone(),
            description: self.description.clone(),
            source: self.source.clone(),
            states: part
                .states
                .iter()
                .map(|&s| self.states[s].clone())
                .collect(),
            inputs: self.inputs.clone(),
            outputs: part
                .outputs
                .iter()
                .map(|&o| self.outputs[o].clone())
                .collect(),
            c: Mat::from_fn(part.outputs.len(), part.states.len(), |i, j| {
                self.c[(part.outputs[i], part.states[j])]
            }),
            parameters: self.parameters.clone(),
            signals: self.signals.clone(),
            expressions: named.iter().map(|&i| self.expressions[i].clone()).collect(),
            f: part.states.iter().map(|&i| rows(&self.f[i])).collect(),
            // A model without inputs may have no rows of G at all.
            g: match self.g.is_empty() {
                true => Vec::new(),
                false => part.states.iter().map(|&i| self.g[i].clone()).collect(),
            },
            b: rows(&self.b),
            faults,
            unknown_inputs,
            // Isolation rows span the parts; the whole model answers them.
            isolation: Vec::new(),
            notes: Vec::new(),
            symbols: self.restricted_symbols(part, &named),
            expr_states: named
                .iter()
                .map(|&i| {
                    let deps = self.expr_states[i].iter();
                    deps.filter_map(|&s| part.local_state(s)).collect()
                })
                .collect(),
        }
    }

    /// The named expressions (ascending) that the entries of `part` use, directly or
    /// through other named expressions.
    fn expressions_used(&self, part: &Part) -> Vec<usize> {
        let mut entries: Vec<&Entry> = Vec::new();
        for &i in &part.states {
            entries.extend(part.states.iter().map(|&j| &self.f[i][j]));
            entries.extend(self.g.get(i).into_iter().flatten());
            entries.push(&self.b[i]);
        }
        for f in part.faults.iter().map(|&i| &self.faults[i]) {
            entries.extend(part.states.iter().map(|&s| &f.column[s]));
            entries.extend([&f.regressor, &f.excitation]);
        }
        for d in part.unknown_inputs.iter().map(|&i| &self.unknown_inputs[i]) {
            entries.extend(part.states.iter().map(|&s| &d.column[s]));
        }
        let mut names: Vec<String> = entries.iter().flat_map(|e| e.expr.names()).collect();
        let mut used = vec![false; self.expressions.len()];
        while let Some(name) = names.pop() {
            if let Some(Symbol::Expression(i)) = self.symbol(&name) {
                if !used[i] {
                    used[i] = true;
                    names.extend(self.expressions[i].entry.expr.names());
                }
            }
        }
        (0..used.len()).filter(|&i| used[i]).collect()
    }

    /// The symbols of the model on `part` with the named expressions `named`: its states and
    /// those expressions renumbered, the other states and expressions dropped.
    fn restricted_symbols(&self, part: &Part, named: &[usize]) -> HashMap<String, Symbol> {
        self.symbols
            .iter()
            .filter_map(|(name, sym)| {
                let local = match *sym {
                    Symbol::State(s) => Symbol::State(part.local_state(s)?),
                    Symbol::Expression(i) => Symbol::Expression(named.binary_search(&i).ok()?),
                    other => other,
                };
                Some((name.clone(), local))
            })
            .collect()
    }
}
