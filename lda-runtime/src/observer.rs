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
//! The identification law is the kernel's ([`lda_kernel::law`]): the regressor passes through
//! the closed loop's own $1/P(s)$ before the guarded division, exactly as in generated code,
//! which evaluates every expression in the same order and so agrees with this runtime bit
//! for bit.

use crate::eval::{compile, load, Derived, Program, Slots};
use lda_kernel::law::{additive, filter_rate, gate};
use lda_kernel::window::interval;
use lda_kernel::{Estimate, Estimator, ObserverBank, Piece, Shape, ShapeError, Window, WINDOW};
use lda_synth::design::{Design, ObserverDesign};
use lda_synth::expr::Expr;
use lda_synth::identify::Source;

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
    /// The design has no feedback (no poles or gains).
    #[error("observer {0}: no feedback design (give `poles` or `gains`)")]
    NoFeedback(String),
}

/// Which observers to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Variant {
    /// With the Φ̇x correction.
    Exact,
    /// Without it (the paper's observer).
    Frozen,
}

impl Variant {
    /// The name in files: `exact`, `frozen`.
    pub fn name(self) -> &'static str {
        match self {
            Variant::Exact => "exact",
            Variant::Frozen => "frozen",
        }
    }
}

impl std::fmt::Display for Variant {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A k-row block of programs.
type Rows = Vec<Vec<Program>>;

/// One observer compiled against the bank's slots.
#[derive(Debug, Clone)]
struct Compiled {
    /// Its first entry in the bank's state (x*, z, ψ_f, …).
    offset: usize,
    k: usize,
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
    /// P(s) of the closed loop, constant term first.
    poly: Vec<f64>,
    fv: Program,
    regressor: Program,
    excitation: Program,
    est: Estimator<f64>,
}

/// Where the groups of names are in the value table.
#[derive(Debug, Clone)]
struct Layout {
    outputs: Vec<usize>,
    inputs: Vec<usize>,
    signals: Vec<usize>,
    xs: Vec<usize>,
}

/// The observers of one design, compiled, on one shared window.
#[derive(Debug, Clone)]
pub struct RuntimeBank {
    faults: Vec<String>,
    exact: bool,
    substeps: usize,
    shape: Shape,
    at: Layout,
    derived: Derived,
    observers: Vec<Compiled>,
    win: Window<f64, Vec<[f64; WINDOW]>>,
    /// Every slot's value: parameters, then what the current time gives.
    values: Vec<f64>,
    /// All observers' states, one after the other.
    s: Vec<f64>,
    /// RK4 scratch: five times the state.
    work: Vec<f64>,
}

struct Compiler<'a> {
    fault: &'a str,
    slots: &'a Slots,
}

impl Compiler<'_> {
    fn one(&self, e: &Expr) -> Result<Program, ObserverError> {
        compile(e, self.slots).map_err(|u| ObserverError::Unknown {
            fault: self.fault.into(),
            expr: e.clone(),
            name: u.name,
        })
    }

    fn row(&self, row: &[Expr]) -> Result<Vec<Program>, ObserverError> {
        row.iter().map(|e| self.one(e)).collect()
    }

    fn rows(&self, rows: &[Vec<Expr>]) -> Result<Rows, ObserverError> {
        rows.iter().map(|r| self.row(r)).collect()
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
        let mut slots = Slots::new();
        for n in design.parameters.keys() {
            slots.add(n);
        }
        let k_max = design.observers.iter().map(|o| o.order).max().unwrap_or(0);
        let xs: Vec<String> = (1..=k_max).map(|i| format!("xs{i}")).collect();
        let at = Layout {
            signals: slots.add_all(design.signals.iter().map(String::as_str)),
            outputs: slots.add_all(design.outputs.iter().map(String::as_str)),
            inputs: slots.add_all(design.inputs.iter().map(String::as_str)),
            xs: slots.add_all(xs.iter().map(String::as_str)),
        };
        let derived = Derived::new(design.derived(), &mut slots);
        let mut values = vec![0.0; slots.len()];
        for (name, v) in &design.parameters {
            if let Some(i) = slots.get(name) {
                values[i] = *v;
            }
        }
        let exact = variant == Variant::Exact;
        let mut offset = 0;
        let mut observers = Vec::new();
        for od in &design.observers {
            let c = compiled(od, design, &slots, exact, offset)?;
            offset += c.k + c.poly.len();
            observers.push(c);
        }
        let shape = Shape {
            outputs: design.outputs.len(),
            inputs: design.inputs.len(),
            signals: design.signals.len(),
            states: design.states.len(),
            observers: observers.len(),
        };
        let zeros = |n: usize| vec![0.0; n];
        let mut bank = RuntimeBank {
            faults: design.observers.iter().map(|o| o.fault.clone()).collect(),
            exact,
            substeps: substeps.max(1),
            win: Window::new(
                0.0,
                &zeros(shape.outputs),
                &zeros(shape.inputs),
                &zeros(shape.signals),
            ),
            shape,
            at,
            derived,
            observers,
            values,
            s: zeros(offset),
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

    /// Observer `i`'s residual integral z = ∫r (NaN for no such observer).
    pub fn integral(&self, i: usize) -> f64 {
        self.observers
            .get(i)
            .and_then(|o| self.s.get(o.offset + o.k))
            .copied()
            .unwrap_or(f64::NAN)
    }

    /// Load window sample `j` (y, u, ρ) and the named expressions of it.
    fn load_sample(&mut self, j: usize) {
        let (w, at) = (&self.win, &self.at);
        for (c, &s) in at.outputs.iter().enumerate() {
            self.values[s] = w.y(c, j);
        }
        for (c, &s) in at.inputs.iter().enumerate() {
            self.values[s] = w.u(c, j);
        }
        for (c, &s) in at.signals.iter().enumerate() {
            self.values[s] = w.rho(c, j);
        }
        self.derived.refresh(&mut self.values);
    }

    /// x* = Φ(ρ₀)x₀, z = 0 and the regressor filters at rest on ψ(0), at window sample 0.
    fn start(&mut self, x0: &[f64]) {
        self.load_sample(0);
        self.s.iter_mut().for_each(|v| *v = 0.0);
        for o in &mut self.observers {
            let v = &mut self.values;
            for i in 0..o.k {
                self.s[o.offset + i] = o.phi[i].iter().zip(x0).map(|(e, x)| e.eval(v) * x).sum();
            }
            load(v, &self.at.xs, &self.s[o.offset..o.offset + o.k]);
            self.s[o.offset + o.k + 1] = o.regressor.eval(v);
        }
    }

    /// RK4 over window interval [i, i+1]: y and ρ by their pieces, u held from sample i.
    fn integrate(&mut self, i: usize) {
        let used = vec![true; self.shape.outputs + self.shape.signals];
        let p = self.win.pieces::<Vec<Piece<f64>>>(i, &used);
        let (ny, nr) = (self.shape.outputs, self.shape.signals);
        let (mut y, mut rho) = (vec![0.0; ny], vec![0.0; nr]);
        let u: Vec<f64> = (0..self.shape.inputs).map(|c| self.win.u(c, i)).collect();
        let (t0, t1) = (self.win.t(i), self.win.t(i + 1));
        let (mut s, mut work) = (std::mem::take(&mut self.s), std::mem::take(&mut self.work));
        let (win, at, derived, exact) = (&self.win, &self.at, &self.derived, self.exact);
        let values = &mut self.values;
        let observers = &self.observers;
        lda_kernel::rk4::rk4(
            &mut s,
            &mut work,
            t0,
            t1,
            self.substeps,
            |tau, state, out| {
                let x = p.nodes(tau);
                for (c, v) in y.iter_mut().enumerate() {
                    *v = win.y_at(&p, &x, c, tau);
                }
                for (c, v) in rho.iter_mut().enumerate() {
                    *v = win.rho_at(&p, &x, c, tau);
                }
                load(values, &at.inputs, &u);
                load(values, &at.signals, &rho);
                load(values, &at.outputs, &y);
                derived.refresh(values);
                for o in observers {
                    let range = o.offset..o.offset + o.k + o.poly.len();
                    load(values, &at.xs, &state[o.offset..o.offset + o.k]);
                    o.rate(
                        values,
                        &state[range.clone()],
                        &y,
                        &u,
                        exact,
                        &mut out[range],
                    );
                }
            },
        );
        self.s = s;
        self.work = work;
    }

    /// Every observer's estimate with the state at window sample `j`.
    fn estimate(&mut self, j: usize, out: &mut [Estimate<f64>]) {
        self.load_sample(j);
        let t = self.win.t(j);
        let y: Vec<f64> = (0..self.shape.outputs).map(|c| self.win.y(c, j)).collect();
        for (o, e) in self.observers.iter_mut().zip(out) {
            let s = &self.s[o.offset..o.offset + o.k + o.poly.len()];
            load(&mut self.values, &self.at.xs, &s[..o.k]);
            *e = o.estimate(&self.values, s, &y, t);
        }
    }
}

/// Observer `od` compiled against `slots`, its state at `offset`.
fn compiled(
    od: &ObserverDesign,
    design: &Design,
    slots: &Slots,
    exact: bool,
    offset: usize,
) -> Result<Compiled, ObserverError> {
    let fb = od
        .feedback
        .as_ref()
        .ok_or_else(|| ObserverError::NoFeedback(od.fault.clone()))?;
    let c = Compiler {
        fault: &od.fault,
        slots,
    };
    let (px, py) = od.correction.terms(exact, od.order, design.outputs.len());
    let law = &od.identification;
    Ok(Compiled {
        offset,
        k: od.order,
        n: c.row(&od.n)?,
        phi: c.rows(&od.phi)?,
        mstar: c.rows(&od.mstar)?,
        gstar: c.rows(&od.gstar)?,
        bstar: c.row(&od.bstar)?,
        px: c.rows(&px)?,
        py: c.rows(&py)?,
        kp: fb.feedback.kp.clone(),
        ki: fb.feedback.ki.clone(),
        integral: law.from == Source::Integral,
        t_gain: fb.gains.first().copied().unwrap_or(f64::NAN),
        poly: fb.polynomial(),
        fv: c.one(&od.fv)?,
        regressor: c.one(&law.regressor)?,
        excitation: c.one(&law.excitation)?,
        est: Estimator::new(law.min_excitation, law.hold_s),
    })
}

impl Compiled {
    fn residual(&self, v: &[f64], y: &[f64], x1: f64) -> f64 {
        let ny: f64 = self.n.iter().zip(y).map(|(e, y)| e.eval(v) * y).sum();
        ny - x1
    }

    /// d/dt of (x*, z, ψ_f…) with the values of one time loaded (x* among them).
    fn rate(&self, v: &[f64], state: &[f64], y: &[f64], u: &[f64], exact: bool, out: &mut [f64]) {
        let k = self.k;
        let dot = |row: &[Program], w: &[f64]| -> f64 {
            row.iter().zip(w).map(|(e, w)| e.eval(v) * w).sum()
        };
        let xs = &state[..k];
        let z = state[k];
        let r = self.residual(v, y, state[0]);
        for i in 0..k {
            let mut d = if i + 1 < k { xs[i + 1] } else { 0.0 };
            d += dot(&self.gstar[i], u) + self.bstar[i].eval(v) + dot(&self.mstar[i], y);
            if exact {
                d += dot(&self.px[i], xs) + dot(&self.py[i], y);
            }
            out[i] = d + self.kp[i] * r + self.ki[i] * z;
        }
        out[k] = r;
        filter_rate(
            &self.poly,
            &state[k + 1..],
            self.regressor.eval(v),
            &mut out[k + 1..],
        );
    }

    /// The estimate with state `s` and the values of its sample at `t` loaded.
    fn estimate(&mut self, v: &[f64], s: &[f64], y: &[f64], t: f64) -> Estimate<f64> {
        let k = self.k;
        let r = self.residual(v, y, s[0]);
        let fv = self.fv.eval(v);
        let d = additive(self.integral, self.t_gain, fv, r, s[k]);
        let psi = self.regressor.eval(v);
        let psi_f = s[k + 1];
        let exc = gate(self.excitation.eval(v), psi, psi_f);
        let (size, excited) = self.est.update(t, d, psi_f, exc);
        Estimate {
            additive: d,
            size,
            residual: r,
            excited,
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
        let j = match interval(self.win.len()) {
            None => 0,
            Some(i) => {
                self.integrate(i);
                i + 1
            }
        };
        self.estimate(j, out);
        Ok(())
    }
}
