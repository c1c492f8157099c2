//! The actuator simulator: the model's state equation driven by known signals, the
//! controller's input and injected faults,
//!
//! ```text
//! ẋ = F(ρ)x + G(ρ)u + B(x, ρ) + Σ_j E_j(ρ) d_j,    d_j = r_j(x, ρ) · s_j(t),    y = Cx,
//! ```
//!
//! with ρ(t) the model's signals given as expressions of `t`, r_j the fault's regressor
//! and s_j(t) its physical size (eq. 3): the sum of the sizes of the [`FaultInjection`]s
//! of fault j that are on at t (on in `[start, end)`). Unknown inputs W w are not simulated.
//!
//! Every expression is compiled once ([`crate::eval`]) against one slot table
//! `[t, parameters, signals, states, inputs, named expressions, internal slots]`, with the
//! parameters substituted as numbers so that parameter-only parts fold to constants; the
//! compiled programs then become one graph of shared values ([`crate::eval::tape`]), a slot read
//! being the node that computes the slot, so that every distinct operation (`sin q3` in H,
//! h and M_E, the sin and cos of one argument) is done once per evaluation, as straight-line
//! code. Evaluation has two phases, with results bit-identical to evaluating each
//! expression as written:
//!
//! - the *time phase*, run only when t changes (twice per RK4 step: stages 2 and 3 share
//!   t + h/2, and stage 4's t + h is the next step's stage 1): the signals, the named
//!   expressions that depend on t only (H, h of the servo) and every maximal t-only
//!   subexpression of the others (the q3 terms of M_E, each distinct one once);
//! - the *stage phase*, per RK4 stage: the states and inputs, the remaining named
//!   expressions in their topological order (in segments between the `sign()`s, whose
//!   values are set between them: as written, frozen, or forced while sliding), then the
//!   sum of the nonzero entries of F, G, B and E (zero entries are skipped).
//!
//! Neither allocates. The scratch space lives in a `RefCell` inside the plant, so the
//! methods take `&self`; a plant is `Send`, not `Sync` (clone it for another thread).
//!
//! # Stepping across discontinuities
//!
//! [`Plant::rk4_step`] is classical RK4 with u held (zero-order hold). RK4 is fourth-order
//! only for a smooth right-hand side; across a switching of `sign(a)` (Coulomb friction at
//! a speed reversal) or a fault switching on, a fixed step is only first-order accurate,
//! with an error that depends erratically on where the switch falls in the step. The step
//! therefore locates its discontinuities:
//!
//! - fault windows: the step is split at every `start`/`end` inside it, and each piece
//!   uses the on/off pattern of its open interval (found at its midpoint);
//! - `sign()` switchings: every `sign(a)` in B, F, G, E, the regressors and the named
//!   expressions is evaluated in *frozen mode* during a step, `sign(a)` replaced by its
//!   value σ at the step start, so the right-hand side is smooth and RK4 is fourth-order.
//!   If some argument a ends the step with the opposite sign, the crossing time τ is found
//!   by the Illinois (modified regula falsi) iteration on τ ↦ a(RK4_σ(t₀, x₀, τ)) to a
//!   relative width of 1e-13 of the step; the step goes to the upper end of that bracket
//!   (strictly past the surface), σ is refreshed from the new state and the rest of the
//!   step follows. If another argument crossed earlier, the search restarts on the
//!   shorter interval.
//! - *sliding* (Filippov): where the argument is a state x_s (a speed under Coulomb
//!   friction) and, at the crossing, both fields f₊ (σ = +1) and f₋ (σ = −1) push it back,
//!   f₊,ₛ ≤ 0 ≤ f₋,ₛ, the friction holds it: the state is put on the surface (x_s = 0) and
//!   moves with ẋ = λ f₊ + (1 − λ) f₋, λ = f₋,ₛ / (f₋,ₛ − f₊,ₛ), so that ẋ_s = 0 (for
//!   friction, σ = 2λ − 1 is the friction torque that balances the others). It leaves
//!   when the exit function min(−f₊,ₛ, f₋,ₛ) crosses zero, located like a switching, to
//!   the side of the mean field. On the servo the motor sticks this way for about 14 ms
//!   at the speed reversal near t = 3.56 s, where plain RK4 chatters and loses its order.
//!
//! A step that starts with a `sign()` argument exactly 0 that is not a state held by
//! friction (e.g. at rest, or two at once) is a plain RK4 step with `sign()` evaluated at
//! each stage (`sign(0) = 0`), and so is the rest of a step after [`MAX_EVENTS`] located
//! switchings. Only one state slides at a time. Two crossings of the same argument within
//! one step, and discontinuities in t of the signal and size expressions themselves, are
//! not located. `tests/plant.rs` shows the resulting convergence on the servo.

use crate::eval::tape::{Graph, Tape};
use crate::eval::{compile, Program, Slots, UnknownName};
use lda_synth::lang::expr::{Expr, Func};
use lda_synth::model::Entry;
use lda_synth::Model;
use std::cell::RefCell;

/// Located `sign()` switchings per call of [`Plant::rk4_step`] before the rest of the
/// step is done without location.
pub const MAX_EVENTS: usize = 4;

/// Relative width (of the step) at which the search for a crossing stops.
const CROSSING_TOL: f64 = 1e-13;

/// Iteration limit of the search for a crossing.
const MAX_ITER: usize = 100;

/// A fault switched on during `[start, end)` with a physical size given as an expression
/// of `t` (and the model's parameters).
#[derive(Debug, Clone, PartialEq)]
pub struct FaultInjection {
    /// Index of the fault in `model.faults`.
    pub fault: usize,
    /// Time it switches on (s).
    pub start: f64,
    /// Time it switches off (s); `f64::INFINITY` for never.
    pub end: f64,
    /// Physical size, e.g. `0.02` or `0.02*sin(0.5*t)`.
    pub size: Expr,
}

/// Why a plant could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlantError {
    /// A model signal without an expression.
    #[error("no expression given for signal `{0}`")]
    MissingSignal(String),
    /// An expression for a name that is not a signal of the model.
    #[error("`{name}` is not a signal of the model (signals: {known})")]
    ExtraSignal {
        /// The name given.
        name: String,
        /// The model's signals, comma-separated.
        known: String,
    },
    /// Two expressions for one signal.
    #[error("signal `{0}` is given twice")]
    DuplicateSignal(String),
    /// A signal expression uses a name other than `t` and the parameters.
    #[error("signal `{signal}`: {source} (signals may use `t` and the parameters)")]
    Signal {
        /// The signal.
        signal: String,
        /// The unknown name.
        source: UnknownName,
    },
    /// The model uses `t`, which the plant reserves for time.
    #[error("the model defines `t`, which is reserved for time")]
    ReservedTime,
    /// A fault injection names a fault the model does not have.
    #[error("fault injection {injection}: no fault {fault} (the model has {count})")]
    UnknownFault {
        /// Index of the injection.
        injection: usize,
        /// The fault index given.
        fault: usize,
        /// Number of model faults.
        count: usize,
    },
    /// A fault window with NaN or `start > end`.
    #[error("fault injection {injection}: invalid window [{start}, {end})")]
    Window {
        /// Index of the injection.
        injection: usize,
        /// Start time.
        start: f64,
        /// End time.
        end: f64,
    },
    /// A fault size uses a name other than `t` and the parameters.
    #[error("fault injection {injection} size: {source} (sizes may use `t` and the parameters)")]
    Size {
        /// Index of the injection.
        injection: usize,
        /// The unknown name.
        source: UnknownName,
    },
    /// A model entry did not compile (the model was not validated).
    #[error("{path}: {source}")]
    Model {
        /// JSON path of the entry.
        path: String,
        /// The unknown name.
        source: UnknownName,
    },
}

/// A matrix coefficient: a number, a slot (a time-only entry), or an expression.
#[derive(Debug, Clone)]
enum Coef {
    Num(f64),
    Slot(usize),
    Prog(Program),
}

/// A nonzero entry `(row, column, coefficient)`.
type Term = (usize, usize, Coef);

/// One step of the per-stage evaluation sequence.
#[derive(Debug, Clone)]
enum Item {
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
struct FaultTerm {
    column: Vec<(usize, Coef)>,
    regressor: Program,
}

/// An injection, compiled.
#[derive(Debug, Clone)]
struct Injection {
    fault: usize,
    start: f64,
    end: f64,
    size: Program,
}

impl Injection {
    fn on(&self, t: f64) -> bool {
        self.start <= t && t < self.end
    }
}

/// The values of the slots and the fault sizes for one stage evaluation.
#[derive(Debug, Clone)]
struct Work {
    vals: Vec<f64>,
    sizes: Vec<f64>,
    /// Time at which the time phase was last evaluated.
    sig_t: Option<f64>,
    /// The field with σ = +1 of a sliding stage, and a spare derivative.
    dplus: Vec<f64>,
    dtmp: Vec<f64>,
    /// The last sliding stage's `(f₊, f₋)` of the sliding state, and its exit function.
    sides: (f64, f64),
    exit: f64,
}

/// A `sign()` (number `k`) whose argument is a state held at zero.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Slide {
    k: usize,
    state: usize,
}

/// How `sign()` is evaluated during a frozen step: σ for each, and the sliding one.
#[derive(Debug, Clone, Copy)]
struct Frozen<'a> {
    sigma: &'a [f64],
    slide: Option<Slide>,
}

/// The context of a stage: the held input, the time at which the fault windows are
/// taken, and the frozen `sign()`s (`None`: evaluated as written).
#[derive(Debug, Clone, Copy)]
struct Ctx<'a> {
    u: &'a [f64],
    window: f64,
    frozen: Option<Frozen<'a>>,
}

/// RK4 stage derivatives and the stage state.
#[derive(Debug, Clone)]
struct Rk {
    k1: Vec<f64>,
    k2: Vec<f64>,
    k3: Vec<f64>,
    k4: Vec<f64>,
    tmp: Vec<f64>,
}

/// Buffers of the crossing search: sign modes and arguments, states at the bracket ends.
#[derive(Debug, Clone)]
struct Events {
    mode: Vec<f64>,
    slide: Option<Slide>,
    /// After a located exit from sliding: the `sign()` and the side it leaves to.
    leave: Option<(usize, f64)>,
    a0: Vec<f64>,
    a1: Vec<f64>,
    a_lo: Vec<f64>,
    a_try: Vec<f64>,
    x0: Vec<f64>,
    x_lo: Vec<f64>,
    x_hi: Vec<f64>,
    x_try: Vec<f64>,
    u: Vec<f64>,
}

/// All scratch space, allocated once.
#[derive(Debug, Clone)]
struct Scratch {
    work: Work,
    rk: Rk,
    ev: Events,
}

/// The simulated actuator (see the module documentation).
#[derive(Debug, Clone)]
pub struct Plant {
    n: usize,
    m: usize,
    slots: Slots,
    layout: Layout,
    n_signs: usize,
    /// For each `sign()`: the state that is its argument, if it is one (it can slide).
    slide_state: Vec<Option<usize>>,
    code: Code,
    injections: Vec<Injection>,
    /// C, row-major p × n.
    c: Vec<f64>,
    state_names: Vec<String>,
    output_names: Vec<String>,
    /// Whether `sign()` switchings are located (fault windows always are).
    locate: bool,
    scratch: RefCell<Scratch>,
}

/// Where the slots of the signals, states and inputs start.
#[derive(Debug, Clone, Copy)]
struct Layout {
    sig_start: usize,
    state_start: usize,
    input_start: usize,
}

/// The compiled right-hand side: nonzero entries of F, G, B and the fault terms.
#[derive(Debug, Clone)]
struct Rhs {
    f: Vec<Term>,
    g: Vec<Term>,
    b: Vec<(usize, Coef)>,
    faults: Vec<FaultTerm>,
}

/// Dependency classes of the graph's nodes: time, the stage (states and inputs), a `sign()`.
const TIME: u8 = 1;
const STAGE: u8 = 2;
const SIGN: u8 = 4;

/// Every expression of the plant as one graph of shared values ([`crate::eval::tape`]): the
/// same operations as the compiled programs, each distinct one once.
#[derive(Debug, Clone)]
struct Code {
    /// The node of each slot (`None`: a slot nothing computes, e.g. an input).
    slot: Vec<Option<u32>>,
    t: u32,
    states: Vec<u32>,
    inputs: Vec<u32>,
    signals: Vec<u32>,
    /// Per `sign()`: its argument's node and the input node its value is written to.
    signs: Vec<(u32, u32)>,
    /// Per injection: its size.
    sizes: Vec<u32>,
    /// Everything that depends on t only: when t changes.
    time: Tape,
    /// The stage: segment 0, then segment k + 1 once `sign()` number k is set.
    stage: Vec<Tape>,
    /// The same, restricted to what the `sign()` arguments need.
    args: Vec<Tape>,
    /// Per state: `0 + Σ F x + Σ G u + Σ B` in the order of the entries (row-major, the
    /// nonzero ones), as the assembly adds them.
    rows: Vec<u32>,
    /// Per fault: its column of E and its regressor.
    faults: Vec<(Vec<(usize, u32)>, u32)>,
}

/// The parts of a plant the graph is built from.
struct Parts<'a> {
    params: &'a [f64],
    layout: Layout,
    n: usize,
    m: usize,
    n_slots: usize,
    signals: &'a [Program],
    time_items: &'a [(usize, Program)],
    items: &'a [Item],
    rhs: &'a Rhs,
    injections: &'a [Injection],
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
    fn new(p: &Parts<'_>) -> (Code, Vec<f64>) {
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
struct Builder {
    slots: Slots,
    /// Whether each slot depends on t only.
    time: Vec<bool>,
    items: Vec<Item>,
    time_items: Vec<(usize, Program)>,
    signs: Vec<Expr>,
    hoisted: Vec<Expr>,
    params: Vec<(String, f64)>,
}

impl Builder {
    /// A builder over `base` (`[t, parameters]`, all time-only), with the slots of the
    /// signals, states, inputs and named expressions added.
    fn new(model: &Model, base: Slots) -> (Builder, Layout) {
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
    fn rhs(&mut self, model: &Model) -> Result<Rhs, PlantError> {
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

/// Compiles the injections against the slots `[t, parameters]`.
fn injections(
    model: &Model,
    base: &Slots,
    faults: Vec<FaultInjection>,
) -> Result<Vec<Injection>, PlantError> {
    let count = model.faults.len();
    let one = |(injection, f): (usize, FaultInjection)| {
        if f.fault >= count {
            let fault = f.fault;
            return Err(PlantError::UnknownFault {
                injection,
                fault,
                count,
            });
        }
        if f.start.is_nan() || f.end.is_nan() || f.start > f.end {
            let (start, end) = (f.start, f.end);
            return Err(PlantError::Window {
                injection,
                start,
                end,
            });
        }
        let size =
            compile(&f.size, base).map_err(|source| PlantError::Size { injection, source })?;
        Ok(Injection {
            fault: f.fault,
            start: f.start,
            end: f.end,
            size,
        })
    };
    faults.into_iter().enumerate().map(one).collect()
}

/// The side (±1) of the mean of the fields `f₊`, `f₋` of a state on its surface.
fn side(fp: f64, fm: f64) -> f64 {
    if fp + fm >= 0.0 {
        1.0
    } else {
        -1.0
    }
}

/// The index of the state `a` is, if it is a bare state name.
fn state_index(model: &Model, a: &Expr) -> Option<usize> {
    match a {
        Expr::Name(n) => model.states.iter().position(|s| s.name == *n),
        _ => None,
    }
}

/// True if some argument in `a` has the opposite sign of its mode.
fn crossed(mode: &[f64], a: &[f64]) -> bool {
    mode.iter().zip(a).any(|(m, a)| m * a < 0.0)
}

/// Copies `src` into `dst`, NaN where `src` is short.
fn fill_from(dst: &mut [f64], src: &[f64]) {
    for (i, d) in dst.iter_mut().enumerate() {
        *d = src.get(i).copied().unwrap_or(f64::NAN);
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

    /// One classical RK4 step of size `h` from `(t, x)` with `u` held constant (the
    /// controller is digital, zero-order hold), locating fault-window boundaries and
    /// `sign()` switchings inside the step and sliding on a state held at zero by
    /// friction (see the module documentation). Allocation-free. A short `x` or `u` reads
    /// NaN for the missing entries; entries past n (m) are ignored; `h ≤ 0` does nothing.
    pub fn rk4_step(&self, t: f64, x: &mut [f64], u: &[f64], h: f64) {
        let mut guard = self.scratch.borrow_mut();
        let sc = &mut *guard;
        fill_from(&mut sc.ev.x0, x);
        fill_from(&mut sc.ev.u, u);
        sc.ev.leave = None;
        let (mut tau0, mut events) = (0.0, 0);
        while tau0 < h {
            let tau1 = self.next_boundary(t, tau0, h);
            let locate = self.locate && events < MAX_EVENTS;
            let hit = self.substep(sc, t + tau0, tau1 - tau0, locate);
            events += usize::from(hit < tau1 - tau0);
            tau0 = if hit < tau1 - tau0 { tau0 + hit } else { tau1 };
        }
        for (xi, v) in x.iter_mut().zip(&sc.ev.x0) {
            *xi = *v;
        }
    }

    /// Advances `sc.ev.x0` from `t0` by `hs`, or up to a located switching; returns the
    /// length advanced.
    fn substep(&self, sc: &mut Scratch, t0: f64, hs: f64, locate: bool) -> f64 {
        let window = t0 + 0.5 * hs;
        let frozen = self.start(sc, t0, window, locate);
        let Scratch { work, rk, ev } = sc;
        let ctx = Ctx {
            u: &ev.u,
            window,
            frozen: frozen.then_some(Frozen {
                sigma: &ev.mode,
                slide: ev.slide,
            }),
        };
        self.rk4_rest(work, rk, t0, &ev.x0, hs, ctx, &mut ev.x_hi);
        if frozen {
            self.args_at(work, t0 + hs, &ev.x_hi, ctx, &mut ev.a1);
        }
        if !frozen || !crossed(&ev.mode, &ev.a1) {
            std::mem::swap(&mut ev.x0, &mut ev.x_hi);
            return hs;
        }
        let (hit, k) = self.locate(sc, t0, hs, window);
        match (sc.ev.slide, k) {
            (Some(s), Some(k)) if s.k == k => self.leave(sc, t0 + hit, window, s),
            (_, Some(k)) => self.project(sc, t0 + hit, window, k),
            (_, None) => {}
        }
        std::mem::swap(&mut sc.ev.x0, &mut sc.ev.x_hi);
        hit
    }

    /// Evaluates k1 at the start of a substep and sets the frozen mode: σ = sign(a) for
    /// each argument; an argument exactly 0 that is a state slides if both fields push it
    /// back (unless it has just left), else takes the side of the mean field. Returns whether the step is frozen (`false`:
    /// plain RK4, for a NaN argument, a zero that is not a state, or two zeros).
    fn start(&self, sc: &mut Scratch, t0: f64, window: f64, locate: bool) -> bool {
        let Scratch { work, rk, ev } = sc;
        let plain = Ctx {
            u: &ev.u,
            window,
            frozen: None,
        };
        self.stage(work, t0, &ev.x0, plain, &mut rk.k1);
        self.read_signs(&work.vals, Some(&mut ev.mode), &mut ev.a0);
        let leave = ev.leave.take();
        ev.slide = None;
        if !locate || self.n_signs == 0 || ev.a0.iter().any(|a| a.is_nan()) {
            return false;
        }
        let mut zeros = (0..self.n_signs).filter(|&k| ev.a0[k] == 0.0);
        let k = match (zeros.next(), zeros.next()) {
            (None, _) => return true,
            (Some(k), None) => k,
            (Some(_), Some(_)) => return false,
        };
        let Some(state) = self.slide_state[k] else {
            return false;
        };
        let slide = Slide { k, state };
        let (fp, fm) = self.sides(work, t0, &ev.x0, &ev.u, &ev.mode, slide, window, &mut rk.k1);
        let leave = leave.filter(|l| l.0 == k);
        if fp <= 0.0 && fm >= 0.0 && leave.is_none() {
            (ev.slide, ev.mode[k], ev.a0[k]) = (Some(slide), 1.0, work.exit);
            return true;
        }
        ev.mode[k] = leave.map_or(side(fp, fm), |l| l.1);
        let ctx = Ctx {
            u: &ev.u,
            window,
            frozen: Some(Frozen {
                sigma: &ev.mode,
                slide: None,
            }),
        };
        self.stage(work, t0, &ev.x0, ctx, &mut rk.k1);
        true
    }

    /// The sliding field at `(t, x)` into `dx`; returns `(f₊, f₋)`, the state's
    /// derivative with σ_k = +1 and −1.
    #[allow(clippy::too_many_arguments)]
    fn sides(
        &self,
        work: &mut Work,
        t: f64,
        x: &[f64],
        u: &[f64],
        sigma: &[f64],
        slide: Slide,
        window: f64,
        dx: &mut [f64],
    ) -> (f64, f64) {
        let frozen = Some(Frozen {
            sigma,
            slide: Some(slide),
        });
        self.stage(work, t, x, Ctx { u, window, frozen }, dx);
        work.sides
    }

    /// After a located exit from sliding on `s` (state in `ev.x_hi`, on the surface):
    /// records the side it leaves to, that of the mean field (f₊ + f₋)/2, for the next
    /// substep (at the exit both fields may be numerically on the surface).
    fn leave(&self, sc: &mut Scratch, t: f64, window: f64, s: Slide) {
        let Scratch { work, rk, ev } = sc;
        let (fp, fm) = self.sides(work, t, &ev.x_hi, &ev.u, &ev.mode, s, window, &mut rk.tmp);
        ev.leave = Some((s.k, side(fp, fm)));
    }

    /// After a located crossing of argument `k` (state in `ev.x_hi`): if `k` is a state
    /// that both fields push back to zero there, puts the state on the surface (value 0),
    /// so that the next substep slides. Only one surface slides at a time.
    fn project(&self, sc: &mut Scratch, t: f64, window: f64, k: usize) {
        let Scratch { work, rk, ev } = sc;
        let Some(state) = self.slide_state[k].filter(|_| ev.slide.is_none()) else {
            return;
        };
        ev.x_try.copy_from_slice(&ev.x_hi);
        ev.x_try[state] = 0.0;
        let slide = Slide { k, state };
        let (fp, fm) = self.sides(
            work,
            t,
            &ev.x_try,
            &ev.u,
            &ev.mode,
            slide,
            window,
            &mut rk.tmp,
        );
        if fp <= 0.0 && fm >= 0.0 {
            std::mem::swap(&mut ev.x_hi, &mut ev.x_try);
        }
    }

    /// Finds the first switching in `(0, hs]` after a frozen step that switched (`ev.a1`,
    /// `ev.x_hi` at `hs`); returns the upper end of its bracket (state there in
    /// `ev.x_hi`) and the switching argument.
    fn locate(&self, sc: &mut Scratch, t0: f64, mut hs: f64, window: f64) -> (f64, Option<usize>) {
        loop {
            let Some(k) = first_estimate(&sc.ev.mode, &sc.ev.a0, &sc.ev.a1) else {
                return (hs, None);
            };
            let (lo, hi) = self.bracket(sc, t0, hs, window, k);
            let ev = &sc.ev;
            let other = (0..self.n_signs).any(|j| j != k && ev.mode[j] * ev.a_lo[j] < 0.0);
            if !other || lo <= 0.0 {
                return (hi, Some(k));
            }
            let ev = &mut sc.ev;
            std::mem::swap(&mut ev.x_hi, &mut ev.x_lo);
            std::mem::swap(&mut ev.a1, &mut ev.a_lo);
            hs = lo;
        }
    }

    /// Illinois iteration on τ ↦ a_k(RK4_σ(t₀, x₀, τ)) over `[0, hs]`; returns the bracket
    /// `(lo, hi)` with the state and arguments at `lo` in `ev.x_lo`, `ev.a_lo` and the
    /// state at `hi` in `ev.x_hi`.
    fn bracket(&self, sc: &mut Scratch, t0: f64, hs: f64, window: f64, k: usize) -> (f64, f64) {
        let Scratch { work, rk, ev } = sc;
        let frozen = Some(Frozen {
            sigma: &ev.mode,
            slide: ev.slide,
        });
        let ctx = Ctx {
            u: &ev.u,
            window,
            frozen,
        };
        let s = ev.mode[k];
        ev.x_lo.copy_from_slice(&ev.x0);
        ev.a_lo.copy_from_slice(&ev.a0);
        let (mut lo, mut hi, mut f_lo, mut f_hi) = (0.0, hs, ev.a0[k] * s, ev.a1[k] * s);
        let mut last = 0i8; // side updated last: -1 lo, 1 hi
        for _ in 0..MAX_ITER {
            if hi - lo <= CROSSING_TOL * hs {
                break;
            }
            let mut tau = (lo * f_hi - hi * f_lo) / (f_hi - f_lo);
            if !(tau > lo && tau < hi) {
                tau = 0.5 * (lo + hi);
            }
            self.rk4_rest(work, rk, t0, &ev.x0, tau, ctx, &mut ev.x_try);
            self.args_at(work, t0 + tau, &ev.x_try, ctx, &mut ev.a_try);
            // A zero counts as not yet crossed, so that the state at `hi` is strictly past
            // the surface (a state exactly on it would need the sliding test).
            let f = ev.a_try[k] * s;
            if f >= 0.0 {
                (lo, f_lo) = (tau, f);
                std::mem::swap(&mut ev.x_lo, &mut ev.x_try);
                std::mem::swap(&mut ev.a_lo, &mut ev.a_try);
                f_hi *= if last == -1 { 0.5 } else { 1.0 };
                last = -1;
            } else {
                (hi, f_hi) = (tau, f);
                std::mem::swap(&mut ev.x_hi, &mut ev.x_try);
                f_lo *= if last == 1 { 0.5 } else { 1.0 };
                last = 1;
                if f.is_nan() {
                    break;
                }
            }
        }
        (lo, hi)
    }

    /// Offsets of the fault-window boundaries: the first one in `(tau0, h)` (with a slack
    /// of 1e-9 h at both ends), else `h`.
    fn next_boundary(&self, t: f64, tau0: f64, h: f64) -> f64 {
        let slack = 1e-9 * h;
        self.injections
            .iter()
            .flat_map(|j| [j.start - t, j.end - t])
            .filter(|&b| b > tau0 + slack && b < h - slack)
            .fold(h, f64::min)
    }

    /// Completes an RK4 step of size `hs` from `(t0, x)` with `rk.k1 = ẋ(t0, x)` given:
    /// `out = x + hs/6 (k1 + 2k2 + 2k3 + k4)`.
    #[allow(clippy::too_many_arguments)]
    fn rk4_rest(
        &self,
        work: &mut Work,
        rk: &mut Rk,
        t0: f64,
        x: &[f64],
        hs: f64,
        ctx: Ctx<'_>,
        out: &mut [f64],
    ) {
        let Rk {
            k1,
            k2,
            k3,
            k4,
            tmp,
        } = rk;
        let axpy = |tmp: &mut Vec<f64>, a: f64, k: &[f64]| {
            for ((t, xi), ki) in tmp.iter_mut().zip(x).zip(k) {
                *t = xi + a * ki;
            }
        };
        axpy(tmp, 0.5 * hs, k1);
        self.stage(work, t0 + 0.5 * hs, tmp, ctx, k2);
        axpy(tmp, 0.5 * hs, k2);
        self.stage(work, t0 + 0.5 * hs, tmp, ctx, k3);
        axpy(tmp, hs, k3);
        self.stage(work, t0 + hs, tmp, ctx, k4);
        for (i, o) in out.iter_mut().enumerate() {
            *o = x[i] + hs / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }

    /// The derivative ẋ at `(t, x)` with input `u`, `sign()` evaluated as written
    /// (`sign(0) = 0`) and the faults on at `t`. A short `x` or `u` reads NaN for the
    /// missing entries.
    pub fn derivative(&self, t: f64, x: &[f64], u: &[f64], dx: &mut [f64]) {
        let mut guard = self.scratch.borrow_mut();
        let Scratch { work, rk, ev } = &mut *guard;
        fill_from(&mut ev.x_try, x);
        fill_from(&mut ev.u, u);
        let ctx = Ctx {
            u: &ev.u,
            window: t,
            frozen: None,
        };
        self.stage(work, t, &ev.x_try, ctx, &mut rk.k1);
        for (d, v) in dx.iter_mut().zip(&rk.k1) {
            *d = *v;
        }
    }

    /// One stage evaluation: ẋ at `(t, x)` (n entries each) in the context `ctx`.
    fn stage(&self, work: &mut Work, t: f64, x: &[f64], ctx: Ctx<'_>, dx: &mut [f64]) {
        self.load(work, t, x, ctx.u);
        self.sizes_into(&work.vals, ctx.window, &mut work.sizes);
        match ctx.frozen {
            Some(Frozen {
                sigma,
                slide: Some(s),
            }) => self.sliding_field(work, sigma, s, dx),
            frozen => {
                self.run_items(&mut work.vals, frozen.map(|f| f.sigma), None);
                self.assemble(&work.vals, &work.sizes, dx);
            }
        }
    }

    /// Filippov's field on the surface x_s = 0 of a sliding `sign(x_s)`:
    /// ẋ = λ f₊ + (1 − λ) f₋, with f± the fields for σ = ±1 and λ = f₋,ₛ / (f₋,ₛ − f₊,ₛ)
    /// so that ẋ_s = 0. Keeps `(f₊,ₛ, f₋,ₛ)` in `work.sides` and `min(−f₊,ₛ, f₋,ₛ)`,
    /// positive while both fields point to the surface, in `work.exit`.
    fn sliding_field(&self, work: &mut Work, sigma: &[f64], s: Slide, dx: &mut [f64]) {
        self.run_items(&mut work.vals, Some(sigma), Some((s.k, 1.0)));
        self.assemble(&work.vals, &work.sizes, &mut work.dplus);
        self.run_items(&mut work.vals, Some(sigma), Some((s.k, -1.0)));
        self.assemble(&work.vals, &work.sizes, dx);
        let (fp, fm) = (work.dplus[s.state], dx[s.state]);
        let lambda = if fm == fp { 0.5 } else { fm / (fm - fp) };
        for (d, p) in dx.iter_mut().zip(&work.dplus) {
            *d = lambda * p + (1.0 - lambda) * *d;
        }
        dx[s.state] = 0.0;
        (work.sides, work.exit) = ((fp, fm), (-fp).min(fm));
    }

    /// Sets t, the time phase (unless t is unchanged), the states and the inputs.
    fn load(&self, work: &mut Work, t: f64, x: &[f64], u: &[f64]) {
        self.at_time(work, t);
        let c = &self.code;
        for (&node, v) in c.states.iter().zip(x).chain(c.inputs.iter().zip(u)) {
            work.vals[node as usize] = *v;
        }
    }

    /// Everything that depends on t only, at `t` (unless it is there already).
    fn at_time(&self, work: &mut Work, t: f64) {
        if work.sig_t != Some(t) {
            work.vals[self.code.t as usize] = t;
            self.code.time.run(&mut work.vals);
            work.sig_t = Some(t);
        }
    }

    /// Runs the stage; `sign()` frozen to `sigma` if given, `over = (k, v)` sets sign
    /// number k to v.
    fn run_items(&self, vals: &mut [f64], sigma: Option<&[f64]>, over: Option<(usize, f64)>) {
        self.run_segments(&self.code.stage, vals, sigma, over);
    }

    /// Runs `segments`, setting each `sign()` between them.
    #[inline]
    fn run_segments(
        &self,
        segments: &[Tape],
        vals: &mut [f64],
        sigma: Option<&[f64]>,
        over: Option<(usize, f64)>,
    ) {
        let mut segments = segments.iter();
        if let Some(first) = segments.next() {
            first.run(vals);
        }
        for (k, (&(arg, sign), seg)) in self.code.signs.iter().zip(segments).enumerate() {
            let a = vals[arg as usize];
            vals[sign as usize] = match (over, sigma) {
                (Some((j, v)), _) if j == k => v,
                (_, Some(m)) => m[k],
                _ => Func::Sign.apply(&[a]),
            };
            seg.run(vals);
        }
    }

    /// The switching functions at `(t, x)` in the frozen context `ctx`: the `sign()`
    /// arguments, and for a sliding one its exit function.
    fn args_at(&self, work: &mut Work, t: f64, x: &[f64], ctx: Ctx<'_>, a: &mut [f64]) {
        let sigma = ctx.frozen.map(|f| f.sigma);
        if let Some(s) = ctx.frozen.and_then(|f| f.slide) {
            let mut d = std::mem::take(&mut work.dtmp);
            self.stage(work, t, x, ctx, &mut d);
            work.dtmp = d;
            self.read_signs(&work.vals, None, a);
            a[s.k] = work.exit;
            return;
        }
        self.load(work, t, x, ctx.u);
        self.run_segments(&self.code.args, &mut work.vals, sigma, None);
        self.read_signs(&work.vals, None, a);
    }

    /// Copies the arguments of `sign()` into `args` and, if given, their signs into `mode`.
    fn read_signs(&self, vals: &[f64], mut mode: Option<&mut [f64]>, args: &mut [f64]) {
        for (k, &(arg, sign)) in self.code.signs.iter().enumerate() {
            if let Some(m) = mode.as_deref_mut() {
                m[k] = vals[sign as usize];
            }
            args[k] = vals[arg as usize];
        }
    }

    /// Fault sizes with the windows taken at `window` and the sizes at `vals[0]`.
    fn sizes_into(&self, vals: &[f64], window: f64, out: &mut [f64]) {
        out.fill(0.0);
        for (inj, &size) in self.injections.iter().zip(&self.code.sizes) {
            if inj.on(window) {
                out[inj.fault] += vals[size as usize];
            }
        }
    }

    /// `dx = F x + G u + B + Σ E_j r_j s_j` from evaluated slots and sizes.
    fn assemble(&self, vals: &[f64], sizes: &[f64], dx: &mut [f64]) {
        let c = &self.code;
        let at = |n: u32| vals[n as usize];
        for (d, &row) in dx.iter_mut().zip(&c.rows) {
            *d = at(row);
        }
        for ((column, regressor), &s) in c.faults.iter().zip(sizes) {
            if s != 0.0 {
                let d = at(*regressor) * s;
                for &(i, k) in column {
                    dx[i] += at(k) * d;
                }
            }
        }
    }

    /// The outputs `y = C x` (p entries; missing states read as NaN).
    pub fn outputs(&self, x: &[f64], y: &mut [f64]) {
        for (i, yi) in y.iter_mut().enumerate().take(self.p()) {
            let row = &self.c[i * self.n..(i + 1) * self.n];
            *yi = (0..self.n)
                .filter(|&j| row[j] != 0.0)
                .map(|j| row[j] * x.get(j).copied().unwrap_or(f64::NAN))
                .sum();
        }
    }

    /// The signals at `t`, in the model's order.
    pub fn signals_at(&self, t: f64, out: &mut [f64]) {
        let mut guard = self.scratch.borrow_mut();
        let work = &mut guard.work;
        self.at_time(work, t);
        for (o, &node) in out.iter_mut().zip(&self.code.signals) {
            *o = work.vals[node as usize];
        }
    }

    /// The physical size of each model fault at `t`: the sum of the sizes of its
    /// injections on at `t` (0 where none is on).
    pub fn fault_sizes(&self, t: f64, out: &mut [f64]) {
        let mut guard = self.scratch.borrow_mut();
        let work = &mut guard.work;
        self.at_time(work, t);
        self.sizes_into(&work.vals, t, &mut work.sizes);
        for (o, s) in out.iter_mut().zip(&work.sizes) {
            *o = *s;
        }
    }

    /// The additive faults `d_j = r_j(x, ρ) · s_j(t)` at `(t, x)`, one per model fault.
    pub fn additive_faults(&self, t: f64, x: &[f64], out: &mut [f64]) {
        let mut guard = self.scratch.borrow_mut();
        let Scratch { work, ev, .. } = &mut *guard;
        self.eval_all(work, ev, t, x);
        self.sizes_into(&work.vals, t, &mut work.sizes);
        for ((o, fault), s) in out.iter_mut().zip(&self.code.faults).zip(&work.sizes) {
            *o = if *s == 0.0 {
                0.0
            } else {
                work.vals[fault.1 as usize] * s
            };
        }
    }

    /// The value of a parameter, signal, state, named expression or `t` at `(t, x)`;
    /// `None` for other names (inputs included).
    #[must_use]
    pub fn value(&self, name: &str, t: f64, x: &[f64]) -> Option<f64> {
        let slot = self.slots.get(name)?;
        if name.starts_with('#')
            || (self.layout.input_start..self.layout.input_start + self.m).contains(&slot)
        {
            return None;
        }
        let mut guard = self.scratch.borrow_mut();
        let Scratch { work, ev, .. } = &mut *guard;
        self.eval_all(work, ev, t, x);
        let node = self.code.slot.get(slot).copied().flatten()?;
        Some(work.vals[node as usize])
    }

    /// Evaluates every slot at `(t, x)` with the inputs NaN.
    fn eval_all(&self, work: &mut Work, ev: &mut Events, t: f64, x: &[f64]) {
        fill_from(&mut ev.x_try, x);
        ev.u.fill(f64::NAN);
        self.load(work, t, &ev.x_try, &ev.u);
        self.run_items(&mut work.vals, None, None);
    }
}

/// The crossed argument with the earliest linearly interpolated crossing, if any.
fn first_estimate(mode: &[f64], a0: &[f64], a1: &[f64]) -> Option<usize> {
    (0..mode.len())
        .filter(|&k| mode[k] * a1[k] < 0.0)
        .map(|k| (k, a0[k] / (a0[k] - a1[k])))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(k, _)| k)
}

impl Scratch {
    fn new(vals: Vec<f64>, n: usize, m: usize, n_signs: usize, n_faults: usize) -> Scratch {
        let v = |len: usize| vec![0.0; len];
        Scratch {
            work: Work {
                vals,
                sizes: v(n_faults),
                sig_t: None,
                dplus: v(n),
                dtmp: v(n),
                sides: (0.0, 0.0),
                exit: 0.0,
            },
            rk: Rk {
                k1: v(n),
                k2: v(n),
                k3: v(n),
                k4: v(n),
                tmp: v(n),
            },
            ev: Events {
                mode: v(n_signs),
                slide: None,
                leave: None,
                a0: v(n_signs),
                a1: v(n_signs),
                a_lo: v(n_signs),
                a_try: v(n_signs),
                x0: v(n),
                x_lo: v(n),
                x_hi: v(n),
                x_try: v(n),
                u: v(m),
            },
        }
    }
}
