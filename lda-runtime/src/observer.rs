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
use lda_synth::identify::{Additive, Guard, SizeEstimator};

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
        self.set_xs();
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
        let n = self.window.len();
        if n < LATENCY + 2 {
            let e = self.estimate_at(0);
            return Some(e);
        }
        self.integrate(n - LATENCY - 2);
        let e = self.estimate_at(n - LATENCY - 1);
        if n == WINDOW {
            self.window.pop_front();
        }
        Some(e)
    }

    /// The estimate with the state at window sample `i`.
    fn estimate_at(&mut self, i: usize) -> Estimate {
        let sample = self.window[i].clone();
        self.load(&sample, &sample.y, &sample.signals);
        self.set_xs();
        self.refresh();
        let k = self.k();
        let r = self.residual(&sample.y);
        let fv = self.fv.eval(&self.values);
        let law = Additive::new(self.integral, &[self.t_gain], fv);
        let additive = law.map_or(f64::NAN, |l| l.estimate(r, self.s[k]));
        let psi = self.regressor.eval(&self.values);
        let psi_f = self.s[k + 1];
        let exc = self.excitation.eval(&self.values);
        // Held also while the filtered regressor is far from the regressor itself.
        let exc = if psi_f.abs() >= 0.5 * psi.abs() {
            exc
        } else {
            0.0
        };
        let est = self.estimator.update(sample.t, additive, psi_f, exc);
        Estimate {
            residual: r,
            additive,
            size: est.size,
            excited: est.excited,
        }
    }

    fn residual(&self, y: &[f64]) -> f64 {
        let ny: f64 = self
            .n
            .iter()
            .zip(y)
            .map(|(e, y)| e.eval(&self.values) * y)
            .sum();
        ny - self.s[0]
    }

    /// RK4 over window interval [i, i+1] in `substeps` steps; y and ρ from the cubic
    /// chosen per channel (ENO), u held from sample i.
    fn integrate(&mut self, i: usize) {
        let win: Vec<Sample> = self.window.iter().cloned().collect();
        let (t0, t1) = (win[i].t, win[i + 1].t);
        let h = (t1 - t0) / self.substeps as f64;
        let mut s = self.s.clone();
        let len = s.len();
        let ys = Interpolant::new(&win, i, |smp| &smp.y);
        let rhos = Interpolant::new(&win, i, |smp| &smp.signals);
        let mut y = vec![0.0; win[i].y.len()];
        let mut rho = vec![0.0; win[i].signals.len()];
        let u = win[i].u.clone();
        let mut f = |obs: &mut Self, tau: f64, state: &[f64], out: &mut [f64]| {
            ys.at(&win, tau, |smp| &smp.y, &mut y);
            rhos.at(&win, tau, |smp| &smp.signals, &mut rho);
            obs.values[obs.at.inputs..obs.at.inputs + u.len()].copy_from_slice(&u);
            obs.load_yr(&y, &rho);
            obs.s.copy_from_slice(state);
            obs.set_xs();
            obs.refresh();
            obs.rate(&y, &u, out);
        };
        let mut k1 = vec![0.0; len];
        let (mut k2, mut k3, mut k4, mut tmp) = (k1.clone(), k1.clone(), k1.clone(), k1.clone());
        for step in 0..self.substeps {
            let t = t0 + step as f64 * h;
            f(self, t, &s, &mut k1);
            axpy(&s, &k1, h / 2.0, &mut tmp);
            f(self, t + h / 2.0, &tmp, &mut k2);
            axpy(&s, &k2, h / 2.0, &mut tmp);
            f(self, t + h / 2.0, &tmp, &mut k3);
            axpy(&s, &k3, h, &mut tmp);
            f(self, t + h, &tmp, &mut k4);
            for j in 0..len {
                s[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
            }
        }
        self.s = s;
    }

    /// d/dt of (x*, z, ψ_f…) with the current values loaded.
    fn rate(&self, y: &[f64], u: &[f64], out: &mut [f64]) {
        let k = self.k();
        let v = &self.values;
        let dot = |row: &[Program], w: &[f64]| -> f64 {
            row.iter().zip(w).map(|(e, w)| e.eval(v) * w).sum()
        };
        let xs = &self.s[..k];
        let z = self.s[k];
        let r = self.residual(y);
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
        let q = &self.s[k + 1..];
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

    fn set_xs(&mut self) {
        let (at, k) = (self.at.xs, self.k());
        self.values[at..at + k].copy_from_slice(&self.s[..k]);
    }

    /// Named expressions and rates, in order.
    fn refresh(&mut self) {
        for (slot, p) in &self.derived {
            self.values[*slot] = p.eval(&self.values);
        }
    }
}

/// Samples the observer waits for beyond the interval it integrates.
const LATENCY: usize = 3;

/// Samples kept: three before the interval, its two ends, and `LATENCY` after.
const WINDOW: usize = 5 + LATENCY;

/// How one channel is interpolated on one interval.
#[derive(Debug, Clone, Copy)]
enum Piece {
    /// The cubic (or lower, while few samples are known) through `len` samples from `start`.
    Poly { start: usize, len: usize },
    /// A kink inside the interval at `tau`: the cubic through the four samples on the left
    /// before it, the one through the four on the right after it.
    Split { left: usize, right: usize, tau: f64 },
}

/// Per channel, the interpolation of one interval. Essentially non-oscillatory (ENO) with
/// subcell resolution: among the 4-sample stencils that contain the interval the one with
/// the smallest third difference is used, so that a kink of a measured speed at a sample
/// (a fault switching) lies at a stencil's edge. Where every such stencil is much rougher
/// than the stencils just left and right of the interval, the kink is inside it (Coulomb
/// friction at a reversal, the end of a stick): it is located where the left and right
/// cubics meet, and each side uses its own. The integral then keeps its order across kinks
/// instead of losing it to O(Δt²) per kink, which O1's open-loop row would accumulate.
struct Interpolant {
    pieces: Vec<Piece>,
}

/// Lagrange polynomial through `pts` (times, values) at `tau`.
fn lagrange(ts: &[f64], vs: &[f64], tau: f64) -> f64 {
    (0..ts.len())
        .map(|a| {
            let w: f64 = (0..ts.len())
                .filter(|b| *b != a)
                .map(|b| (tau - ts[b]) / (ts[a] - ts[b]))
                .product();
            w * vs[a]
        })
        .sum()
}

impl Interpolant {
    fn new(win: &[Sample], i: usize, get: impl Fn(&Sample) -> &Vec<f64>) -> Interpolant {
        let channels = get(&win[i]).len();
        let n = win.len();
        if n < 4 {
            return Interpolant {
                pieces: vec![Piece::Poly { start: 0, len: n }; channels],
            };
        }
        let pieces = (0..channels)
            .map(|c| {
                let v = |j: usize| get(&win[j])[c];
                let third = |s: usize| (v(s + 3) - 3.0 * v(s + 2) + 3.0 * v(s + 1) - v(s)).abs();
                let candidates = (i.saturating_sub(2)..=i).filter(|&s| s + 3 < n);
                let best = candidates
                    .min_by(|a, b| third(*a).total_cmp(&third(*b)))
                    .unwrap_or(n - 4);
                Self::split(win, i, &v, third(best), &third).unwrap_or(Piece::Poly {
                    start: best,
                    len: 4,
                })
            })
            .collect();
        Interpolant { pieces }
    }

    /// A kink inside interval i, if the stencils around it say so and it can be located.
    fn split(
        win: &[Sample],
        i: usize,
        v: &dyn Fn(usize) -> f64,
        inner: f64,
        third: &dyn Fn(usize) -> f64,
    ) -> Option<Piece> {
        if i < 3 || i + 4 >= win.len() {
            return None;
        }
        let (left, right) = (i - 3, i + 1);
        let outer = third(left).max(third(right));
        let scale = (left..right + 4).map(|j| v(j).abs()).fold(0.0, f64::max);
        if !(inner > 8.0 * outer && inner > 1e-12 * scale) {
            return None;
        }
        let ts = |s: usize| [win[s].t, win[s + 1].t, win[s + 2].t, win[s + 3].t];
        let vs = |s: usize| [v(s), v(s + 1), v(s + 2), v(s + 3)];
        let (tl, vl, tr, vr) = (ts(left), vs(left), ts(right), vs(right));
        let gap = |tau: f64| lagrange(&tl, &vl, tau) - lagrange(&tr, &vr, tau);
        let (mut a, mut b) = (win[i].t, win[i + 1].t);
        let (ga, gb) = (gap(a), gap(b));
        if ga * gb >= 0.0 || ga.is_nan() || gb.is_nan() {
            return None;
        }
        for _ in 0..60 {
            let m = 0.5 * (a + b);
            if gap(m) * ga > 0.0 {
                a = m;
            } else {
                b = m;
            }
        }
        Some(Piece::Split {
            left,
            right,
            tau: 0.5 * (a + b),
        })
    }

    /// Every channel at `tau`.
    fn at(&self, win: &[Sample], tau: f64, get: impl Fn(&Sample) -> &Vec<f64>, out: &mut [f64]) {
        for (c, (o, piece)) in out.iter_mut().zip(&self.pieces).enumerate() {
            let (start, len) = match *piece {
                Piece::Poly { start, len } => (start, len),
                Piece::Split {
                    left,
                    right,
                    tau: k,
                } => (if tau < k { left } else { right }, 4),
            };
            let (mut ts, mut vs) = ([0.0; 4], [0.0; 4]);
            for (j, smp) in win[start..start + len].iter().enumerate() {
                ts[j] = smp.t;
                vs[j] = get(smp)[c];
            }
            *o = lagrange(&ts[..len], &vs[..len], tau);
        }
    }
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

fn axpy(x: &[f64], d: &[f64], h: f64, out: &mut [f64]) {
    for ((o, a), b) in out.iter_mut().zip(x).zip(d) {
        *o = a + h * b;
    }
}
