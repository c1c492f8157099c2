//! The generic runtime: the observers of any [`Design`] of `lda-synth`, compiled at run time
//! and run on samples.
//!
//! Between samples $t_i$ and $t_{i+1}$ each observer with residual feedback (eq. 15)
//! $$\dot x^{\ast} = F^{\ast}x^{\ast} + G^{\ast}u + B^{\ast}(x^{\ast}, y, \rho) + M^{\ast}y + P_x x^{\ast} + P_y y + k_p r + k_i z,
//! \qquad \dot z = r, \qquad r = N y - x^{\ast}_1$$
//! is integrated by classical RK4 with `substeps` steps per sample interval, u held from
//! $t_i$, y and ρ interpolated by the kernel's ENO cubics ([`lda_kernel::window`]): the
//! estimate comes three samples late, and the integration error is $O(\Delta t^4)$. That
//! matters: O1 multiplies the joint angle by $c\ i_g^2/H \approx 7\cdot 10^3$ and integrates
//! it twice, and first-order hold at 1 kHz leaves a bias of about 5 % of the gear-friction
//! fault. The [`Variant::Frozen`] observers drop $P_x x^{\ast} + P_y y$: the paper's observer, with
//! the coefficients treated as constant at each instant.
//!
//! Every expression of the bank is compiled into one graph of shared values
//! ([`crate::eval::tape`]), term for term as generated code writes it (literal zeros left out, ±1
//! exact, the same left folds), parameters folded to numbers. Its nodes run in sections:
//! what is free of the observer states once per distinct time (RK4's stages 2 and 3 share
//! t + h/2, and the last estimate's sample is the next interval's start, kept), with only
//! the part that depends on u again at an estimated sample; the rest once per stage.
//! Nothing is allocated per step.
//!
//! The identification law is the kernel's ([`lda_kernel::law`]): the regressor passes through
//! the closed loop's own $1/P(s)$ before the guarded division, exactly as in generated code,
//! which evaluates every expression in the same order and so agrees with this runtime bit
//! for bit; so does the alarm decision on d̂ ([`lda_kernel::Alarm`]), set per observer by
//! [`ObserverBank::set_alarm`].

use crate::eval::tape::{Graph, Tape, UnknownName};
use lda_kernel::law::{additive, filter_rate, gate, Alarm};
use lda_kernel::window::interval;
use lda_kernel::{
    AlarmError, DriftFree, Estimate, Estimator, ObserverBank, Piece, Pieces, Shape, ShapeError,
    Window, WINDOW,
};
use lda_synth::design::identify::Source;
use lda_synth::design::nuisance::NuisanceKind;
use lda_synth::design::{Design, ObserverDesign};
use lda_synth::lang::expr::Expr;
use lda_synth::model::Law;

/// Why an observer design cannot be run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ObserverError {
    /// An expression uses a name the observer does not have (an unmeasured state).
    #[error("observer {fault}: `{expr}` uses `{name}`, which the observer does not have")]
    Unknown {
        /// Fault name.
        fault: String,
        /// The expression.
        expr: Expr,
        /// The name.
        name: String,
    },
    /// The design has no feedback (no poles or gains, or the model file's do not fit).
    #[error("observer {fault}: no feedback design: {reason}")]
    NoFeedback {
        /// Fault name.
        fault: String,
        /// Why ([`ObserverDesign::missing_feedback`]).
        reason: String,
    },
}

/// Which observers to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Variant {
    /// With the Φ̇x correction.
    Exact,
    /// Without it (the paper's observer).
    Frozen,
    /// With it, every fault identified by the drift-free law ([`lda_kernel::drift`]).
    DriftFree,
}

impl Variant {
    /// The name in files: `exact`, `frozen`.
    pub fn name(self) -> &'static str {
        match self {
            Variant::Exact => "exact",
            Variant::Frozen => "frozen",
            Variant::DriftFree => "drift_free",
        }
    }
}

impl std::fmt::Display for Variant {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Dependency classes of the graph's nodes: the measured channels (y, ρ), the inputs u,
/// the observer states, the initial state estimate x₀.
const MEASURED: u8 = 1;
const INPUT: u8 = 2;
const STATE: u8 = 4;
const X0: u8 = 8;

/// One observer: where its state lies and the nodes of what it computes.
#[derive(Debug, Clone)]
struct Obs {
    /// Its first entry in the bank's state (x*, z, ψ_f, …).
    offset: usize,
    k: usize,
    /// The rows of ẋ*.
    rows: Vec<u32>,
    /// r = N y − x*₁, the regressor ψ, f_v and the excitation.
    r: u32,
    psi: u32,
    fv: u32,
    exc: u32,
    /// The rows of Φ x₀.
    phi: Vec<u32>,
    integral: bool,
    t_gain: f64,
    /// P(s) of the closed loop, constant term first.
    poly: Vec<f64>,
    est: Estimator<f64>,
    /// The drift-free law's nuisance signals, where it runs.
    nuis: Vec<NuisNodes>,
    drift: Option<Drift>,
    /// The nuisance signals at the last estimate (scratch of the drift-free law).
    signals: Vec<f64>,
    /// The alarm decision on d̂ (configuration: kept by a restart).
    alarm: Alarm<f64>,
}

/// The drift-free law of the runtime: vectors on the heap, sized once.
type Drift = DriftFree<f64, Vec<f64>, Vec<f64>>;

/// One nuisance signal: the rows of its sensitivity (x*, then z), its δr, whether it starts
/// at a unit error of a row.
#[derive(Debug, Clone)]
struct NuisNodes {
    rows: Vec<u32>,
    dr: u32,
    start: Option<usize>,
}

/// The input nodes of the value array.
#[derive(Debug, Clone, Default)]
struct Inputs {
    y: Vec<u32>,
    u: Vec<u32>,
    rho: Vec<u32>,
    x0: Vec<u32>,
    /// (index in the bank's state, node) of every x*ᵢ and z.
    state: Vec<(usize, u32)>,
}

/// The tapes of a bank, by when they run.
#[derive(Debug, Clone, Default)]
struct Code {
    /// What the right-hand sides need free of the state: once per distinct time.
    time: Tape,
    /// The part of `time` that depends on u: again at an estimated sample, where u changes.
    time_u: Tape,
    /// What only the estimates need free of the state.
    time_est: Tape,
    /// What only the start needs free of the state.
    time_start: Tape,
    /// The state-dependent rest of the right-hand sides: once per RK4 stage.
    rate: Tape,
    /// The state-dependent rest of the estimates.
    est: Tape,
    /// Φ x₀.
    start: Tape,
}

/// The observers of one design, compiled, on one shared window.
#[derive(Debug, Clone)]
pub struct RuntimeBank {
    faults: Vec<String>,
    substeps: usize,
    shape: Shape,
    at: Inputs,
    code: Code,
    observers: Vec<Obs>,
    /// The measured channels (outputs, then signals) some right-hand side reads.
    used: Vec<bool>,
    win: Window<f64, Vec<[f64; WINDOW]>>,
    pieces: Pieces<f64, Vec<Piece<f64>>>,
    /// Every node's value.
    v: Vec<f64>,
    /// All observers' states, one after the other.
    s: Vec<f64>,
    /// The compensation of the sum that integrates `s` (`lda_kernel::rk4::rk4_shared`).
    comp: Vec<f64>,
    /// RK4 scratch: five times the state.
    work: Vec<f64>,
}

/// Builds the graph of a design's observers, expression by expression as generated code
/// writes them.
struct Builder<'a> {
    design: &'a Design,
    g: Graph,
    at: Inputs,
    /// The named expressions' nodes (`None`: not computable from the samples).
    derived: Vec<(String, Option<u32>)>,
    /// The state nodes `ns1 …` of the nuisance sensitivity being built.
    ns: Vec<u32>,
}

impl<'a> Builder<'a> {
    fn new(design: &'a Design) -> Self {
        let mut g = Graph::new();
        let mut inputs = |n: usize, deps: u8| (0..n).map(|_| g.input(deps)).collect();
        let at = Inputs {
            y: inputs(design.outputs.len(), MEASURED),
            u: inputs(design.inputs.len(), INPUT),
            rho: inputs(design.signals.len(), MEASURED),
            x0: inputs(design.states.len(), X0),
            state: Vec::new(),
        };
        let mut b = Builder {
            design,
            g,
            at,
            derived: Vec::new(),
            ns: Vec::new(),
        };
        for (name, e) in design.derived() {
            let node = b.resolve(e, &[]).ok();
            b.derived.push((name.to_string(), node));
        }
        b
    }

    /// The node of a name, for an observer with the state nodes `xs`: its state, a named
    /// expression, an output, a signal, an input or a parameter (as a number).
    fn lookup(&self, g: &mut Graph, n: &str, xs: &[u32]) -> Option<u32> {
        let d = self.design;
        for (prefix, nodes) in [("xs", xs), ("ns", self.ns.as_slice())] {
            let state = n.strip_prefix(prefix).and_then(|i| i.parse::<usize>().ok());
            if let Some(i) = state.filter(|&i| i >= 1 && format!("{prefix}{i}") == n) {
                if let Some(&x) = nodes.get(i - 1) {
                    return Some(x);
                }
            }
        }
        if let Some(node) = self.derived.iter().find(|(m, _)| m == n).and_then(|p| p.1) {
            return Some(node);
        }
        let channel = |names: &[String], nodes: &[u32]| {
            let c = names.iter().position(|m| m == n)?;
            nodes.get(c).copied()
        };
        channel(&d.outputs, &self.at.y)
            .or_else(|| channel(&d.signals, &self.at.rho))
            .or_else(|| channel(&d.inputs, &self.at.u))
            .or_else(|| d.parameters.get(n).map(|v| g.num(*v)))
    }

    /// The node of `e`, or the first name it cannot resolve.
    fn resolve(&mut self, e: &Expr, xs: &[u32]) -> Result<u32, UnknownName> {
        let mut g = std::mem::take(&mut self.g);
        let node = g.expr(e, &mut |g, n| self.lookup(g, n, xs));
        self.g = g;
        node
    }

    fn node(&mut self, e: &Expr, xs: &[u32], fault: &str) -> Result<u32, ObserverError> {
        self.resolve(e, xs).map_err(|u| ObserverError::Unknown {
            fault: fault.into(),
            expr: e.clone(),
            name: u.name,
        })
    }

    /// `Σ e_j w_j` as generated code writes it: literal zeros left out, ±1 exact, a left
    /// fold; `None` where every entry is zero.
    fn dot(
        &mut self,
        row: &[Expr],
        w: &[u32],
        xs: &[u32],
        fault: &str,
    ) -> Result<Option<u32>, ObserverError> {
        let mut terms = Vec::new();
        for (e, &w) in row.iter().zip(w) {
            let n = self.node(e, xs, fault)?;
            match self.g.constant(n) {
                // (As generated code matches: 0.0 also matches -0.0.)
                Some(0.0) => {}
                Some(1.0) => terms.push(w),
                Some(-1.0) => terms.push(self.g.neg(w)),
                _ => terms.push(self.g.mul(n, w)),
            }
        }
        Ok(self.g.sum(terms))
    }
}

/// An observer's rows, with what they share.
struct RowCtx<'r> {
    od: &'r ObserverDesign,
    xs: &'r [u32],
    px: &'r [Vec<Expr>],
    py: &'r [Vec<Expr>],
    r: u32,
    z: u32,
    kp: &'r [f64],
    ki: &'r [f64],
}

impl Builder<'_> {
    /// Row i of ẋ* (the term order of generated code):
    /// (x*ᵢ₊₁ + ((G*u)ᵢ + B*ᵢ + (M*y)ᵢ)) + ((Pₓx*)ᵢ + (P_y y)ᵢ) + k_p,ᵢ r + k_i,ᵢ z.
    fn row(&mut self, c: &RowCtx, i: usize) -> Result<u32, ObserverError> {
        let (od, f) = (c.od, c.od.fault.as_str());
        let (u, y) = (self.at.u.clone(), self.at.y.clone());
        let none: &[Expr] = &[];
        let get = |rows: &[Vec<Expr>]| rows.get(i).map_or(none, Vec::as_slice).to_vec();
        let shift = c.xs.get(i + 1).copied();
        let b = match od.bstar.get(i) {
            Some(e) => Some(self.node(e, c.xs, f)?).filter(|&n| self.g.constant(n) != Some(0.0)),
            None => None,
        };
        let gu = self.dot(&get(&od.gstar), &u, c.xs, f)?;
        let my = self.dot(&get(&od.mstar), &y, c.xs, f)?;
        let parts = self.g.sum([gu, b, my].into_iter().flatten());
        let d = self.g.sum([shift, parts].into_iter().flatten());
        let pxs = self.dot(&get(c.px), c.xs, c.xs, f)?;
        let pyy = self.dot(&get(c.py), &y, c.xs, f)?;
        let corr = self.g.sum([pxs, pyy].into_iter().flatten());
        let mut terms: Vec<u32> = self
            .g
            .sum([d, corr].into_iter().flatten())
            .into_iter()
            .collect();
        for (gain, w) in [(c.kp.get(i), c.r), (c.ki.get(i), c.z)] {
            if let Some(&g) = gain.filter(|g| **g != 0.0) {
                let g = self.g.num(g);
                terms.push(self.g.mul(g, w));
            }
        }
        Ok(self.g.sum(terms).unwrap_or_else(|| self.g.num(0.0)))
    }

    /// Observer `od` with its state at `offset`.
    fn observer(
        &mut self,
        od: &ObserverDesign,
        (exact, drift_free): (bool, bool),
        offset: usize,
    ) -> Result<Obs, ObserverError> {
        let fb = od
            .feedback
            .as_ref()
            .ok_or_else(|| ObserverError::NoFeedback {
                fault: od.fault.clone(),
                reason: od.missing_feedback().unwrap_or_default(),
            })?;
        let (k, f) = (od.order, od.fault.as_str());
        let xs: Vec<u32> = (0..k).map(|_| self.g.input(STATE)).collect();
        let z = self.g.input(STATE);
        self.at
            .state
            .extend(xs.iter().enumerate().map(|(i, &x)| (offset + i, x)));
        self.at.state.push((offset + k, z));
        let y = self.at.y.clone();
        let x1 = xs.first().copied().unwrap_or(z);
        let r = match self.dot(&od.n, &y, &xs, f)? {
            Some(ny) => self.g.binary(lda_synth::lang::expr::BinOp::Sub, ny, x1),
            None => self.g.neg(x1),
        };
        let (px, py) = od.correction.terms(exact, k, y.len());
        let ctx = RowCtx {
            od,
            xs: &xs,
            px: &px,
            py: &py,
            r,
            z,
            kp: &fb.feedback.kp,
            ki: &fb.feedback.ki,
        };
        let rows = (0..k)
            .map(|i| self.row(&ctx, i))
            .collect::<Result<_, _>>()?;
        let law = &od.identification;
        let x0 = self.at.x0.clone();
        let mut phi = Vec::new();
        for row in &od.phi {
            let p = self.dot(row, &x0, &xs, f)?;
            phi.push(p.unwrap_or_else(|| self.g.num(0.0)));
        }
        let poly = fb.polynomial();
        let nuis = if drift_free {
            self.nuisances(od, exact, &xs, offset + k + poly.len())?
        } else {
            Vec::new()
        };
        let est = Estimator::new(law.min_excitation, law.hold_s);
        Ok(Obs {
            offset,
            k,
            rows,
            r,
            psi: self.node(&law.regressor, &xs, f)?,
            fv: self.node(&od.fv, &xs, f)?,
            exc: self.node(&law.excitation, &xs, f)?,
            phi,
            integral: law.from == Source::Integral,
            t_gain: fb.gains.first().copied().unwrap_or(f64::NAN),
            poly,
            drift: drift_free.then(|| drift_law(od, est, nuis.len())),
            signals: vec![0.0; nuis.len()],
            nuis,
            est,
            alarm: Alarm::off(),
        })
    }

    /// The sensitivities of `od`'s nuisance signals, their states from `offset` on.
    fn nuisances(
        &mut self,
        od: &ObserverDesign,
        exact: bool,
        xs: &[u32],
        offset: usize,
    ) -> Result<Vec<NuisNodes>, ObserverError> {
        let (k, f, p) = (od.order, od.fault.as_str(), self.design.outputs.len());
        let names: Vec<String> = (1..=k + 1).map(|j| format!("ns{j}")).collect();
        let mut out = Vec::new();
        for (i, nu) in od.nuisance.signals.iter().enumerate() {
            let Some((rows, dr)) = od.nuisance_rows(exact, i, &names, p) else {
                continue;
            };
            let base = offset + out.len() * (k + 1);
            self.ns = (0..=k).map(|_| self.g.input(STATE)).collect();
            let ns = self.ns.clone();
            self.at
                .state
                .extend(ns.iter().enumerate().map(|(j, &x)| (base + j, x)));
            let rows = rows
                .iter()
                .map(|e| self.node(e, xs, f))
                .collect::<Result<_, _>>();
            let dr = self.node(&dr, xs, f);
            self.ns.clear();
            out.push(NuisNodes {
                rows: rows?,
                dr: dr?,
                start: match nu.kind {
                    NuisanceKind::Initial { row } => Some(row),
                    NuisanceKind::Bias { .. } => None,
                },
            });
        }
        Ok(out)
    }

    /// The tapes of `observers`, and the measured channels their right-hand sides read.
    fn code(&self, observers: &[Obs]) -> (Code, Vec<bool>) {
        let g = &self.g;
        let rate: Vec<u32> = observers
            .iter()
            .flat_map(|o| {
                let nuis = o.nuis.iter().flat_map(|n| n.rows.iter().copied());
                o.rows.iter().copied().chain([o.r, o.psi]).chain(nuis)
            })
            .collect();
        let est: Vec<u32> = observers
            .iter()
            .flat_map(|o| {
                [o.r, o.psi, o.fv, o.exc]
                    .into_iter()
                    .chain(o.nuis.iter().map(|n| n.dr))
            })
            .collect();
        let start: Vec<u32> = observers.iter().flat_map(|o| o.phi.clone()).collect();
        let (nr, ne, ns) = (g.reach(&rate), g.reach(&est), g.reach(&start));
        let dep = |i: usize, c: u8| g.deps(i as u32) & c != 0;
        let free = |i: usize| !dep(i, STATE | X0);
        let code = Code {
            time: g.tape(|i| nr[i] && free(i)),
            time_u: g.tape(|i| nr[i] && free(i) && dep(i, INPUT)),
            time_est: g.tape(|i| ne[i] && !nr[i] && free(i)),
            time_start: g.tape(|i| ns[i] && !nr[i] && !ne[i] && free(i)),
            rate: g.tape(|i| nr[i] && dep(i, STATE)),
            est: g.tape(|i| ne[i] && dep(i, STATE)),
            start: g.tape(|i| ns[i] && dep(i, X0)),
        };
        let used = self.at.y.iter().chain(&self.at.rho);
        (code, used.map(|&n| nr[n as usize]).collect())
    }
}

/// The drift-free law of `od` with `nuisances` signals, on the estimator `est`.
fn drift_law(od: &ObserverDesign, est: Estimator<f64>, nuisances: usize) -> Drift {
    let law = &od.identification;
    DriftFree::new(est, nuisances, law.tracking_s, law.psi_ref)
}

/// Writes `values` into the `nodes` of the value array.
#[inline]
fn load(v: &mut [f64], nodes: &[u32], values: impl Iterator<Item = f64>) {
    for (&n, x) in nodes.iter().zip(values) {
        v[n as usize] = x;
    }
}

/// Every observer state x*ᵢ and z from the bank's state `s`.
#[inline]
fn load_state(v: &mut [f64], at: &Inputs, s: &[f64]) {
    for &(i, n) in &at.state {
        v[n as usize] = s[i];
    }
}

impl RuntimeBank {
    /// Compile every observer of `design` as `variant`, with `substeps` RK4 steps per sample
    /// interval (at least 1). The bank starts on a zero sample at t = 0: [`ObserverBank::restart`]
    /// it on the first real one.
    ///
    /// # Errors
    /// An observer without feedback, or an expression the observer cannot evaluate.
    pub fn new(design: &Design, variant: Variant, substeps: usize) -> Result<Self, ObserverError> {
        // The form generated code evaluates too (trigonometry of sums expanded).
        let evaluated = design.for_evaluation();
        let design = &evaluated;
        let mut b = Builder::new(design);
        let exact = variant != Variant::Frozen;
        let mut offset = 0;
        let mut observers = Vec::new();
        for od in &design.observers {
            let drift = variant == Variant::DriftFree || od.identification.law == Law::DriftFree;
            let o = b.observer(od, (exact, drift), offset)?;
            offset += o.len();
            observers.push(o);
        }
        let (code, used) = b.code(&observers);
        let shape = Shape {
            outputs: design.outputs.len(),
            inputs: design.inputs.len(),
            signals: design.signals.len(),
            states: design.states.len(),
            observers: observers.len(),
        };
        let zeros = |n: usize| vec![0.0; n];
        let win = Window::new(
            0.0,
            &zeros(shape.outputs),
            &zeros(shape.inputs),
            &zeros(shape.signals),
        );
        let mut bank = RuntimeBank {
            faults: design.observers.iter().map(|o| o.fault.clone()).collect(),
            substeps: substeps.max(1),
            pieces: win.pieces(0, &used),
            win,
            shape,
            v: b.g.values(),
            at: b.at,
            code,
            observers,
            used,
            s: zeros(offset),
            comp: zeros(offset),
            work: zeros(5 * offset),
        };
        bank.start(&zeros(shape.states));
        Ok(bank)
    }

    /// Observer `i`'s state x*.
    pub fn state(&self, i: usize) -> &[f64] {
        self.observers
            .get(i)
            .and_then(|o| self.s.get(o.offset..o.offset + o.k))
            .unwrap_or(&[])
    }

    /// Observer `i`'s drift-free estimates ĉ of its nuisance coefficients, in the order of
    /// its design's `nuisance.signals` (empty where the divide law runs).
    pub fn nuisance_coefficients(&self, i: usize) -> &[f64] {
        self.observers
            .get(i)
            .and_then(|o| o.drift.as_ref())
            .map_or(&[], |d| d.coefficients().get(1..).unwrap_or(&[]))
    }

    /// Observer `i`'s residual integral z = ∫r (NaN for no such observer).
    pub fn integral(&self, i: usize) -> f64 {
        self.observers
            .get(i)
            .and_then(|o| self.s.get(o.offset + o.k))
            .copied()
            .unwrap_or(f64::NAN)
    }

    /// Load window sample `j` (y, u, ρ) and evaluate what is free of the state there.
    fn load_sample(&mut self, j: usize) {
        let (w, at, v) = (&self.win, &self.at, &mut self.v);
        load(v, &at.y, (0..at.y.len()).map(|c| w.y(c, j)));
        load(v, &at.u, (0..at.u.len()).map(|c| w.u(c, j)));
        load(v, &at.rho, (0..at.rho.len()).map(|c| w.rho(c, j)));
        self.code.time.run(v);
    }

    /// x* = Φ(ρ₀)x₀, z = 0 and the regressor filters at rest on ψ(0), at window sample 0.
    fn start(&mut self, x0: &[f64]) {
        self.load_sample(0);
        let (v, code, at) = (&mut self.v, &self.code, &self.at);
        code.time_est.run(v);
        code.time_start.run(v);
        let x0 = (0..at.x0.len()).map(|c| x0.get(c).copied().unwrap_or(f64::NAN));
        load(v, &at.x0, x0);
        code.start.run(v);
        self.s.iter_mut().for_each(|x| *x = 0.0);
        self.comp.iter_mut().for_each(|x| *x = 0.0);
        for o in &self.observers {
            for (i, &p) in o.phi.iter().enumerate().take(o.k) {
                self.s[o.offset + i] = v[p as usize];
            }
            for (i, n) in o.nuis.iter().enumerate() {
                if let Some(row) = n.start {
                    self.s[o.nuisance(i) + row] = 1.0;
                }
            }
        }
        load_state(v, at, &self.s);
        code.est.run(v);
        for o in &self.observers {
            if let Some(q) = self.s.get_mut(o.offset + o.k + 1) {
                *q = v[o.psi as usize];
            }
        }
    }

    /// RK4 over window interval [i, i+1]: y and ρ by their pieces, u held from sample i.
    /// The first stage's time values are in place (those of the last estimate's sample).
    fn integrate(&mut self, i: usize) {
        let RuntimeBank {
            win,
            pieces,
            used,
            v,
            at,
            code,
            observers,
            s,
            comp,
            work,
            substeps,
            ..
        } = self;
        win.fill_pieces(i, used, pieces);
        load(v, &at.u, (0..at.u.len()).map(|c| win.u(c, i)));
        let (t0, t1) = (win.local(i), win.local(i + 1));
        let mut loaded = Some(t0);
        lda_kernel::rk4::rk4_shared(
            (s, comp),
            work,
            (t0, t1, *substeps, win.span(i + 1)),
            Some(None),
            |tau, end| Some((tau, end)),
            |time: &Option<(f64, bool)>, state: &[f64], out: &mut [f64]| {
                if let Some((tau, end)) = *time {
                    if loaded != Some(tau) {
                        channels_at(win, pieces, used, at, v, (i, tau, end));
                        code.time.run(v);
                        loaded = Some(tau);
                    }
                }
                load_state(v, at, state);
                code.rate.run(v);
                for o in observers.iter() {
                    o.rate(v, state, out);
                }
            },
        );
    }

    /// Every observer's estimate with the state at window sample `j`; `integrated`: the
    /// values of sample j with u from sample j − 1 are in place.
    fn estimate(&mut self, j: usize, integrated: bool, out: &mut [Estimate<f64>]) {
        if integrated {
            let (w, v) = (&self.win, &mut self.v);
            load(v, &self.at.u, (0..self.at.u.len()).map(|c| w.u(c, j)));
            self.code.time_u.run(v);
        } else {
            self.load_sample(j);
        }
        let (v, code) = (&mut self.v, &self.code);
        code.time_est.run(v);
        load_state(v, &self.at, &self.s);
        code.est.run(v);
        let t = self.win.t(j);
        for (o, e) in self.observers.iter_mut().zip(out) {
            *e = o.estimate(v, &self.s, t);
        }
    }
}

/// The measured channels at `tau` in window interval `i`: at its end (`end`) the samples
/// themselves, inside it the pieces of the channels in `used`.
fn channels_at(
    win: &Window<f64, Vec<[f64; WINDOW]>>,
    pieces: &Pieces<f64, Vec<Piece<f64>>>,
    used: &[bool],
    at: &Inputs,
    v: &mut [f64],
    (i, tau, end): (usize, f64, bool),
) {
    let measured = at.y.iter().chain(&at.rho).enumerate();
    if end {
        for (c, &n) in measured {
            v[n as usize] = win.get(c, i + 1);
        }
        return;
    }
    let x = pieces.nodes(tau);
    for (c, &n) in measured.filter(|(c, _)| used[*c]) {
        v[n as usize] = win.at(pieces, &x, c, tau);
    }
}

impl Obs {
    /// Entries of the state: x*, z, ψ_f…, then k + 1 per nuisance signal.
    fn len(&self) -> usize {
        self.k + self.poly.len() + self.nuis.len() * (self.k + 1)
    }

    /// Where nuisance signal `i`'s sensitivity starts in the bank's state.
    fn nuisance(&self, i: usize) -> usize {
        self.offset + self.k + self.poly.len() + i * (self.k + 1)
    }

    /// d/dt of (x*, z, ψ_f…, sensitivities) with the rate tape run on `state`.
    #[inline]
    fn rate(&self, v: &[f64], state: &[f64], out: &mut [f64]) {
        let (k, q) = (self.k, self.k + self.poly.len());
        let range = self.offset..self.offset + self.len();
        let (state, out) = (&state[range.clone()], &mut out[range]);
        for (o, &n) in out.iter_mut().zip(&self.rows) {
            *o = v[n as usize];
        }
        out[k] = v[self.r as usize];
        filter_rate(
            &self.poly,
            &state[k + 1..q],
            v[self.psi as usize],
            &mut out[k + 1..q],
        );
        for (i, n) in self.nuis.iter().enumerate() {
            let at = q + i * (k + 1);
            for (o, &r) in out[at..at + k + 1].iter_mut().zip(&n.rows) {
                *o = v[r as usize];
            }
        }
    }

    /// The estimate with the estimate tape run on the bank's state `s` at time `t`.
    fn estimate(&mut self, v: &[f64], s: &[f64], t: f64) -> Estimate<f64> {
        let (k, s) = (self.k, &s[self.offset..]);
        let r = v[self.r as usize];
        let d = additive(self.integral, self.t_gain, v[self.fv as usize], r, s[k]);
        let (psi, psi_f) = (v[self.psi as usize], s[k + 1]);
        let exc = gate(v[self.exc as usize], psi, psi_f);
        let q = k + self.poly.len();
        let fv = v[self.fv as usize];
        for (i, n) in self.nuis.iter().enumerate() {
            let z = s[q + i * (k + 1) + k];
            self.signals[i] = additive(self.integral, self.t_gain, fv, v[n.dr as usize], z);
        }
        let (size, excited) = match &mut self.drift {
            None => self.est.update(t, d, psi_f, exc),
            Some(law) => law.update(t, d, psi_f, &self.signals, exc),
        };
        Estimate {
            additive: d,
            size,
            residual: r,
            excited,
            alarm: self.alarm.decide(t, d),
        }
    }
}

impl ObserverBank for RuntimeBank {
    type Real = f64;

    fn shape(&self) -> Shape {
        self.shape
    }

    fn fault(&self, i: usize) -> Option<&str> {
        self.faults.get(i).map(String::as_str)
    }

    fn restart(
        &mut self,
        t0: f64,
        y: &[f64],
        u: &[f64],
        signals: &[f64],
        x0: &[f64],
    ) -> Result<(), ShapeError> {
        self.shape.check(y.len(), u.len(), signals.len())?;
        self.shape.check_states(x0.len())?;
        self.win = Window::new(t0, y, u, signals);
        for o in &mut self.observers {
            o.est = Estimator::new(o.est.min_excitation, o.est.hold_s);
            if let Some(law) = &mut o.drift {
                law.restart();
            }
        }
        self.start(x0);
        Ok(())
    }

    fn step(
        &mut self,
        y: &[f64],
        u: &[f64],
        signals: &[f64],
        dt: f64,
        out: &mut [Estimate<f64>],
    ) -> Result<(), ShapeError> {
        self.shape.check(y.len(), u.len(), signals.len())?;
        self.shape.check_estimates(out.len())?;
        self.win.push(y, u, signals, dt);
        let (j, integrated) = match interval(self.win.len()) {
            None => (0, false),
            Some(i) => {
                self.integrate(i);
                (i + 1, true)
            }
        };
        self.estimate(j, integrated, out);
        Ok(())
    }

    fn set_alarm(&mut self, observer: usize, alarm: Alarm<f64>) -> Result<(), AlarmError> {
        let observers = self.observers.len();
        let o = self
            .observers
            .get_mut(observer)
            .ok_or(AlarmError::NoObserver {
                observer,
                observers,
            })?;
        o.alarm = alarm;
        Ok(())
    }

    fn alarm(&self, observer: usize) -> Option<Alarm<f64>> {
        self.observers.get(observer).map(|o| o.alarm)
    }
}
