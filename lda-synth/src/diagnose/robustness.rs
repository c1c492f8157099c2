//! What real sensors do to each fault-size estimate: a constant bias, white noise (and
//! quantisation as noise), a delay, and a wrong parameter, per observer and output.
//!
//! Along a point of a trajectory each observer with its feedback (eq. 15, 22–24) is linear in
//! its error $e = (x^{\ast} - \Phi x,\ z)$ and in the measurement error δy:
//! $$\dot e = A e + B\ \delta y + g, \qquad \delta\hat d = C e + D\ \delta y, \qquad \delta\hat\Delta = \delta\hat d/\psi,$$
//! with A, B the Jacobians of the observer's right-hand side (its B*, M*, P_x, P_y, the
//! feedback $k_p r + k_i z$, $r = N y - x^{\ast}_1$), C, D the identification law
//! ($\hat d = z/(f_v T_0)$ or $T r/f_v$) and g the forcing of a model error. Fault free the
//! error is zero, so these are exact to first order in the imperfections.
//!
//! - **A constant bias** b on output j: where A is Hurwitz, the estimate settles at the
//!   offset $(D_j - C A^{-1} B_j)\ b$. Where A is singular (a row without feedback,
//!   [`crate::design::OpenLoopRow`]) the error grows as $t\ v + w$ with $v \in \ker A$,
//!   $W^T v = W^T B_j b$ (W the left null space): the estimate drifts at $C v$ per second.
//! - **White noise** of σ per sample, held between samples: $e_{k+1} = A_d e_k + b_d w_k$ with
//!   $A_d = e^{A\Delta t}$, $b_d = \int_0^{\Delta t} e^{A\tau}d\tau\ B_j$, the discrete Lyapunov
//!   equation $P = A_d P A_d^T + b_d b_d^T$ (solved as a Kronecker system), and the estimate's
//!   RMS $\sqrt{C P C^T + D_j^2}$ per unit σ. Where A is singular the noise is integrated: a
//!   random walk of $|C v|\sqrt{\Delta t}$ per √s.
//! - **Quantisation** of step q is noise of σ = q/√12 (uniform, white while the signal moves
//!   more than a step per sample).
//! - **A delay** of one sample is the bias $-\dot y_j\Delta t$ at the point.
//! - **A parameter error**: a plant with $p(1 + 1\,\%)$ against an observer built for p forces
//!   $g = -\Phi\,(f(x, u; p') - f(x, u; p))$.
//!
//! The coefficients are frozen at the point, so Φ̇ = 0 there and the correction terms
//! $P_x x^{\ast} + P_y y$ of the exact observer vanish: along a trajectory they rescale the
//! open-loop rows slowly (O1's $-\dot H/H$, ≈ 0.2/s against poles at −90), which a frozen
//! analysis cannot and need not follow.
//!
//! A unit fault is the forcing $-\Phi E$; [`Local::constant`] of it is exactly 1 for every
//! observer (a test holds it), which checks signs and the law at once.

use crate::design::feedback::Scheme;
use crate::design::identify::Source;
use crate::design::{Design, ObserverDesign};
use crate::lang::diff::partial;
use crate::lang::expr::{BinOp, Expr};
use crate::linalg::nullspace::{null_space_equilibrated, pinv, RANK_RTOL};
use crate::model::{Evaluated, Model, Point};
use faer::prelude::Solve;
use faer::Mat;
use indexmap::IndexMap;
use serde::Serialize;

/// Why the robustness of an observer cannot be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RobustnessError {
    /// An expression of the observer could not be evaluated at the point.
    #[error("observer {fault}: {message}")]
    Eval {
        /// Fault name.
        fault: String,
        /// What failed.
        message: String,
    },
    /// The observer has no feedback, so no error dynamics.
    #[error("observer {fault}: no feedback design ({reason})")]
    NoFeedback {
        /// Fault name.
        fault: String,
        /// Why ([`ObserverDesign::missing_feedback`]).
        reason: String,
    },
    /// The model could not be evaluated at the point.
    #[error(transparent)]
    Input(#[from] crate::input::error::InputError),
}

/// The effect of a constant input on an estimate.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Bias {
    /// The estimate settles at `gain` × the input.
    Offset {
        /// Per unit input.
        gain: f64,
    },
    /// The estimate drifts at `rate` × the input per second, integrated by `rows`.
    Drift {
        /// Per unit input, per second.
        rate: f64,
        /// The observer rows (1-based) that integrate it open loop.
        rows: Vec<usize>,
    },
    /// The error grows faster than linearly, or the loop is unstable.
    Unbounded,
}

impl Bias {
    fn scaled(self, s: f64) -> Bias {
        match self {
            Bias::Offset { gain } => Bias::Offset { gain: gain * s },
            Bias::Drift { rate, rows } => Bias::Drift {
                rate: rate * s,
                rows,
            },
            Bias::Unbounded => Bias::Unbounded,
        }
    }

    /// The error after `t` seconds of a unit input: |gain|, or |rate|·t.
    pub fn after(&self, t: f64) -> f64 {
        match self {
            Bias::Offset { gain } => gain.abs(),
            Bias::Drift { rate, .. } => rate.abs() * t,
            Bias::Unbounded => f64::INFINITY,
        }
    }
}

/// The effect of white noise on an estimate.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Noise {
    /// A stationary error of `rms` per unit σ of the samples.
    Stationary {
        /// Per unit σ.
        rms: f64,
    },
    /// A random walk: after t seconds an RMS of `rms_per_sqrt_s`·√t per unit σ.
    RandomWalk {
        /// Per unit σ, per √s.
        rms_per_sqrt_s: f64,
    },
    /// Not bounded or not computable.
    Unbounded,
}

impl Noise {
    /// The RMS over `[0, t]` per unit σ (a random walk's RMS over its first t seconds is
    /// its value at t/√2).
    pub fn rms_over(&self, t: f64) -> f64 {
        match self {
            Noise::Stationary { rms } => *rms,
            Noise::RandomWalk { rms_per_sqrt_s } => rms_per_sqrt_s * (t / 2.0).sqrt(),
            Noise::Unbounded => f64::INFINITY,
        }
    }

    fn scaled(self, s: f64) -> Noise {
        match self {
            Noise::Stationary { rms } => Noise::Stationary { rms: rms * s },
            Noise::RandomWalk { rms_per_sqrt_s } => Noise::RandomWalk {
                rms_per_sqrt_s: rms_per_sqrt_s * s,
            },
            Noise::Unbounded => Noise::Unbounded,
        }
    }
}

/// What one output's imperfections do to one fault's size estimate (in the size's unit).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OutputEffect {
    /// A constant bias, per unit of the output.
    pub bias: Bias,
    /// The size estimate's RMS per unit σ of white noise at the sample rate (a random walk:
    /// its RMS over the horizon).
    pub noise_rms_per_unit: f64,
    /// The noise response itself.
    pub noise: Noise,
    /// One sample of delay at the point.
    pub delay_per_sample: Bias,
}

/// One observer's robustness at one point.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FaultRobustness {
    /// Name of the physical size.
    pub size: String,
    /// Its unit.
    pub unit: String,
    /// The regressor ψ at the point (the size is d̂/ψ).
    pub regressor: f64,
    /// Per output.
    #[serde(flatten)]
    pub outputs: IndexMap<String, OutputEffect>,
    /// Per parameter: a plant whose parameter is 1 % larger than the observer's.
    pub parameters: IndexMap<String, Bias>,
}

/// The robustness of every observer of a design at one point.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Robustness {
    /// Sample rate of the noise analysis (Hz).
    pub sample_rate: f64,
    /// Horizon of the random-walk RMS (s).
    pub horizon_s: f64,
    /// Per fault with an observer.
    #[serde(flatten)]
    pub faults: IndexMap<String, FaultRobustness>,
}

/// One observer's error dynamics in symbols: the Jacobians as expressions of the measured
/// channels and the observer state, built once, evaluated at many points.
#[derive(Debug, Clone)]
pub struct Linearization {
    fault: String,
    k: usize,
    outputs: Vec<String>,
    /// ∂(row i)/∂xs_j and ∂(row i)/∂y_m, without the feedback.
    dx: Vec<Vec<Expr>>,
    dy: Vec<Vec<Expr>>,
    /// ∂r/∂xs_j, ∂r/∂y_m.
    r_dx: Vec<Expr>,
    r_dy: Vec<Expr>,
    kp: Vec<f64>,
    ki: Vec<f64>,
    integral: bool,
    t0: f64,
    fv: Expr,
    psi: Expr,
    /// ∂ψ/∂xs_j, ∂ψ/∂y_m and P(s), for the regressor filter ψ_f = ψ/P(s).
    psi_dx: Vec<Expr>,
    psi_dy: Vec<Expr>,
    poly: Vec<f64>,
    /// The excitation that guards the division, and ∂/∂y_m of it.
    exc: Expr,
    exc_dy: Vec<Expr>,
    phi: Vec<Vec<Expr>>,
    open_loop: Vec<usize>,
}

/// The linear error dynamics at one point: $\dot e = A e + B\delta y + g$, $\delta\hat d = C e + D\delta y$.
#[derive(Debug, Clone)]
pub struct Local {
    /// A.
    pub a: Mat<f64>,
    /// B, one column per output.
    pub b: Mat<f64>,
    /// C (of d̂).
    pub c: Vec<f64>,
    /// The row that reads the lag-matched regressor ψ_f.
    pub cq: Vec<f64>,
    /// D.
    pub d: Vec<f64>,
    /// ψ at the point.
    pub psi: f64,
    /// The excitation that guards the division, and its sensitivity to each output.
    pub excitation: f64,
    /// ∂excitation/∂y_m.
    pub excitation_dy: Vec<f64>,
    /// The observer's order (the rows of x*; A may add z).
    pub k: usize,
    /// The balancing: the error is `e = diag(scale) ê`, and A, B, C are of ê.
    pub scale: Vec<f64>,
    open_loop: Vec<usize>,
    spectrum: std::sync::OnceLock<Spectrum>,
}

/// Balances the state of (A, B, C) by a diagonal similarity of powers of two (Osborne's
/// iteration on A with B's rows and C's columns): an observer's states span ten orders of
/// magnitude (z against c·i_g/H·a_m), and the null spaces and the Lyapunov solve need them
/// comparable. Returns the scale d with $e = \operatorname{diag}(d)\ \hat e$.
fn balance(a: &mut Mat<f64>, b: &mut Mat<f64>, cs: &mut [&mut Vec<f64>]) -> Vec<f64> {
    let n = a.nrows();
    let mut d = vec![1.0; n];
    for _ in 0..100 {
        let mut changed = false;
        for i in 0..n {
            let row: f64 = (0..n)
                .filter(|&j| j != i)
                .map(|j| a[(i, j)].abs())
                .sum::<f64>()
                + (0..b.ncols()).map(|m| b[(i, m)].abs()).sum::<f64>();
            let col: f64 = (0..n)
                .filter(|&j| j != i)
                .map(|j| a[(j, i)].abs())
                .sum::<f64>()
                + cs.iter().map(|c| c[i].abs()).sum::<f64>();
            if row == 0.0 || col == 0.0 || !(row * col).is_finite() {
                continue;
            }
            let f = (row / col).sqrt().log2().round().exp2();
            if f == 1.0 {
                continue;
            }
            changed = true;
            d[i] *= f;
            for j in 0..n {
                a[(i, j)] /= f;
                a[(j, i)] *= f;
            }
            for m in 0..b.ncols() {
                b[(i, m)] /= f;
            }
            for c in cs.iter_mut() {
                c[i] *= f;
            }
        }
        if !changed {
            break;
        }
    }
    d
}

fn name(n: &str) -> Expr {
    Expr::Name(n.to_string())
}

fn bin(op: BinOp, a: Expr, b: Expr) -> Expr {
    Expr::Bin(op, Box::new(a), Box::new(b))
}

/// Σ coef_j · w_j, with the literal zeros left out.
fn dot(coefs: &[Expr], vars: &[String]) -> Vec<Expr> {
    coefs
        .iter()
        .zip(vars)
        .filter(|(c, _)| !c.is_zero())
        .map(|(c, v)| bin(BinOp::Mul, c.clone(), name(v)))
        .collect()
}

fn sum(terms: Vec<Expr>) -> Expr {
    terms
        .into_iter()
        .reduce(|a, b| bin(BinOp::Add, a, b))
        .unwrap_or(Expr::Num(0.0))
}

/// The observer state's names `xs1 … xsk`.
fn xs(k: usize) -> Vec<String> {
    (1..=k).map(|i| format!("xs{i}")).collect()
}

/// Every named expression and rate of `design` written out in the base names.
fn inliner(design: &Design) -> IndexMap<String, Expr> {
    let mut map: IndexMap<String, Expr> = IndexMap::new();
    for (n, e) in design.expressions.iter().chain(&design.rates) {
        let inlined = e.substitute(&|m| map.get(m).cloned());
        map.insert(n.clone(), inlined);
    }
    map
}

impl Linearization {
    /// The error dynamics of observer `od` of `design` (`exact`: with the Φ̇x correction).
    ///
    /// # Errors
    /// The observer has no feedback, or an expression has no derivative.
    pub fn new(design: &Design, od: &ObserverDesign, exact: bool) -> Result<Self, RobustnessError> {
        let fb = od
            .feedback
            .as_ref()
            .ok_or_else(|| RobustnessError::NoFeedback {
                fault: od.fault.clone(),
                reason: od.missing_feedback().unwrap_or_default(),
            })?;
        let k = od.order;
        let (p, xs) = (design.outputs.len(), xs(k));
        let inl = inliner(design);
        let full = |e: &Expr| e.substitute(&|m| inl.get(m).cloned());
        let (px, py) = od.correction.terms(exact, k, p);
        let none: Vec<Expr> = Vec::new();
        let row = |i: usize| {
            let get = |m: &[Vec<Expr>]| m.get(i).unwrap_or(&none).clone();
            let mut t = Vec::new();
            if i + 1 < k {
                t.push(name(&xs[i + 1]));
            }
            t.extend(od.bstar.get(i).cloned());
            t.extend(dot(&get(&od.gstar), &design.inputs));
            t.extend(dot(&get(&od.mstar), &design.outputs));
            t.extend(dot(&get(&px), &xs));
            t.extend(dot(&get(&py), &design.outputs));
            full(&sum(t))
        };
        let r = full(&bin(
            BinOp::Sub,
            sum(dot(&od.n, &design.outputs)),
            name(&xs[0]),
        ));
        let d = |e: &Expr, v: &str| {
            partial(e, v).ok_or_else(|| RobustnessError::Eval {
                fault: od.fault.clone(),
                message: format!("`{e}` has no derivative by {v}"),
            })
        };
        let jac = |e: &Expr, vars: &[String]| vars.iter().map(|v| d(e, v)).collect();
        let rows: Vec<Expr> = (0..k).map(row).collect();
        let psi = full(&od.identification.regressor);
        let exc = full(&od.identification.excitation);
        Ok(Linearization {
            exc_dy: jac(&exc, &design.outputs)?,
            exc,
            psi_dx: jac(&psi, &xs)?,
            psi_dy: jac(&psi, &design.outputs)?,
            poly: fb.polynomial(),
            fault: od.fault.clone(),
            k,
            outputs: design.outputs.clone(),
            dx: rows.iter().map(|e| jac(e, &xs)).collect::<Result<_, _>>()?,
            dy: rows
                .iter()
                .map(|e| jac(e, &design.outputs))
                .collect::<Result<_, _>>()?,
            r_dx: jac(&r, &xs)?,
            r_dy: jac(&r, &design.outputs)?,
            kp: fb.feedback.kp.clone(),
            ki: fb.feedback.ki.clone(),
            integral: od.identification.from == Source::Integral && fb.scheme == Scheme::Integral,
            t0: fb.gains.first().copied().unwrap_or(f64::NAN),
            fv: full(&od.fv),
            psi,
            phi: od
                .phi
                .iter()
                .map(|r| r.iter().map(&full).collect())
                .collect(),
            open_loop: od.open_loop.iter().map(|r| r.row).collect(),
        })
    }

    /// The fault's name.
    pub fn fault(&self) -> &str {
        &self.fault
    }

    /// x* = Φ x at the point `values` (the model's states and symbols).
    pub fn phi_x(
        &self,
        states: &[String],
        values: &dyn Fn(&str) -> Option<f64>,
    ) -> Result<Vec<f64>, RobustnessError> {
        self.phi
            .iter()
            .map(|row| {
                row.iter().zip(states).try_fold(0.0, |acc, (e, s)| {
                    Ok(acc + self.eval(e, values)? * values(s).unwrap_or(f64::NAN))
                })
            })
            .collect()
    }

    /// The regressor ψ and the excitation at the point `values` (for the cheap evaluation
    /// at every sample, where the Jacobians are not needed).
    ///
    /// # Errors
    /// A name `values` does not give.
    pub fn guard_at(
        &self,
        values: &dyn Fn(&str) -> Option<f64>,
    ) -> Result<(f64, f64), RobustnessError> {
        Ok((self.eval(&self.psi, values)?, self.eval(&self.exc, values)?))
    }

    /// Φ as numbers at the point.
    pub fn phi_at(
        &self,
        values: &dyn Fn(&str) -> Option<f64>,
    ) -> Result<Vec<Vec<f64>>, RobustnessError> {
        self.phi
            .iter()
            .map(|row| row.iter().map(|e| self.eval(e, values)).collect())
            .collect()
    }

    fn eval(&self, e: &Expr, values: &dyn Fn(&str) -> Option<f64>) -> Result<f64, RobustnessError> {
        e.eval(values).map_err(|err| RobustnessError::Eval {
            fault: self.fault.clone(),
            message: format!("`{e}`: {err}"),
        })
    }

    /// A, B, C, D and ψ at the point `values`: parameters, signals, inputs, outputs by name,
    /// and `xs1 … xsk`.
    ///
    /// # Errors
    /// An expression that cannot be evaluated there.
    pub fn at(&self, values: &dyn Fn(&str) -> Option<f64>) -> Result<Local, RobustnessError> {
        let (k, p) = (self.k, self.outputs.len());
        let n = k + usize::from(self.integral);
        let ev = |e: &Expr| self.eval(e, values);
        let r_dx: Vec<f64> = self.r_dx.iter().map(ev).collect::<Result<_, _>>()?;
        let r_dy: Vec<f64> = self.r_dy.iter().map(ev).collect::<Result<_, _>>()?;
        let gain = |v: &[f64], i: usize| v.get(i).copied().unwrap_or(0.0);
        let mut a = Mat::zeros(n, n);
        let mut b = Mat::zeros(n, p);
        for i in 0..k {
            for j in 0..k {
                a[(i, j)] = ev(&self.dx[i][j])? + gain(&self.kp, i) * r_dx[j];
            }
            for m in 0..p {
                b[(i, m)] = ev(&self.dy[i][m])? + gain(&self.kp, i) * r_dy[m];
            }
            if self.integral {
                a[(i, k)] = gain(&self.ki, i);
            }
        }
        let fv = ev(&self.fv)?;
        let (mut c, mut d) = (vec![0.0; n], vec![0.0; p]);
        if self.integral {
            for j in 0..k {
                a[(k, j)] = r_dx[j];
            }
            for m in 0..p {
                b[(k, m)] = r_dy[m];
            }
            c[k] = 1.0 / (fv * self.t0);
        } else {
            let g = self.t0 / fv;
            c[..k].iter_mut().zip(&r_dx).for_each(|(c, r)| *c = g * r);
            d.iter_mut().zip(&r_dy).for_each(|(d, r)| *d = g * r);
        }
        let (mut a, mut b, mut c, mut cq) = self.with_filter(a, b, c, values)?;
        let exc_dy = self.exc_dy.iter().map(ev).collect::<Result<_, _>>()?;
        let scale = balance(&mut a, &mut b, &mut [&mut c, &mut cq]);
        Ok(Local {
            a,
            b,
            c,
            cq,
            d,
            psi: ev(&self.psi)?,
            excitation: ev(&self.exc)?,
            excitation_dy: exc_dy,
            k,
            scale,
            open_loop: self.open_loop.clone(),
            spectrum: std::sync::OnceLock::new(),
        })
    }
}

impl Linearization {
    /// (A, B, C) with the states of the regressor filter ψ_f = ψ/P(s) appended (controllable
    /// form, as [`lda_kernel::law::filter_rate`]) and the row that reads ψ_f.
    #[allow(clippy::type_complexity)]
    fn with_filter(
        &self,
        a: Mat<f64>,
        b: Mat<f64>,
        c: Vec<f64>,
        values: &dyn Fn(&str) -> Option<f64>,
    ) -> Result<(Mat<f64>, Mat<f64>, Vec<f64>, Vec<f64>), RobustnessError> {
        let (n, p, mq) = (a.nrows(), b.ncols(), self.poly.len().saturating_sub(1));
        let ev = |e: &Expr| self.eval(e, values);
        let dx: Vec<f64> = self.psi_dx.iter().map(ev).collect::<Result<_, _>>()?;
        let dy: Vec<f64> = self.psi_dy.iter().map(ev).collect::<Result<_, _>>()?;
        let top = self.poly.last().copied().unwrap_or(1.0);
        let last = n + mq.saturating_sub(1);
        let a2 = Mat::from_fn(n + mq, n + mq, |i, j| match (i < n, j < n) {
            (true, true) => a[(i, j)],
            (true, false) => 0.0,
            (false, true) if i == last && j < self.k => dx[j] / top,
            (false, false) if i == last => -self.poly[j - n] / top,
            (false, false) => f64::from(u8::from(j == i + 1)),
            _ => 0.0,
        });
        let b2 = Mat::from_fn(n + mq, p, |i, m| match i {
            i if i < n => b[(i, m)],
            i if i == last => dy[m] / top,
            _ => 0.0,
        });
        let mut c2 = c;
        c2.resize(n + mq, 0.0);
        let cq = (0..n + mq)
            .map(|j| f64::from(u8::from(j == n && mq > 0)))
            .collect();
        Ok((a2, b2, c2, cq))
    }
}

/// The marginal part of A: right and left null spaces, and whether the rest is stable.
#[derive(Debug, Clone)]
struct Spectrum {
    v: Mat<f64>,
    w: Mat<f64>,
    stable: bool,
}

fn transpose(m: &Mat<f64>) -> Mat<f64> {
    m.transpose().to_owned()
}

impl Local {
    /// The marginal part of A, computed once per point.
    fn spectrum(&self) -> &Spectrum {
        self.spectrum.get_or_init(|| self.compute_spectrum())
    }

    fn compute_spectrum(&self) -> Spectrum {
        let v = null_space_equilibrated(&self.a, RANK_RTOL).basis;
        let w = null_space_equilibrated(&transpose(&self.a), RANK_RTOL).basis;
        let zeros = v.ncols();
        let stable = match self.a.eigenvalues() {
            Ok(mut eig) => {
                eig.sort_by(|x, y| x.norm().total_cmp(&y.norm()));
                eig.iter().skip(zeros).all(|l| l.re < 0.0) && w.ncols() == zeros
            }
            Err(_) => false,
        };
        Spectrum { v, w, stable }
    }

    /// The estimate's response (in d̂ units) to the constant forcing `g` of the state and
    /// `direct` of the output: an offset or a drift.
    pub fn constant(&self, g: &[f64], direct: f64) -> Bias {
        self.constant_at(g, direct, 0.0)
    }

    /// The row of the size error times ψ with the fault of size `delta` present:
    /// $\delta\hat d - \Delta\,\delta\psi_f$.
    fn row(&self, delta: f64) -> Vec<f64> {
        self.c
            .iter()
            .zip(&self.cq)
            .map(|(c, q)| c - delta * q)
            .collect()
    }

    /// As [`Local::constant`], for the size error times ψ with a fault of size `delta`
    /// present (the regressor's own error then counts).
    pub fn constant_at(&self, g: &[f64], direct: f64, delta: f64) -> Bias {
        let s = self.spectrum();
        if !s.stable {
            return Bias::Unbounded;
        }
        let n = self.a.nrows();
        let g = Mat::from_fn(n, 1, |i, _| {
            g.get(i).copied().unwrap_or(0.0) / self.scale[i]
        });
        let row = self.row(delta);
        let cm = Mat::from_fn(1, n, |_, j| row[j]);
        if s.v.ncols() > 0 {
            let wg = transpose(&s.w) * &g;
            let scale = frobenius(&s.w) * frobenius(&g);
            if frobenius(&wg) > 1e-10 * scale {
                let wv = transpose(&s.w) * &s.v;
                let wv_inv = pinv(&wv, RANK_RTOL);
                if (&wv_inv * &wv - Mat::<f64>::identity(wv.nrows(), wv.ncols())).norm_l2() > 1e-6 {
                    return Bias::Unbounded;
                }
                let v = &s.v * (wv_inv * wg);
                let rate = (&cm * &v)[(0, 0)];
                return Bias::Drift {
                    rate,
                    rows: self.drift_rows(&v),
                };
            }
        }
        // The error starts at zero and stays in the invariant range of A.
        let (q, a) = restricted(&self.a, &s.w);
        let x = -(&q * a.partial_piv_lu().solve(transpose(&q) * &g));
        Bias::Offset {
            gain: (cm * x)[(0, 0)] + direct,
        }
    }

    /// The rows of x* (1-based) along which a drift `v` grows: the open-loop rows it
    /// moves, else every row it moves.
    fn drift_rows(&self, v: &Mat<f64>) -> Vec<usize> {
        let k = self.k;
        let big = frobenius(v) * 1e-9;
        let moved: Vec<usize> = (0..k).filter(|&i| v[(i, 0)].abs() > big).collect();
        let open: Vec<usize> = moved
            .iter()
            .copied()
            .filter(|i| self.open_loop.contains(i))
            .collect();
        let rows = if open.is_empty() { moved } else { open };
        rows.into_iter().map(|i| i + 1).collect()
    }

    /// The estimate's response (d̂ units) to a constant bias of output `m`.
    pub fn bias(&self, m: usize) -> Bias {
        self.bias_at(m, 0.0)
    }

    /// As [`Local::bias`] with a fault of size `delta` present.
    pub fn bias_at(&self, m: usize, delta: f64) -> Bias {
        let g: Vec<f64> = (0..self.a.nrows())
            .map(|i| self.b[(i, m)] * self.scale[i])
            .collect();
        self.constant_at(&g, self.d[m], delta)
    }

    /// The estimate's response (d̂ units) to white noise of unit σ on output `m`, sampled
    /// every `dt` seconds and held.
    pub fn noise(&self, m: usize, dt: f64) -> Noise {
        self.noise_at(m, dt, 0.0)
    }

    /// As [`Local::noise`] with a fault of size `delta` present.
    pub fn noise_at(&self, m: usize, dt: f64, delta: f64) -> Noise {
        let s = self.spectrum();
        if !s.stable {
            return Noise::Unbounded;
        }
        if s.v.ncols() > 0 {
            return match self.bias_at(m, delta) {
                Bias::Drift { rate, .. } => Noise::RandomWalk {
                    rms_per_sqrt_s: rate.abs() * dt.sqrt(),
                },
                Bias::Unbounded => Noise::Unbounded,
                // Not integrated: the stationary part below still holds on the stable modes.
                Bias::Offset { .. } => self.stationary(m, dt, delta),
            };
        }
        self.stationary(m, dt, delta)
    }

    fn stationary(&self, m: usize, dt: f64, delta: f64) -> Noise {
        // On range A = ker Wᵀ, invariant and stable, where an input that does not reach the
        // marginal modes keeps the error.
        let (q, a) = restricted(&self.a, &self.spectrum().w);
        let n = q.ncols();
        let bm = Mat::from_fn(self.a.nrows(), 1, |i, _| self.b[(i, m)]);
        let b = transpose(&q) * bm;
        let row = self.row(delta);
        let cm = Mat::from_fn(1, self.a.nrows(), |_, j| row[j]);
        let c = cm * &q;
        let aug = Mat::from_fn(n + 1, n + 1, |i, j| match (i < n, j < n) {
            (true, true) => a[(i, j)] * dt,
            (true, false) => b[(i, 0)] * dt,
            _ => 0.0,
        });
        let e = expm(&aug);
        let ad = Mat::from_fn(n, n, |i, j| e[(i, j)]);
        let bd: Vec<f64> = (0..n).map(|i| e[(i, n)]).collect();
        match discrete_lyapunov(&ad, &bd) {
            Some(p) => {
                let var = self.d[m] * self.d[m] + (&c * p * transpose(&c))[(0, 0)];
                Noise::Stationary {
                    rms: var.max(0.0).sqrt(),
                }
            }
            None => Noise::Unbounded,
        }
    }
}

/// An orthonormal basis Q of range A = ker Wᵀ (W the left null space) and $Q^T A Q$.
fn restricted(a: &Mat<f64>, w: &Mat<f64>) -> (Mat<f64>, Mat<f64>) {
    let q = if w.ncols() == 0 {
        Mat::identity(a.nrows(), a.nrows())
    } else {
        null_space_equilibrated(&transpose(w), RANK_RTOL).basis
    };
    let qa = transpose(&q) * a * &q;
    (q, qa)
}

fn frobenius(m: &Mat<f64>) -> f64 {
    m.norm_l2()
}

/// $e^M$ by scaling and squaring with a Taylor series (18 terms after scaling to ‖M‖₁ ≤ ½,
/// far below f64 rounding).
pub fn expm(m: &Mat<f64>) -> Mat<f64> {
    let n = m.nrows();
    let norm1 = (0..n)
        .map(|j| (0..n).map(|i| m[(i, j)].abs()).sum::<f64>())
        .fold(0.0, f64::max);
    let squarings = if norm1 > 0.5 {
        (norm1 / 0.5).log2().ceil() as u32
    } else {
        0
    };
    let scaled = m * faer::Scale(0.5f64.powi(squarings as i32));
    let mut term = Mat::<f64>::identity(n, n);
    let mut sum = Mat::<f64>::identity(n, n);
    for i in 1..=18 {
        term = (&term * &scaled) * faer::Scale(1.0 / f64::from(i));
        sum += &term;
    }
    for _ in 0..squarings {
        sum = &sum * &sum;
    }
    sum
}

/// P of $P = A P A^T + b b^T$, from $(I - A \otimes A)\,\mathrm{vec}P = \mathrm{vec}(b b^T)$;
/// `None` where that system is singular (A not stable in discrete time).
pub fn discrete_lyapunov(a: &Mat<f64>, b: &[f64]) -> Option<Mat<f64>> {
    let n = a.nrows();
    let nn = n * n;
    let kron = Mat::from_fn(nn, nn, |r, c| {
        let (i, j, k, l) = (r / n, r % n, c / n, c % n);
        f64::from(u8::from(r == c)) - a[(i, k)] * a[(j, l)]
    });
    let q = Mat::from_fn(nn, 1, |r, _| b[r / n] * b[r % n]);
    let x = kron.partial_piv_lu().solve(&q);
    let residual = (&kron * &x - &q).norm_l2();
    if !residual.is_finite() || residual > 1e-8 * q.norm_l2().max(f64::MIN_POSITIVE) {
        return None;
    }
    Some(Mat::from_fn(n, n, |i, j| x[(i * n + j, 0)]))
}

/// A point of a trajectory: the model's states, signals and inputs (parameters from the
/// model file unless set in `point`).
#[derive(Debug, Clone)]
pub struct At {
    /// Parameters, signals and states.
    pub point: Point,
    /// Input values, by the model's order.
    pub inputs: Vec<f64>,
}

impl At {
    /// The model's operating point, with the inputs' file values.
    pub fn operating(model: &Model) -> At {
        At {
            point: model.default_point(),
            inputs: model.inputs.iter().map(|u| u.value).collect(),
        }
    }
}

/// The values of a point as the observers' expressions name them: every model symbol,
/// the outputs by name, the inputs, the rates and x* = Φx.
struct Env {
    values: IndexMap<String, f64>,
    evaluated: Evaluated,
}

impl Env {
    fn new(model: &Model, design: &Design, at: &At) -> Result<Env, RobustnessError> {
        let evaluated = model.evaluate(&at.point)?;
        let mut values = evaluated.values.clone();
        let x = states(model, &values);
        for (i, y) in design.outputs.iter().enumerate() {
            let v = (0..model.n()).map(|j| evaluated.c[(i, j)] * x[j]).sum();
            values.insert(y.clone(), v);
        }
        for (u, v) in design.inputs.iter().zip(&at.inputs) {
            values.insert(u.clone(), *v);
        }
        for (n, e) in &design.rates {
            let v = e
                .eval(&|m| values.get(m).copied())
                .map_err(|err| RobustnessError::Eval {
                    fault: String::new(),
                    message: format!("rate {n}: {err}"),
                })?;
            values.insert(n.clone(), v);
        }
        Ok(Env { values, evaluated })
    }

    /// The values with `xs1 … xsk` = Φx of `lin`.
    fn with_state(
        &self,
        model: &Model,
        lin: &Linearization,
    ) -> Result<IndexMap<String, f64>, RobustnessError> {
        let names: Vec<String> = model.states.iter().map(|s| s.name.clone()).collect();
        let xs_v = lin.phi_x(&names, &|n| self.values.get(n).copied())?;
        let mut v = self.values.clone();
        for (i, x) in xs_v.into_iter().enumerate() {
            v.insert(format!("xs{}", i + 1), x);
        }
        Ok(v)
    }
}

fn states(model: &Model, values: &IndexMap<String, f64>) -> Vec<f64> {
    model
        .states
        .iter()
        .map(|s| values.get(&s.name).copied().unwrap_or(f64::NAN))
        .collect()
}

/// f(x, u) = F x + G u + B(x) of `model` at `at` (fault free).
pub fn state_rate(model: &Model, at: &At) -> Result<Vec<f64>, RobustnessError> {
    let ev = model.evaluate(&at.point)?;
    let x = states(model, &ev.values);
    let mut f = Vec::with_capacity(model.n());
    for i in 0..model.n() {
        let mut v = model.eval_entry(&model.b[i], &ev.values)?;
        v += (0..model.n()).map(|j| ev.f[(i, j)] * x[j]).sum::<f64>();
        v += (0..at.inputs.len())
            .map(|l| ev.g[(i, l)] * at.inputs[l])
            .sum::<f64>();
        f.push(v);
    }
    Ok(f)
}

/// How the robustness is computed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobustnessOptions {
    /// Sample rate of the sensors (Hz).
    pub sample_rate: f64,
    /// Horizon of a random walk's RMS (s).
    pub horizon_s: f64,
    /// Relative parameter error (0.01: 1 %).
    pub parameter_step: f64,
}

impl Default for RobustnessOptions {
    fn default() -> Self {
        RobustnessOptions {
            sample_rate: 20_000.0,
            horizon_s: 30.0,
            parameter_step: 0.01,
        }
    }
}

/// The robustness of every observer of `design` (built from `model`) at `at`.
///
/// # Errors
/// The model or an observer expression cannot be evaluated at the point.
pub fn robustness(
    model: &Model,
    design: &Design,
    at: &At,
    opts: &RobustnessOptions,
) -> Result<Robustness, RobustnessError> {
    let mut faults = IndexMap::new();
    for od in &design.observers {
        if od.feedback.is_none() {
            continue;
        }
        let lin = Linearization::new(design, od, false)?;
        faults.insert(
            od.fault.clone(),
            fault_robustness(model, design, od, &lin, at, opts)?,
        );
    }
    Ok(Robustness {
        sample_rate: opts.sample_rate,
        horizon_s: opts.horizon_s,
        faults,
    })
}

/// The local error dynamics of `lin` at `at`.
///
/// # Errors
/// As [`robustness`].
pub fn local(
    model: &Model,
    design: &Design,
    lin: &Linearization,
    at: &At,
) -> Result<Local, RobustnessError> {
    let env = Env::new(model, design, at)?;
    let v = env.with_state(model, lin)?;
    lin.at(&|n| v.get(n).copied())
}

fn fault_robustness(
    model: &Model,
    design: &Design,
    od: &ObserverDesign,
    lin: &Linearization,
    at: &At,
    opts: &RobustnessOptions,
) -> Result<FaultRobustness, RobustnessError> {
    let env = Env::new(model, design, at)?;
    let v = env.with_state(model, lin)?;
    let loc = lin.at(&|n| v.get(n).copied())?;
    let per = 1.0 / loc.psi;
    let dt = 1.0 / opts.sample_rate;
    let rate = state_rate(model, at)?;
    let c = &env.evaluated.c;
    let mut outputs = IndexMap::new();
    for (m, y) in design.outputs.iter().enumerate() {
        let y_dot: f64 = (0..model.n()).map(|j| c[(m, j)] * rate[j]).sum();
        let bias = loc.bias(m);
        let noise = loc.noise(m, dt).scaled(per.abs());
        outputs.insert(
            y.clone(),
            OutputEffect {
                delay_per_sample: bias.clone().scaled(-y_dot * dt * per),
                bias: bias.scaled(per),
                noise_rms_per_unit: noise.rms_over(opts.horizon_s),
                noise,
            },
        );
    }
    let parameters = parameter_effects(model, lin, &loc, &env, at, opts)?
        .into_iter()
        .map(|(n, b)| (n, b.scaled(per)))
        .collect();
    let law = &od.identification;
    Ok(FaultRobustness {
        size: law.size.clone(),
        unit: law.unit.clone(),
        regressor: loc.psi,
        outputs,
        parameters,
    })
}

/// Every parameter the model's equations use, with the estimate's response (d̂ units) to a
/// plant whose value is `parameter_step` larger.
fn parameter_effects(
    model: &Model,
    lin: &Linearization,
    loc: &Local,
    env: &Env,
    at: &At,
    opts: &RobustnessOptions,
) -> Result<IndexMap<String, Bias>, RobustnessError> {
    let phi = lin.phi_at(&|n| env.values.get(n).copied())?;
    let base = state_rate(model, at)?;
    let mut out = IndexMap::new();
    for q in &model.parameters {
        let mut moved = at.clone();
        let value = q.value * (1.0 + opts.parameter_step);
        if moved.point.set(&q.name, value).is_err() || q.value == 0.0 {
            continue;
        }
        let Ok(f) = state_rate(model, &moved) else {
            continue;
        };
        let df: Vec<f64> = f.iter().zip(&base).map(|(a, b)| a - b).collect();
        if df.iter().all(|&x| x == 0.0) {
            continue;
        }
        let mut g = vec![0.0; loc.a.nrows()];
        for (gi, row) in g.iter_mut().zip(&phi) {
            *gi = -row.iter().zip(&df).map(|(p, d)| p * d).sum::<f64>();
        }
        out.insert(q.name.clone(), loc.constant(&g, 0.0));
    }
    Ok(out)
}
