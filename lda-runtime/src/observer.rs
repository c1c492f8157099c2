//! The generic runtime observer: any [`ObserverDesign`] of `lda-synth`, run on samples.
//!
//! Between samples $t_{k-1}$ and $t_k$ the observer with residual feedback (eq. 15)
//! $$\dot x^* = F^*x^* + G^*u + B^*(x^*, y, \rho) + M^*y + P_x x^* + P_y y + k_p r + k_i z,
//! \qquad \dot z = r, \qquad r = N y - x^*_1$$
//! is integrated by classical RK4 with `substeps` steps per sample interval. The input u
//! enters with zero-order hold (the digital controller holds it over the interval). The
//! measured y and ρ enter through a cubic through four samples around the interval, chosen
//! per channel among the stencils that contain it as the one with the smallest third
//! difference (ENO), so that a kink of a measured speed sits at a stencil's edge; the
//! interval $[t_{k-1}, t_k]$ is integrated once sample $k+3$ has arrived: the estimate
//! comes **three samples late**, and its integration error is $O(\Delta t^4)$ instead of the
//! $O(\Delta t^2)$ of first-order hold. That matters: O1 multiplies the joint angle by
//! $c\,i_g^2/H pprox 7\cdot 10^3$ and integrates it twice, and first-order hold at 1 kHz
//! leaves a bias of about 5 % of the gear-friction fault. Forward Euler would be far worse.
//! The `Frozen` variant drops $P_x x^* + P_y y$: the paper's observer with coefficients
//! treated as constant at each instant.
//!
//! **Lag-matched identification.** With the placed feedback the additive estimate is the
//! fault seen through the closed loop, $\hat d = d / P(s)$ with
//! $P(s) = T_0 s^{v+1} + \dots + T_v s + 1$ (or $1 + s/T$ for the proportional scheme). The
//! paper divides $\hat d$ by the instantaneous regressor ψ, which is wrong wherever ψ moves
//! faster than the loop (a current through zero, a speed reversal under `sign`). Here ψ is
//! passed through the same $1/P(s)$, $\psi_f = \psi/P(s)$, and $\hat\Delta = \hat d/\psi_f$ is
//! exact for a constant size once the initial transient has passed. The estimate is held
//! (and flagged) while $|\psi_f| < |\psi|/2$ or the excitation is below its threshold
//! ([`lda_synth::identify`]).

use crate::eval::{compile, Program, Slots};
use lda_synth::design::{Design, ObserverDesign};
use lda_synth::expr::Expr;
use lda_synth::identify::{Guard, SizeEstimator};
use lda_synth::kernel::{self, Piece, WINDOW};

/// Why an observer design cannot be run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ObserverError {
    /// An expression of the design does not parse.
    #[error("observer {fault}: `{expr}` does not parse: {message}")]
    Parse {
        /// Fault name.
        fault: String,
        /// The expression.
        expr: String,
        /// Parser message.
        message: String,
    },
    /// An expression uses a name the observer does not have (an unmeasured state).
    #[error("observer {fault}: `{expr}` uses `{name}`, which the observer does not have")]
    Unknown {
        /// Fault name.
        fault: String,
        /// The expression.
        expr: String,
        /// The name.
        name: String,
    },
    /// The design has no feedback (no poles or gains).
    #[error("observer {0}: no feedback design (give `poles` or `gains`)")]
    NoFeedback(String),
}

/// Which observer to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Variant {
    /// With the Φ̇x correction.
    Exact,
    /// Without it (the paper's observer).
    Frozen,
}

/// One sample's output.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Estimate {
    /// Residual r = N y − x*₁.
    pub residual: f64,
    /// The additive fault d̂.
    pub additive: f64,
    /// The physical size (held while unexcited).
    pub size: f64,
    /// Whether the size was computed at this sample.
    pub excited: bool,
}

/// What the observer is given at one sample.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// Time.
    pub t: f64,
    /// Outputs y, in the design's order.
    pub y: Vec<f64>,
    /// Inputs u held from this sample on.
    pub u: Vec<f64>,
    /// Signals ρ, in the design's order.
    pub signals: Vec<f64>,
}

/// A k-row block of programs.
type Rows = Vec<Vec<Program>>;

/// A compiled observer with its state.
#[derive(Debug, Clone)]
pub struct RuntimeObserver {
    fault: String,
    variant: Variant,
    substeps: usize,
    values: Vec<f64>,
    at: Layout,
    derived: Vec<(usize, Program)>,
    n: Vec<Program>,
    phi: Rows,
    mstar: Rows,
    gstar: Rows,
    bstar: Vec<Program>,
    px: Rows,
    py: Rows,
    kp: Vec<f64>,
    ki: Vec<f64>,
    integral: bool,
    t_gain: f64,
    /// Coefficients of P(s), constant term first.
    poly: Vec<f64>,
    fv: Program,
    regressor: Program,
    excitation: Program,
    estimator: SizeEstimator,
    /// x*, then z, then the regressor filter state (ψ_f and its derivatives).
    s: Vec<f64>,
    /// RK4 scratch: five vectors of the state's length.
    work: Vec<f64>,
    window: std::collections::VecDeque<Sample>,
}

/// Slot offsets of the groups of names.
#[derive(Debug, Clone, Copy)]
struct Layout {
    signals: usize,
    outputs: usize,
    inputs: usize,
    xs: usize,
    states: usize,
}

struct Compiler<'a> {
    fault: &'a str,
    slots: Slots,
}

impl Compiler<'_> {
    fn parse(&self, s: &str) -> Result<Expr, ObserverError> {
        Expr::parse(s).map_err(|e| ObserverError::Parse {
            fault: self.fault.into(),
            expr: s.into(),
            message: e.message,
        })
    }

    fn one(&self, s: &str) -> Result<Program, ObserverError> {
        let e = self.parse(s)?;
        compile(&e, &self.slots).map_err(|u| ObserverError::Unknown {
            fault: self.fault.into(),
            expr: s.into(),
            name: u.name,
        })
    }

    fn rows(&self, rows: &[Vec<String>]) -> Result<Rows, ObserverError> {
        rows.iter()
            .map(|r| r.iter().map(|s| self.one(s)).collect())
            .collect()
    }
}

/// P(s) of the closed loop, constant term first: $1 + T_v s + \dots + T_0 s^{v+1}$, or
/// $1 + s/T$.
fn closed_loop_polynomial(integral: bool, t: &[f64]) -> Vec<f64> {
    if integral {
        std::iter::once(1.0)
            .chain(t.iter().rev().copied())
            .collect()
    } else {
        vec![1.0, 1.0 / t.first().copied().unwrap_or(f64::NAN)]
    }
}

impl RuntimeObserver {
    /// Compile observer `index` of `design`; `substeps` RK4 steps per sample interval (≥ 1).
    pub fn new(
        design: &Design,
        index: usize,
        variant: Variant,
        substeps: usize,
    ) -> Result<RuntimeObserver, ObserverError> {
        let od: &ObserverDesign = &design.observers[index];
        let fb = od
            .feedback
            .as_ref()
            .ok_or_else(|| ObserverError::NoFeedback(od.fault.clone()))?;
        let (mut slots, at) = layout(design, od.order);
        for name in design.expressions.keys().chain(design.rates.keys()) {
            slots.add(name);
        }
        let c = Compiler {
            fault: &od.fault,
            slots,
        };
        let derived = derived(&c, design)?;
        let mut values = vec![0.0; c.slots.len()];
        for (name, v) in &design.parameters {
            if let Some(i) = c.slots.get(name) {
                values[i] = *v;
            }
        }
        let empty = |k: usize, m: usize| vec![vec!["0".to_string(); m]; k];
        let (px, py) = if od.correction.px.is_empty() {
            (
                empty(od.order, od.order),
                empty(od.order, design.outputs.len()),
            )
        } else {
            (od.correction.px.clone(), od.correction.py.clone())
        };
        let integral = fb.scheme == "integral";
        let poly = closed_loop_polynomial(integral, &fb.T);
        let law = &od.identification;
        Ok(RuntimeObserver {
            fault: od.fault.clone(),
            variant,
            substeps: substeps.max(1),
            at,
            derived,
            n: od.N.iter().map(|s| c.one(s)).collect::<Result<_, _>>()?,
            phi: c.rows(&od.Phi)?,
            mstar: c.rows(&od.Mstar)?,
            gstar: c.rows(&od.Gstar)?,
            bstar: od
                .Bstar
                .iter()
                .map(|s| c.one(s))
                .collect::<Result<_, _>>()?,
            px: c.rows(&px)?,
            py: c.rows(&py)?,
            kp: fb.feedback.iter().map(|r| r[0]).collect(),
            ki: fb.feedback.iter().map(|r| r[1]).collect(),
            integral,
            t_gain: fb.T.first().copied().unwrap_or(f64::NAN),
            s: vec![0.0; od.order + poly.len()],
            work: vec![0.0; 5 * (od.order + poly.len())],
            poly,
            fv: c.one(&od.fv)?,
            regressor: c.one(&law.regressor)?,
            excitation: c.one(&law.excitation)?,
            estimator: SizeEstimator::new(Guard {
                min_excitation: law.min_excitation,
                hold_s: law.hold_s,
            }),
            window: std::collections::VecDeque::new(),
            values,
        })
    }

    /// Fault name.
    pub fn fault(&self) -> &str {
        &self.fault
    }

    /// Variant.
    pub fn variant(&self) -> Variant {
        self.variant
    }

    /// The observer state x*.
    pub fn state(&self) -> &[f64] {
        &self.s[..self.k()]
    }

    /// The integral z = ∫r.
    pub fn integral(&self) -> f64 {
        self.s[self.k()]
    }

    fn k(&self) -> usize {
        self.phi.len()
    }

    /// Start at the first sample with $x^* = \Phi(\rho_0) x_0$, z = 0 and the regressor filter
    /// at rest on ψ(0): the matched initial values the paper assumes (section 4), from the
    /// simulation's known initial state `x0`.
    pub fn init(&mut self, first: &Sample, x0: &[f64]) {
        self.load(first, &first.y, &first.signals);
        let states = self.at.states;
        for (j, x) in x0.iter().enumerate() {
            self.values[states + j] = *x;
        }
        self.refresh();
        let k = self.k();
        for i in 0..k {
            let v = &self.values;
            self.s[i] = self.phi[i].iter().zip(x0).map(|(e, x)| e.eval(v) * x).sum();
        }
        self.sync_xs();
        self.refresh();
        self.s[k..].iter_mut().for_each(|q| *q = 0.0);
        self.s[k + 1] = self.regressor.eval(&self.values);
        self.window.clear();
        self.window.push_back(first.clone());
    }

    /// Take the next sample; returns the latest estimate available: that of the sample
    /// `LATENCY` before, whose interval can be integrated once the samples around it are known.
    pub fn step(&mut self, sample: &Sample) -> Option<Estimate> {
        self.window.push_back(sample.clone());
        let Some(i) = kernel::interval(self.window.len()) else {
            return Some(self.estimate_at(0));
        };
        self.integrate(i);
        let e = self.estimate_at(i + 1);
        if self.window.len() == WINDOW {
            self.window.pop_front();
        }
        Some(e)
    }

    /// The estimate with the state at window sample `i`.
    fn estimate_at(&mut self, i: usize) -> Estimate {
        let sample = self.window[i].clone();
        self.load(&sample, &sample.y, &sample.signals);
        self.sync_xs();
        self.refresh();
        let k = self.k();
        let r = self.residual(&sample.y, self.s[0]);
        let fv = self.fv.eval(&self.values);
        let additive = kernel::additive(self.integral, self.t_gain, fv, r, self.s[k]);
        let psi = self.regressor.eval(&self.values);
        let psi_f = self.s[k + 1];
        let exc = kernel::gate(self.excitation.eval(&self.values), psi, psi_f);
        let est = self.estimator.update(sample.t, additive, psi_f, exc);
        Estimate {
            residual: r,
            additive,
            size: est.size,
            excited: est.excited,
        }
    }

    fn residual(&self, y: &[f64], x1: f64) -> f64 {
        let ny: f64 = self
            .n
            .iter()
            .zip(y)
            .map(|(e, y)| e.eval(&self.values) * y)
            .sum();
        ny - x1
    }

    /// RK4 over window interval [i, i+1] in `substeps` steps; y and ρ from the cubic
    /// chosen per channel (ENO), u held from sample i.
    fn integrate(&mut self, i: usize) {
        let ts: Vec<f64> = self.window.iter().map(|smp| smp.t).collect();
        let ys = channels(&self.window, |smp| &smp.y);
        let rhos = channels(&self.window, |smp| &smp.signals);
        let pieces = |chs: &[Vec<f64>]| -> Vec<Piece> {
            chs.iter().map(|v| kernel::piece(&ts, v, i)).collect()
        };
        let (yp, rp) = (pieces(&ys), pieces(&rhos));
        let basis = kernel::Basis::new(&ts, i);
        let (mut y, mut rho) = (vec![0.0; ys.len()], vec![0.0; rhos.len()]);
        let u = self.window[i].u.clone();
        let (mut s, mut work) = (std::mem::take(&mut self.s), std::mem::take(&mut self.work));
        kernel::rk4(
            &mut s,
            &mut work,
            ts[i],
            ts[i + 1],
            self.substeps,
            |tau, state, out| {
                let x = basis.nodes(tau);
                for ((o, p), v) in y.iter_mut().zip(&yp).zip(&ys) {
                    *o = basis.value(*p, &x, tau, v);
                }
                for ((o, p), v) in rho.iter_mut().zip(&rp).zip(&rhos) {
                    *o = basis.value(*p, &x, tau, v);
                }
                self.values[self.at.inputs..self.at.inputs + u.len()].copy_from_slice(&u);
                self.load_yr(&y, &rho);
                self.set_xs(state);
                self.refresh();
                self.rate(state, &y, &u, out);
            },
        );
        self.s = s;
        self.work = work;
    }

    /// d/dt of (x*, z, ψ_f…) with the current values loaded.
    fn rate(&self, state: &[f64], y: &[f64], u: &[f64], out: &mut [f64]) {
        let k = self.k();
        let v = &self.values;
        let dot = |row: &[Program], w: &[f64]| -> f64 {
            row.iter().zip(w).map(|(e, w)| e.eval(v) * w).sum()
        };
        let xs = &state[..k];
        let z = state[k];
        let r = self.residual(y, state[0]);
        for i in 0..k {
            let mut d = if i + 1 < k { xs[i + 1] } else { 0.0 };
            d += dot(&self.gstar[i], u) + self.bstar[i].eval(v) + dot(&self.mstar[i], y);
            if self.variant == Variant::Exact {
                d += dot(&self.px[i], xs) + dot(&self.py[i], y);
            }
            out[i] = d + self.kp[i] * r + self.ki[i] * z;
        }
        out[k] = r;
        // ψ_f = ψ/P(s) in controllable form: q = (ψ_f, ψ_f', …), P(s) = Σ c_j s^j.
        let q = &state[k + 1..];
        let c = &self.poly;
        let m = q.len();
        for j in 0..m - 1 {
            out[k + 1 + j] = q[j + 1];
        }
        let psi = self.regressor.eval(v);
        let lower: f64 = (0..m).map(|j| c[j] * q[j]).sum();
        out[k + m] = (psi - lower) / c[m];
    }

    fn load(&mut self, s: &Sample, y: &[f64], rho: &[f64]) {
        let at = self.at;
        self.values[at.inputs..at.inputs + s.u.len()].copy_from_slice(&s.u);
        self.load_yr(y, rho);
    }

    fn load_yr(&mut self, y: &[f64], rho: &[f64]) {
        let at = self.at;
        self.values[at.signals..at.signals + rho.len()].copy_from_slice(rho);
        self.values[at.outputs..at.outputs + y.len()].copy_from_slice(y);
    }

    fn sync_xs(&mut self) {
        let (at, k) = (self.at.xs, self.k());
        self.values[at..at + k].copy_from_slice(&self.s[..k]);
    }

    fn set_xs(&mut self, state: &[f64]) {
        let (at, k) = (self.at.xs, self.k());
        self.values[at..at + k].copy_from_slice(&state[..k]);
    }

    /// Named expressions and rates, in order.
    fn refresh(&mut self) {
        for (slot, p) in &self.derived {
            self.values[*slot] = p.eval(&self.values);
        }
    }
}

/// The window's values channel by channel.
fn channels(
    win: &std::collections::VecDeque<Sample>,
    get: impl Fn(&Sample) -> &Vec<f64>,
) -> Vec<Vec<f64>> {
    let m = win.front().map_or(0, |smp| get(smp).len());
    (0..m)
        .map(|c| win.iter().map(|smp| get(smp)[c]).collect())
        .collect()
}

/// Slots: parameters, signals, outputs, inputs, xs1…xsk, the states (for `init` only).
fn layout(d: &Design, k: usize) -> (Slots, Layout) {
    let mut s = Slots::new();
    for n in d.parameters.keys() {
        s.add(n);
    }
    let signals = s.len();
    for n in &d.signals {
        s.add(n);
    }
    let outputs = s.len();
    for n in &d.outputs {
        s.add(n);
    }
    let inputs = s.len();
    for n in &d.inputs {
        s.add(n);
    }
    let xs = s.len();
    for i in 0..k {
        s.add(&format!("xs{}", i + 1));
    }
    let states = s.len();
    for n in &d.states {
        s.add(n);
    }
    (
        s,
        Layout {
            signals,
            outputs,
            inputs,
            xs,
            states,
        },
    )
}

/// The named expressions and rates the observer can evaluate; those that need an unmeasured
/// state are skipped (the design has inlined them where they are needed).
fn derived(c: &Compiler, d: &Design) -> Result<Vec<(usize, Program)>, ObserverError> {
    let mut out = Vec::new();
    let states: Vec<&String> = d.states.iter().filter(|s| !d.outputs.contains(s)).collect();
    for (name, src) in d.expressions.iter().chain(&d.rates) {
        let e = c.parse(src)?;
        if e.names().iter().any(|n| states.contains(&n)) {
            continue;
        }
        if let (Ok(p), Some(slot)) = (compile(&e, &c.slots), c.slots.get(name)) {
            out.push((slot, p));
        }
    }
    Ok(out)
}
