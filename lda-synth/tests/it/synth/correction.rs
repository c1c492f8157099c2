//! The Φ̇x correction makes the fault-free error dynamics exact along the section-5 trajectory.
//!
//! A plain RK4 integrates the servo plant (from the model file, through `Model::evaluate`)
//! together with the three observers (from the design's expressions, seeing only y, u and
//! the signals). With e(0) = 0 and no faults, the exact observers must keep r at the
//! integration-error level (and shrink like h⁴ when the step is halved); the frozen-coefficient
//! observer of the paper (no Φ̇x term) drifts, and its residual is reported beside it.

use lda_synth::design::{Design, ObserverDesign};
use lda_synth::lang::expr::Expr;
use lda_synth::synth::correction::CorrectionStatus;
use lda_synth::{Analysis, Model};
use std::collections::HashMap;

type Values = HashMap<String, f64>;

fn eval(e: &Expr, v: &Values) -> f64 {
    e.eval(&|n| v.get(n).copied())
        .unwrap_or_else(|err| panic!("evaluating `{e}`: {err}"))
}

/// One observer of the design.
struct Obs {
    n: Vec<Expr>,
    phi: Vec<Vec<Expr>>,
    mstar: Vec<Vec<Expr>>,
    gstar: Vec<Vec<Expr>>,
    bstar: Vec<Expr>,
    px: Vec<Vec<Expr>>,
    py: Vec<Vec<Expr>>,
}

impl Obs {
    fn new(d: &ObserverDesign) -> Obs {
        Obs {
            n: d.n.clone(),
            phi: d.phi.clone(),
            mstar: d.mstar.clone(),
            gstar: d.gstar.clone(),
            bstar: d.bstar.clone(),
            px: d.correction.px.clone(),
            py: d.correction.py.clone(),
        }
    }

    fn k(&self) -> usize {
        self.phi.len()
    }

    /// ẋ* of eq. 6, plus P_x x* + P_y y when `exact`.
    fn rate(&self, xs: &[f64], v: &Values, y: &[f64], u: &[f64], exact: bool) -> Vec<f64> {
        let k = self.k();
        let dot = |row: &[Expr], w: &[f64]| -> f64 {
            row.iter().zip(w).map(|(e, w)| eval(e, v) * w).sum()
        };
        (0..k)
            .map(|i| {
                let mut d = if i + 1 < k { xs[i + 1] } else { 0.0 };
                d += dot(&self.gstar[i], u) + eval(&self.bstar[i], v) + dot(&self.mstar[i], y);
                if exact && !self.px.is_empty() {
                    d += dot(&self.px[i], xs) + dot(&self.py[i], y);
                }
                d
            })
            .collect()
    }
}

/// The section-5 signals at time t.
fn signals(t: f64) -> [(&'static str, f64); 5] {
    [
        ("q1", (0.2 * t).sin()),
        ("q1_dot", 0.2 * (0.2 * t).cos()),
        ("q3", t.sin()),
        ("q3_dot", t.cos()),
        ("q3_ddot", -t.sin()),
    ]
}

/// The symbols of a design.
struct Symbols<'a> {
    d: &'a Design,
    derived: Vec<(String, Expr)>,
}

impl<'a> Symbols<'a> {
    fn new(d: &'a Design) -> Self {
        let derived = d
            .expressions
            .iter()
            .chain(&d.rates)
            .map(|(n, e)| (n.clone(), e.clone()))
            .collect();
        Symbols { d, derived }
    }

    /// The observer's view: parameters, signals, outputs, named expressions, rates, x*.
    fn values(&self, t: f64, y: &[f64], xs: &[f64]) -> Values {
        let d = self.d;
        let mut v: Values = d.parameters.iter().map(|(k, x)| (k.clone(), *x)).collect();
        v.extend(signals(t).iter().map(|(k, x)| (k.to_string(), *x)));
        v.extend(d.outputs.iter().cloned().zip(y.iter().copied()));
        for (name, e) in &self.derived {
            let x = eval(e, &v);
            v.insert(name.clone(), x);
        }
        for (i, x) in xs.iter().enumerate() {
            v.insert(format!("xs{}", i + 1), *x);
        }
        v
    }
}

/// A position servo for the test only: PD on the joint angle and motor speed, with the
/// external torque fed forward, so that the joint follows sin(0.5t) and reverses its speed.
fn control(vals: &Values, t: f64) -> f64 {
    let p = |n: &str| vals[n];
    let (i_g, r, k_u, k_m) = (p("i_g"), p("R"), p("k_u"), p("k_m"));
    let torque_ff = vals["M_E"] / i_g;
    let err = (0.5 * t).sin() - p("a_g");
    let derr = 0.5 * (0.5 * t).cos() - p("a_m_dot") / i_g;
    (r / (k_u * k_m)) * (torque_ff + 2.0 * err + 0.2 * derr)
}

/// ẋ of the plant from the model file, with u and the evaluated symbols.
fn plant_rate(model: &Model, x: &[f64], t: f64) -> (Vec<f64>, f64, Values) {
    let mut point = model.default_point();
    for (s, v) in model.states.iter().zip(x) {
        point.set(&s.name, *v).expect("state");
    }
    for (n, v) in signals(t) {
        point.set(n, v).expect("signal");
    }
    let ev = model.evaluate(&point).expect("plant evaluates");
    let vals: Values = ev.values.iter().map(|(k, v)| (k.clone(), *v)).collect();
    let u = control(&vals, t);
    let dx = (0..model.n())
        .map(|i| {
            let fx: f64 = (0..model.n()).map(|j| ev.f[(i, j)] * x[j]).sum();
            fx + ev.g[(i, 0)] * u + eval(&model.b[i].expr, &vals)
        })
        .collect();
    (dx, u, vals)
}

struct Run {
    /// max |r| of each observer over the run.
    max_r: Vec<f64>,
    /// max |x*| of each observer over the run (the scale of its rounding).
    max_xs: Vec<f64>,
    /// RK4 steps taken.
    steps: usize,
}

/// RK4 of plant + observers over [0, t_end] with step h; e(0) = 0.
fn simulate(model: &Model, d: &Design, h: f64, t_end: f64, exact: bool) -> Run {
    let obs: Vec<Obs> = d.observers.iter().map(Obs::new).collect();
    let symbols = Symbols::new(d);
    let n = model.n();
    let outputs = |x: &[f64]| -> Vec<f64> {
        (0..model.p())
            .map(|i| (0..n).map(|j| model.c[(i, j)] * x[j]).sum())
            .collect()
    };
    let mut x: Vec<f64> = model.states.iter().map(|s| s.value).collect();
    x[1] = 0.5; // a_g_dot = 0.5 cos 0: the reference speed at t = 0
    x[0] = 0.0;
    x[2] = 0.0;
    x[3] = 0.5
        * model
            .parameters
            .iter()
            .find(|q| q.name == "i_g")
            .map_or(1.0, |q| q.value);
    // x*(0) = Φ(0) x(0): matched initial values.
    let y0 = outputs(&x);
    let v0 = symbols.values(0.0, &y0, &[]);
    let mut state = x.clone();
    for o in &obs {
        state.extend(o.phi.iter().map(|row| {
            row.iter()
                .zip(&x)
                .map(|(e, xj)| eval(e, &v0) * xj)
                .sum::<f64>()
        }));
    }
    let rate = |t: f64, s: &[f64]| -> Vec<f64> {
        let (mut out, u, _) = plant_rate(model, &s[..n], t);
        let y = outputs(&s[..n]);
        let mut at = n;
        for o in &obs {
            let xs = &s[at..at + o.k()];
            let v = symbols.values(t, &y, xs);
            out.extend(o.rate(xs, &v, &y, &[u], exact));
            at += o.k();
        }
        out
    };
    let mut max_r = vec![0.0f64; obs.len()];
    let mut max_xs = vec![0.0f64; obs.len()];
    let steps = (t_end / h).round() as usize;
    let mut t = 0.0;
    for step in 0..steps {
        let k1 = rate(t, &state);
        let add = |a: &[f64], b: &[f64], c: f64| -> Vec<f64> {
            a.iter().zip(b).map(|(x, y)| x + c * y).collect()
        };
        let k2 = rate(t + h / 2.0, &add(&state, &k1, h / 2.0));
        let k3 = rate(t + h / 2.0, &add(&state, &k2, h / 2.0));
        let k4 = rate(t + h, &add(&state, &k3, h));
        for i in 0..state.len() {
            state[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        t = (step + 1) as f64 * h;
        let y = outputs(&state[..n]);
        let v = symbols.values(t, &y, &[]);
        let mut at = n;
        for (j, o) in obs.iter().enumerate() {
            let ny: f64 = o.n.iter().zip(&y).map(|(e, yi)| eval(e, &v) * yi).sum();
            let r = ny - state[at];
            max_r[j] = max_r[j].max(r.abs());
            let xs = state[at..at + o.k()]
                .iter()
                .fold(0.0f64, |m, v| m.max(v.abs()));
            max_xs[j] = max_xs[j].max(xs);
            at += o.k();
        }
        assert!(state.iter().all(|s| s.is_finite()), "diverged at t = {t}");
    }
    Run {
        max_r,
        max_xs,
        steps,
    }
}

#[test]
fn correction_makes_fault_free_residuals_exact() {
    let model = crate::common::servo();
    let d = Design::new(&Analysis::of(&model).expect("analysis")).expect("design");
    assert_eq!(d.observers.len(), 3);
    assert_eq!(d.observers[0].correction.status, CorrectionStatus::Exact);
    let (t_end, h) = (4.0, 2e-4);
    let exact = simulate(&model, &d, h, t_end, true);
    let exact_half = simulate(&model, &d, h / 2.0, t_end, true);
    let frozen = simulate(&model, &d, h, t_end, false);
    for (j, o) in d.observers.iter().enumerate() {
        println!(
            "{}: max |r| exact {:.3e} (h = {h:e}), {:.3e} (h/2), frozen {:.3e}",
            o.fault, exact.max_r[j], exact_half.max_r[j], frozen.max_r[j]
        );
    }
    // Residuals are in the units of N·y (rad for O1, rad/s for O2, A for O3). Integration
    // error shrinks when h is halved (RK4: ~16×; at least 4× is asserted) until it meets
    // round-off. The open-loop rows integrate large states (O1's x*₃ = c·i_g/H·a_m ≈ 4·10³,
    // O2's x*₂ = −c/J·a_m ≈ 10⁵), whose rounding is a random walk of ε·max|x*| per step,
    // reaching ε·max|x*|·√steps; below that floor no shrinking is required.
    for j in 0..3 {
        let floor = |r: &Run| f64::EPSILON * r.max_xs[j] * (r.steps as f64).sqrt();
        let roundoff = floor(&exact).max(floor(&exact_half));
        println!("observer {j}: round-off floor {roundoff:.3e}");
        assert!(exact.max_r[j] < 1e-8, "observer {j}: {:e}", exact.max_r[j]);
        assert!(
            exact_half.max_r[j] <= exact.max_r[j] / 4.0
                || exact.max_r[j].max(exact_half.max_r[j]) < roundoff,
            "observer {j}: {:e} then {:e}",
            exact.max_r[j],
            exact_half.max_r[j]
        );
    }
    // O1's Φ moves with H and h: the frozen observer drifts by orders of magnitude more.
    assert!(frozen.max_r[0] > 1e4 * exact.max_r[0]);
}
