//! Every expression of the plant as one graph of shared values ([`crate::eval::tape`]), each
//! slot read resolved to the node that computes the slot, so that every distinct operation
//! is done once per evaluation. The graph is cut into the tapes that run: the time phase
//! (what depends on t only) and the stage in segments between the `sign()`s, whose values
//! are set between them.

use super::compile::{Coef, Item, Layout, Rhs, Term};
use super::faults::Injection;
use crate::eval::tape::{Graph, Tape};
use crate::eval::Program;

/// Dependency classes of the graph's nodes: time, the stage (states and inputs), a `sign()`.
const TIME: u8 = 1;
const STAGE: u8 = 2;
const SIGN: u8 = 4;

/// Every expression of the plant as one graph of shared values ([`crate::eval::tape`]): the
/// same operations as the compiled programs, each distinct one once.
#[derive(Debug, Clone)]
pub(super) struct Code {
    /// The node of each slot (`None`: a slot nothing computes, e.g. an input).
    pub(super) slot: Vec<Option<u32>>,
    pub(super) t: u32,
    pub(super) states: Vec<u32>,
    pub(super) inputs: Vec<u32>,
    pub(super) signals: Vec<u32>,
    /// Per `sign()`: its argument's node and the input node its value is written to.
    pub(super) signs: Vec<(u32, u32)>,
    /// Per injection: its size.
    pub(super) sizes: Vec<u32>,
    /// Everything that depends on t only: when t changes.
    pub(super) time: Tape,
    /// The stage: segment 0, then segment k + 1 once `sign()` number k is set.
    pub(super) stage: Vec<Tape>,
    /// The same, restricted to what the `sign()` arguments need.
    pub(super) args: Vec<Tape>,
    /// Per state: `0 + Σ F x + Σ G u + Σ B` in the order of the entries (row-major, the
    /// nonzero ones), as the assembly adds them.
    pub(super) rows: Vec<u32>,
    /// Per fault: its column of E and its regressor.
    pub(super) faults: Vec<(Vec<(usize, u32)>, u32)>,
}

/// The parts of a plant the graph is built from.
pub(super) struct Parts<'a> {
    pub(super) params: &'a [f64],
    pub(super) layout: Layout,
    pub(super) n: usize,
    pub(super) m: usize,
    pub(super) n_slots: usize,
    pub(super) signals: &'a [Program],
    pub(super) time_items: &'a [(usize, Program)],
    pub(super) items: &'a [Item],
    pub(super) rhs: &'a Rhs,
    pub(super) injections: &'a [Injection],
}

/// Builds the graph: slot reads resolve to the nodes that compute them.
struct CodeBuilder {
    g: Graph,
    slot: Vec<Option<u32>>,
}

impl CodeBuilder {
    fn prog(&mut self, p: &Program) -> u32 {
        let (g, slot) = (&mut self.g, &self.slot);
        let mut nan = None;
        let mut read = |s: usize| match slot.get(s).copied().flatten() {
            Some(n) => n,
            None => *nan.get_or_insert_with(|| g.num(f64::NAN)),
        };
        // (The closure cannot lend `g` twice: read the slots first.)
        let reads: Vec<(usize, u32)> = p.reads().into_iter().map(|s| (s, read(s))).collect();
        let g = &mut self.g;
        p.to_graph(g, &mut |s| {
            reads.iter().find(|r| r.0 == s).map_or(u32::MAX, |r| r.1)
        })
    }

    fn coef(&mut self, c: &Coef) -> u32 {
        match c {
            Coef::Num(v) => self.g.num(*v),
            Coef::Slot(s) => match self.slot.get(*s).copied().flatten() {
                Some(n) => n,
                None => self.g.num(f64::NAN),
            },
            Coef::Prog(p) => self.prog(p),
        }
    }

    fn inputs(&mut self, start: usize, n: usize, deps: u8) -> Vec<u32> {
        let nodes: Vec<u32> = (0..n).map(|_| self.g.input(deps)).collect();
        for (i, &node) in nodes.iter().enumerate() {
            self.slot[start + i] = Some(node);
        }
        nodes
    }
}

impl Code {
    pub(super) fn new(p: &Parts<'_>) -> (Code, Vec<f64>) {
        let mut b = CodeBuilder {
            g: Graph::new(),
            slot: vec![None; p.n_slots],
        };
        let t = b.g.input(TIME);
        b.slot[0] = Some(t);
        for (i, v) in p.params.iter().enumerate() {
            b.slot[1 + i] = Some(b.g.num(*v));
        }
        let signals: Vec<u32> = p.signals.iter().map(|q| b.prog(q)).collect();
        for (i, &node) in signals.iter().enumerate() {
            b.slot[p.layout.sig_start + i] = Some(node);
        }
        for (slot, prog) in p.time_items {
            b.slot[*slot] = Some(b.prog(prog));
        }
        let states = b.inputs(p.layout.state_start, p.n, STAGE);
        let inputs = b.inputs(p.layout.input_start, p.m, STAGE);
        let mut signs = Vec::new();
        for item in p.items {
            match item {
                Item::Expr { slot, prog } => b.slot[*slot] = Some(b.prog(prog)),
                Item::Sign { k, arg, sign, prog } => {
                    debug_assert_eq!(*k, signs.len(), "signs are numbered in order");
                    let a = b.prog(prog);
                    let s = b.g.input(SIGN);
                    (b.slot[*arg], b.slot[*sign]) = (Some(a), Some(s));
                    signs.push((a, s));
                }
            }
        }
        let sizes = p.injections.iter().map(|j| b.prog(&j.size)).collect();
        let terms = |b: &mut CodeBuilder, m: &[Term]| -> Vec<(usize, usize, u32)> {
            m.iter().map(|(i, j, c)| (*i, *j, b.coef(c))).collect()
        };
        let column = |b: &mut CodeBuilder, c: &[(usize, Coef)]| -> Vec<(usize, u32)> {
            c.iter().map(|(i, c)| (*i, b.coef(c))).collect()
        };
        let (f, g) = (terms(&mut b, &p.rhs.f), terms(&mut b, &p.rhs.g));
        let bcol = column(&mut b, &p.rhs.b);
        let faults = p
            .rhs
            .faults
            .iter()
            .map(|ft| (column(&mut b, &ft.column), b.prog(&ft.regressor)))
            .collect();
        let mut rows: Vec<u32> = vec![b.g.num(0.0); p.n];
        let fx = f.iter().map(|&(i, j, k)| (i, k, states[j]));
        let gu = g.iter().map(|&(i, j, k)| (i, k, inputs[j]));
        for (i, k, w) in fx.chain(gu) {
            let term = b.g.mul(k, w);
            rows[i] = b.g.add(rows[i], term);
        }
        for &(i, k) in &bcol {
            rows[i] = b.g.add(rows[i], k);
        }
        let mut code = Code {
            slot: b.slot,
            t,
            states,
            inputs,
            signals,
            signs,
            sizes,
            time: Tape::default(),
            stage: Vec::new(),
            args: Vec::new(),
            rows,
            faults,
        };
        code.tapes(&b.g);
        (code, b.g.values())
    }

    /// The time phase, and the stage in segments between the `sign()`s, of what the slots,
    /// sizes and the right-hand side need.
    fn tapes(&mut self, g: &Graph) {
        let mut roots: Vec<u32> = self.slot.iter().flatten().copied().collect();
        roots.extend(&self.sizes);
        roots.extend(&self.rows);
        for (column, regressor) in &self.faults {
            roots.extend(column.iter().map(|t| t.1).chain([*regressor]));
        }
        let args: Vec<u32> = self.signs.iter().map(|s| s.0).collect();
        let (need, need_args) = (g.reach(&roots), g.reach(&args));
        let mut seed = vec![0; g.len()];
        for (k, (_, s)) in self.signs.iter().enumerate() {
            seed[*s as usize] = k as u32 + 1;
        }
        let level = g.levels(|i| seed[i]);
        let staged = |i: usize| g.deps(i as u32) & (STAGE | SIGN) != 0;
        self.time = g.tape(|i| need[i] && !staged(i));
        let n_signs = self.signs.len() as u32;
        let segments = |need: &[bool]| -> Vec<Tape> {
            (0..=n_signs)
                .map(|l| g.tape(|i| need[i] && staged(i) && level[i] == l))
                .collect()
        };
        self.stage = segments(&need);
        self.args = segments(&need_args);
    }
}
