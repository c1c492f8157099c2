//! From a design to the linear error dynamics at a point: the Jacobians of each observer row
//! and of the residual $r = N y - x^{\ast}_1$ as expressions, built once ([`Linearization`]);
//! at a point they become the matrices of $\dot e = A e + B\ \delta y$,
//! $\delta\hat d = C e + D\ \delta y$, with the regressor filter appended and the state
//! balanced ([`Local`]).

use super::RobustnessError;
use crate::design::feedback::Scheme;
use crate::design::identify::Source;
use crate::design::{Design, ObserverDesign};
use crate::lang::diff::partial;
use crate::lang::expr::{BinOp, Expr};
use faer::Mat;
use indexmap::IndexMap;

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
    pub(super) open_loop: Vec<usize>,
    pub(super) spectrum: std::sync::OnceLock<Spectrum>,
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
pub(super) fn inliner(design: &Design) -> IndexMap<String, Expr> {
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
        Linearization::inlined(design, od, exact, &inliner(design))
    }

    /// As [`Linearization::new`] with the design's named expressions inlined, `inl`
    /// ([`inliner`]), which every observer of a design shares.
    pub(super) fn inlined(
        design: &Design,
        od: &ObserverDesign,
        exact: bool,
        inl: &IndexMap<String, Expr>,
    ) -> Result<Self, RobustnessError> {
        let fb = od
            .feedback
            .as_ref()
            .ok_or_else(|| RobustnessError::NoFeedback {
                fault: od.fault.clone(),
                reason: od.missing_feedback().unwrap_or_default(),
            })?;
        let k = od.order;
        let (p, xs) = (design.outputs.len(), xs(k));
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
        // A name `e` does not hold has derivative 0: only its own are differentiated, so an
        // observer of one part of a large model costs what its part does.
        let jac = |e: &Expr, vars: &[String]| {
            let names = e.names();
            let each = |v: &String| match names.contains(v) {
                true => d(e, v),
                false => Ok(Expr::Num(0.0)),
            };
            vars.iter().map(each).collect()
        };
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
        states: &[&str],
        values: &dyn Fn(&str) -> Option<f64>,
    ) -> Result<Vec<f64>, RobustnessError> {
        self.phi
            .iter()
            .map(|row| {
                // A zero entry adds nothing (a point's values are finite), and is most of Φ on
                // a model of many parts: its state is not looked up.
                let mut terms = row.iter().zip(states).filter(|(e, _)| !e.is_zero());
                terms.try_fold(0.0, |acc, (e, s)| {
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
/// Held by [`Local`], computed once per point by the responses (`response.rs`).
#[derive(Debug, Clone)]
pub(super) struct Spectrum {
    pub(super) v: Mat<f64>,
    pub(super) w: Mat<f64>,
    pub(super) stable: bool,
}
