//! Residual feedback for fault identification (section 4 of the paper, eq. 15–27).
//!
//! # Error dynamics
//!
//! Let $e \in \mathbb{R}^k$ be the mismatch between the actuator and an observer of order
//! $k$, with residual $r = e_1$. With a residual feedback $w(r)$ (eq. 15–18) the mismatch obeys
//!
//! $$\dot e = F_{\ast} e + f_v\  d\  \delta_v - w(r), \qquad r = C_{\ast} e, \quad C_{\ast} = [1\ 0\ \cdots\ 0],$$
//!
//! where $F_{\ast}$ is the $k \times k$ upper shift ($\dot e_n = e_{n+1}$), the fault $d$ enters
//! row $v$ ($1 \le v \le k$, 1-based) with coefficient $f_v$, and $\delta_v$ is the $v$-th
//! unit vector.
//!
//! # Integral scheme (eq. 19–22)
//!
//! The feedback is proportional to the residual in rows $1 \dots v-1$, adds the integral
//! $z = \int r\ dt$ in row $v$ and leaves rows $v+1 \dots k$ alone:
//!
//! $$w_n = \frac{T_n}{T_0}\  r \quad (n < v), \qquad
//!   w_v = \frac{T_v}{T_0}\  r + \frac{1}{T_0}\  z, \qquad w_n = 0 \quad (n > v).$$
//!
//! Rows past $v$ then stay at zero (eq. 18 → 19), and eliminating $e_2 \dots e_v$ gives the
//! closed-loop characteristic polynomial of $(e_1, \dots, e_v, z)$ (eq. 20):
//!
//! $$T_0 s^{v+1} + T_1 s^v + \dots + T_v s + 1.$$
//!
//! The $v + 1$ gains $T = [T_0, \dots, T_v]$ are placed from $v + 1$ poles $p_i$ by
//!
//! $$T_0 s^{v+1} + T_1 s^v + \dots + T_v s + 1 = \prod_{i=0}^{v} \left(1 - \frac{s}{p_i}\right),$$
//!
//! and in steady state $r \to 0$ while the integral carries the fault (eq. 21):
//!
//! $$d = \frac{z}{f_v T_0}.$$
//!
//! # Proportional scheme (eq. 24)
//!
//! For a first-order observer ($k = v = 1$) the feedback $w = T r$ suffices: the
//! characteristic polynomial is the monic $s + T$ (this is the form [`characteristic`]
//! returns), the single pole is $-T$ and the steady state gives $d = T r / f_v$.
//!
//! # Closed loop
//!
//! [`closed_loop`] builds the error-system matrix. For the integral scheme it acts on
//! $(e, z)$ and for the proportional one on $e$ alone:
//!
//! $$A = \begin{bmatrix} F_{\ast} - k_p C_{\ast} & -k_i \cr  C_{\ast} & 0 \end{bmatrix}, \qquad
//!   A = F_{\ast} - k_p C_{\ast},$$
//!
//! with the feedback $w = k_p r + k_i z$ of [`feedback`]. Its eigenvalues are the placed poles
//! plus $k - v$ zeros from the rows that get no feedback ([`open_loop_rows`]).
//!
//! # Example
//!
//! The paper's observer $O_1$ ($k = 3$, $v = 2$) with the triple pole $-90$ (eq. 27):
//!
//! ```
//! use lda_synth::design::feedback::{place, Complex64, Scheme};
//! let p = [Complex64::new(-90.0, 0.0); 3];
//! let g = place(&p, 3, 2, Scheme::Integral).unwrap();
//! assert!((g.t[0] - 1.0 / 90f64.powi(3)).abs() < 1e-18); // T_01 = 1.372e-6
//! assert!((g.t[1] - 3.0 / 90f64.powi(2)).abs() < 1e-15); // T_1 = 3.704e-4
//! assert!((g.t[2] - 3.0 / 90.0).abs() < 1e-15); // T_2 = 0.033
//! ```

use crate::model::FeedbackSpec;
use faer::Mat;
use serde::Serialize;
use std::fmt;

pub use num_complex::Complex64;

/// Relative tolerance for deciding that a pole is real and that two poles are conjugate.
const CONJ_RTOL: f64 = 1e-9;

/// Newton steps allowed per root when polishing companion-matrix eigenvalues.
const NEWTON_STEPS: usize = 30;

/// The form of the residual feedback.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Scheme {
    /// Proportional plus one integral of the residual in the fault row (eq. 19–22).
    Integral,
    /// Proportional to the residual, first-order observers only (eq. 24).
    Proportional,
}

impl fmt::Display for Scheme {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Scheme::Integral => "integral",
            Scheme::Proportional => "proportional",
        })
    }
}

/// Feedback coefficients as the paper writes them.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Gains {
    /// The scheme the coefficients belong to.
    pub scheme: Scheme,
    /// Integral: $[T_0, \dots, T_v]$ (eq. 20); proportional: the one gain $T$ (eq. 24).
    pub t: Vec<f64>,
}

/// The feedback $w = k_p r + k_i z$ as vectors over the observer rows.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Feedback {
    /// Proportional coefficients, one per row (length $k$).
    pub kp: Vec<f64>,
    /// Coefficients of the residual integral $z$, one per row (length $k$; all zero for the
    /// proportional scheme).
    pub ki: Vec<f64>,
    /// The 0-based row receiving the integral ($v - 1$), `None` for the proportional scheme.
    pub integral_row: Option<usize>,
}

/// Errors of pole placement, gain conversion and parsing.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FeedbackError {
    /// The fault row is outside $1 \le v \le k$ (or the order is zero).
    #[error("the fault row v = {v} must satisfy 1 ≤ v ≤ k = {order} (the observer order)")]
    FaultRow {
        /// Observer order $k$.
        order: usize,
        /// Fault row $v$ (1-based).
        v: usize,
    },
    /// The proportional scheme was asked for an observer of order above one.
    #[error(
        "proportional feedback (eq. 24) identifies faults only for first-order observers; \
         order {order} needs the integral scheme (eq. 19-22)"
    )]
    ProportionalOrder {
        /// The observer order given.
        order: usize,
    },
    /// The number of poles does not match the scheme.
    #[error("{reason}, got {got}")]
    PoleCount {
        /// Number of poles needed.
        expected: usize,
        /// Number of poles given.
        got: usize,
        /// Why that many, e.g. "order-3 observer with the fault in row 2 needs 3 poles (v + 1)".
        reason: String,
    },
    /// The number of gains does not match the scheme.
    #[error("{reason}, got {got}")]
    GainCount {
        /// Number of gains needed (the minimum when only the scheme is known).
        expected: usize,
        /// Number of gains given.
        got: usize,
        /// Why that many.
        reason: String,
    },
    /// A complex pole lacks its conjugate, so no real gains place it.
    #[error(
        "complex pole {pole} has no conjugate partner; \
         real gains need poles closed under conjugation"
    )]
    NotConjugate {
        /// The unmatched pole.
        pole: Complex64,
    },
    /// A pole with $\operatorname{Re} p \ge 0$ was requested.
    #[error("pole {pole} has Re ≥ 0 ({}); the error would not decay", stability_word(*pole))]
    UnstablePole {
        /// The offending pole.
        pole: Complex64,
    },
    /// The leading gain is zero.
    #[error("{}", zero_gain_message(*scheme))]
    ZeroGain {
        /// The scheme of the gains.
        scheme: Scheme,
    },
    /// A pole or gain is NaN or infinite.
    #[error("non-finite {what}")]
    NonFinite {
        /// Which value, e.g. "pole 2 (NaN+0i)".
        what: String,
    },
    /// The eigenvalue iteration on the companion matrix did not converge.
    #[error("the eigenvalue iteration on the companion matrix did not converge")]
    NoConvergence,
    /// Gains whose closed loop has a pole with $\operatorname{Re} p \ge 0$.
    #[error(
        "these gains place the pole {pole} with Re ≥ 0 ({}); the error would not decay",
        stability_word(*pole)
    )]
    UnstableGains {
        /// The first such pole.
        pole: Complex64,
    },
    /// The roots found do not rebuild the characteristic polynomial to working accuracy.
    #[error(
        "the poles of these gains cannot be computed reliably (the polynomial rebuilt from \
         them is off by {error:.1e}, relative, above {ROOT_TOLERANCE:.0e}): the gains span too \
         many orders of magnitude"
    )]
    InaccuratePoles {
        /// The largest relative error of a coefficient rebuilt from the poles.
        error: f64,
    },
}

/// The largest relative error of the characteristic polynomial rebuilt from its computed
/// poles (each coefficient against the size rounding gives it).
pub const ROOT_TOLERANCE: f64 = 1e-8;

fn stability_word(p: Complex64) -> &'static str {
    if p.re > 0.0 {
        "unstable"
    } else {
        "marginally stable"
    }
}

fn zero_gain_message(scheme: Scheme) -> &'static str {
    match scheme {
        Scheme::Integral => {
            "the leading gain T_0 is zero; it divides every feedback coefficient (eq. 22)"
        }
        Scheme::Proportional => "the gain T is zero, so there is no feedback (eq. 24)",
    }
}

/// The scheme of the paper for an observer of order `order` given `count` poles or gains.
///
/// # Returns
/// [`Scheme::Proportional`] for a first-order observer given one pole or gain (eq. 24),
/// [`Scheme::Integral`] otherwise (eq. 19–22; a first-order observer given two poles places
/// the integral scheme with v = 1).
///
/// # References
/// Section 4, the remark after eq. 14 and eq. 24.
pub fn scheme_for(order: usize, count: usize) -> Scheme {
    if order == 1 && count == 1 {
        Scheme::Proportional
    } else {
        Scheme::Integral
    }
}

/// Whether `count` poles or gains fit an observer of order `order` whose fault enters chain
/// row `v` (1-based): v + 1 for the integral scheme (eq. 20), or the one pole or gain of the
/// proportional scheme of a first-order observer (eq. 24), so 1 or 2 where k = 1.
pub fn fits(order: usize, v: usize, count: usize) -> bool {
    let scheme = scheme_for(order, count);
    check_structure(order, v, scheme).is_ok() && count == needed(v, scheme)
}

/// Whether every pole is finite with a strictly negative real part.
pub fn is_stable(poles: &[Complex64]) -> bool {
    poles
        .iter()
        .all(|p| p.re.is_finite() && p.im.is_finite() && p.re < 0.0)
}

/// Feedback gains placing the closed-loop poles of the error system.
///
/// # Parameters
/// - `poles`: the desired poles, closed under conjugation, all with $\operatorname{Re} p < 0$;
///   $v + 1$ of them for the integral scheme, one (real) for the proportional one.
/// - `order`: observer order $k$.
/// - `v`: 1-based row the fault enters, $1 \le v \le k$.
/// - `scheme`: [`Scheme::Proportional`] requires $k = 1$.
///
/// # Returns
/// Integral: $[T_0, \dots, T_v]$ with $T_0 s^{v+1} + \dots + T_v s + 1 = \prod (1 - s/p_i)$;
/// proportional: the one gain $T = -p$.
///
/// # References
/// Eq. 19–22 (integral), eq. 24 (proportional), eq. 27 (the paper's values).
pub fn place(
    poles: &[Complex64],
    order: usize,
    v: usize,
    scheme: Scheme,
) -> Result<Gains, FeedbackError> {
    check_structure(order, v, scheme)?;
    let expected = needed(v, scheme);
    if poles.len() != expected {
        return Err(FeedbackError::PoleCount {
            expected,
            got: poles.len(),
            reason: count_reason("pole", order, v, scheme),
        });
    }
    for (i, p) in poles.iter().enumerate() {
        if !(p.re.is_finite() && p.im.is_finite()) {
            return Err(FeedbackError::NonFinite {
                what: format!("pole {} ({p})", i + 1),
            });
        }
        if p.re >= 0.0 {
            return Err(FeedbackError::UnstablePole { pole: *p });
        }
    }
    let poly = real_factors(poles)?
        .iter()
        .fold(vec![1.0], |acc, f| poly_mul(&acc, f));
    let t = match scheme {
        // ∏(1 − s/p) ends in the constant 1; the gains are the other coefficients.
        Scheme::Integral => poly[..poly.len() - 1].to_vec(),
        // s + T = 0 at s = p; real_factors has checked that p is real.
        Scheme::Proportional => vec![-poles[0].re],
    };
    Ok(Gains { scheme, t })
}

/// The closed-loop poles produced by the given gains.
///
/// Gains with $T_0 < 0$ or an unstable polynomial are not an error: the poles are reported
/// as they are, and [`is_stable`] tells whether they decay.
///
/// # Parameters
/// - `g`: gains; at least $[T_0, T_1]$ for the integral scheme, exactly the one gain $T$ for the
///   proportional one.
///
/// # Returns
/// The roots of [`characteristic`]`(g)`, from the eigenvalues of the (scaled) companion
/// matrix polished by Newton's method on the polynomial, sorted by (re, im).
///
/// # References
/// Eq. 20 (integral polynomial), eq. 24 (proportional).
pub fn poles(g: &Gains) -> Result<Vec<Complex64>, FeedbackError> {
    check_gains(g)?;
    let mut roots = match g.scheme {
        Scheme::Proportional => vec![Complex64::new(-g.t[0], 0.0)],
        Scheme::Integral => poly_roots(&characteristic(g))?,
    };
    roots.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
    Ok(roots)
}

/// Coefficients of the closed-loop characteristic polynomial P(s), highest degree first,
/// normalised to the constant term 1 (the reverse of [`lda_kernel::law::closed_loop_polynomial`],
/// which the observers' regressor filter uses).
///
/// Integral: $[T_0, T_1, \dots, T_v, 1]$ for $T_0 s^{v+1} + \dots + T_v s + 1$ (eq. 20).
/// Proportional: $[1/T, 1]$ for $1 + s/T$ (eq. 24). The gains are not validated.
pub fn characteristic(g: &Gains) -> Vec<f64> {
    let mut c: Vec<f64> =
        lda_kernel::law::closed_loop_polynomial(g.scheme == Scheme::Integral, &g.t).collect();
    c.reverse();
    c
}

/// The feedback vectors $w = k_p r + k_i z$ realising the gains in an observer.
///
/// # Parameters
/// - `g`: gains for `v` ($v + 1$ integral gains, one proportional gain).
/// - `order`: observer order $k$.
/// - `v`: 1-based fault row.
///
/// # Returns
/// Integral: $k_{p,n} = T_n / T_0$ for $n = 1 \dots v$, $k_{i,v} = 1/T_0$, zero elsewhere;
/// proportional: $k_p = (T)$, $k_i = (0)$.
///
/// # References
/// Eq. 22–24.
pub fn feedback(g: &Gains, order: usize, v: usize) -> Result<Feedback, FeedbackError> {
    check_structure(order, v, g.scheme)?;
    let expected = needed(v, g.scheme);
    if g.t.len() != expected {
        return Err(FeedbackError::GainCount {
            expected,
            got: g.t.len(),
            reason: count_reason("gain", order, v, g.scheme),
        });
    }
    check_gains(g)?;
    let mut kp = vec![0.0; order];
    let mut ki = vec![0.0; order];
    match g.scheme {
        Scheme::Proportional => {
            kp[0] = g.t[0];
            Ok(Feedback {
                kp,
                ki,
                integral_row: None,
            })
        }
        Scheme::Integral => {
            let t0 = g.t[0];
            for (k, t) in kp.iter_mut().zip(&g.t[1..]) {
                *k = t / t0;
            }
            ki[v - 1] = 1.0 / t0;
            Ok(Feedback {
                kp,
                ki,
                integral_row: Some(v - 1),
            })
        }
    }
}

/// The error-system matrix with the feedback closed.
///
/// Integral scheme (`fb.integral_row` set): $(k+1) \times (k+1)$ on $(e, z)$,
/// $\begin{bmatrix} F_{\ast} - k_p C_{\ast} & -k_i \cr  C_{\ast} & 0 \end{bmatrix}$; proportional:
/// $k \times k$, $F_{\ast} - k_p C_{\ast}$. Entries of `kp`, `ki` beyond their length count as zero.
///
/// # References
/// Eq. 17–18 with eq. 22–24.
pub fn closed_loop(order: usize, fb: &Feedback) -> Mat<f64> {
    let integral = fb.integral_row.is_some();
    let n = order + usize::from(integral);
    let gain = |v: &[f64], i: usize| v.get(i).copied().unwrap_or(0.0);
    Mat::from_fn(n, n, |i, j| {
        if i == order {
            return f64::from(u8::from(j == 0));
        }
        let shift = f64::from(u8::from(j == i + 1 && j < order));
        let p = if j == 0 { gain(&fb.kp, i) } else { 0.0 };
        let q = if j == order { gain(&fb.ki, i) } else { 0.0 };
        shift - p - q
    })
}

/// The 0-based observer rows that get no feedback at all.
///
/// These are the trailing rows with $k_p = k_i = 0$ — for the paper's schemes the rows past
/// the fault row $v$ (eq. 18: $w_{v+1} = \dots = w_k = 0$), whose errors stay at zero when the
/// initial conditions agree. Each contributes a zero eigenvalue to [`closed_loop`].
pub fn open_loop_rows(order: usize, fb: &Feedback) -> Vec<usize> {
    let fed = |i: usize| {
        fb.integral_row == Some(i)
            || fb.kp.get(i).is_some_and(|&x| x != 0.0)
            || fb.ki.get(i).is_some_and(|&x| x != 0.0)
    };
    let first = (0..order).rev().find(|&i| fed(i)).map_or(0, |i| i + 1);
    (first..order).collect()
}

/// The residual feedback of one observer: $w = k_p r + k_i z$, $z = \int r\ dt$, with the
/// poles and gains it realises.
#[derive(Debug, Clone, PartialEq)]
pub struct FeedbackDesign {
    /// Integral (eq. 22–23) or proportional (eq. 24).
    pub scheme: Scheme,
    /// The closed-loop poles, sorted by (re, im).
    pub poles: Vec<Complex64>,
    /// The gains T₀ … T_v, or the one gain T of a proportional scheme.
    pub gains: Vec<f64>,
    /// k_p and k_i per observer row, and the row of the integral.
    pub feedback: Feedback,
    /// Whether every pole has a negative real part.
    pub stable: bool,
}

impl FeedbackDesign {
    /// The feedback `spec` realises in an observer of order `order` whose fault enters
    /// chain row `entry_row` (0-based); the scheme follows [`scheme_for`].
    ///
    /// # Errors
    /// Poles or gains that do not fit the observer ([`place`], [`poles`], [`feedback`]).
    pub fn new(spec: &FeedbackSpec, order: usize, entry_row: usize) -> Result<Self, FeedbackError> {
        let v = entry_row + 1;
        let scheme = scheme_for(order, spec.len());
        let (gains, poles) = match spec {
            FeedbackSpec::Poles(p) => (place(p, order, v, scheme)?, p.clone()),
            FeedbackSpec::Gains(t) => {
                let g = Gains {
                    scheme,
                    t: t.clone(),
                };
                let p = poles(&g)?;
                // Refused as unstable poles are: an observer that diverges measures nothing.
                if let Some(pole) = p.iter().find(|p| !is_stable(std::slice::from_ref(*p))) {
                    return Err(FeedbackError::UnstableGains { pole: *pole });
                }
                (g, p)
            }
        };
        let fb = feedback(&gains, order, v)?;
        Ok(FeedbackDesign {
            scheme,
            stable: is_stable(&poles),
            poles,
            gains: gains.t,
            feedback: fb,
        })
    }

    /// P(s) of the closed loop, constant term first (the regressor filter of the observer).
    pub fn polynomial(&self) -> Vec<f64> {
        lda_kernel::law::closed_loop_polynomial(self.scheme == Scheme::Integral, &self.gains)
            .collect()
    }
}

impl Serialize for FeedbackDesign {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let fb = &self.feedback;
        let rows: Vec<[f64; 2]> = fb.kp.iter().zip(&fb.ki).map(|(a, b)| [*a, *b]).collect();
        let poles: Vec<[f64; 2]> = self.poles.iter().map(|p| [p.re, p.im]).collect();
        let mut st = s.serialize_struct("FeedbackDesign", 6)?;
        st.serialize_field("scheme", &self.scheme)?;
        st.serialize_field("poles", &poles)?;
        st.serialize_field("T", &self.gains)?;
        st.serialize_field("feedback", &rows)?;
        st.serialize_field("integral_row", &fb.integral_row.map(|r| r + 1))?;
        st.serialize_field("stable", &self.stable)?;
        st.end()
    }
}

fn needed(v: usize, scheme: Scheme) -> usize {
    match scheme {
        Scheme::Integral => v + 1,
        Scheme::Proportional => 1,
    }
}

fn count_reason(noun: &str, order: usize, v: usize, scheme: Scheme) -> String {
    match scheme {
        Scheme::Integral => format!(
            "order-{order} observer with the fault in row {v} needs {} {noun}s (v + 1, eq. 20)",
            v + 1
        ),
        Scheme::Proportional => {
            format!("order-1 observer with proportional feedback needs 1 {noun} (eq. 24)")
        }
    }
}

fn check_structure(order: usize, v: usize, scheme: Scheme) -> Result<(), FeedbackError> {
    if v == 0 || v > order {
        return Err(FeedbackError::FaultRow { order, v });
    }
    if scheme == Scheme::Proportional && order != 1 {
        return Err(FeedbackError::ProportionalOrder { order });
    }
    Ok(())
}

/// Count, finiteness and a nonzero leading gain; the rest may be anything.
fn check_gains(g: &Gains) -> Result<(), FeedbackError> {
    let (ok, reason) = match g.scheme {
        Scheme::Integral => (
            g.t.len() >= 2,
            "integral feedback needs at least 2 gains T_0, T_1 (v ≥ 1, eq. 20)",
        ),
        Scheme::Proportional => (
            g.t.len() == 1,
            "proportional feedback needs exactly 1 gain T (eq. 24)",
        ),
    };
    if !ok {
        return Err(FeedbackError::GainCount {
            expected: if g.scheme == Scheme::Integral { 2 } else { 1 },
            got: g.t.len(),
            reason: reason.to_string(),
        });
    }
    if let Some(i) = g.t.iter().position(|t| !t.is_finite()) {
        return Err(FeedbackError::NonFinite {
            what: format!("gain T_{i} = {}", g.t[i]),
        });
    }
    if g.t[0] == 0.0 {
        return Err(FeedbackError::ZeroGain { scheme: g.scheme });
    }
    Ok(())
}

/// Real factors $(1 - s/p)$ or $(1 - s/p)(1 - s/\bar p)$, highest degree first.
///
/// Pairing conjugates before multiplying keeps every coefficient exactly real.
fn real_factors(poles: &[Complex64]) -> Result<Vec<Vec<f64>>, FeedbackError> {
    let mut used = vec![false; poles.len()];
    let mut factors = Vec::with_capacity(poles.len());
    for i in 0..poles.len() {
        if used[i] {
            continue;
        }
        used[i] = true;
        let p = poles[i];
        let tol = CONJ_RTOL * p.norm();
        if p.im.abs() <= tol {
            factors.push(vec![-1.0 / p.re, 1.0]);
            continue;
        }
        let partner = (i + 1..poles.len())
            .filter(|&j| !used[j] && (poles[j] - p.conj()).norm() <= tol)
            .min_by(|&a, &b| {
                let da = (poles[a] - p.conj()).norm();
                da.total_cmp(&(poles[b] - p.conj()).norm())
            })
            .ok_or(FeedbackError::NotConjugate { pole: p })?;
        used[partner] = true;
        let q = poles[partner];
        let (re, im) = ((p.re + q.re) / 2.0, (p.im.abs() + q.im.abs()) / 2.0);
        let m2 = re * re + im * im;
        factors.push(vec![1.0 / m2, -2.0 * re / m2, 1.0]);
    }
    Ok(factors)
}

fn poly_mul(a: &[f64], b: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; a.len() + b.len() - 1];
    for (i, x) in a.iter().enumerate() {
        for (j, y) in b.iter().enumerate() {
            out[i + j] += x * y;
        }
    }
    out
}

/// Value and derivative of a real polynomial (highest degree first) at a complex point.
fn horner(c: &[f64], z: Complex64) -> (Complex64, Complex64) {
    let mut p = Complex64::new(0.0, 0.0);
    let mut dp = Complex64::new(0.0, 0.0);
    for &a in c {
        dp = dp * z + p;
        p = p * z + a;
    }
    (p, dp)
}

/// Roots of a real polynomial with nonzero leading and constant coefficients.
fn poly_roots(c: &[f64]) -> Result<Vec<Complex64>, FeedbackError> {
    let n = c.len() - 1;
    // Substituting s = σx with σ = |c_n/c_0|^{1/n} puts the roots near the unit circle, so the
    // companion matrix is well scaled even when T_0 ≈ 1e-6 and the constant is 1.
    let sigma = (c[n] / c[0]).abs().powf(1.0 / n as f64);
    let sigma = if sigma.is_finite() && sigma > 0.0 {
        sigma
    } else {
        1.0
    };
    let a: Vec<f64> = (1..=n)
        .map(|i| c[i] / c[0] / sigma.powi(i as i32))
        .collect();
    if a.iter().any(|x| !x.is_finite()) {
        return Err(FeedbackError::NonFinite {
            what: "coefficient after dividing by T_0 (T_0 too small)".into(),
        });
    }
    let companion = Mat::from_fn(n, n, |i, j| match i {
        0 => -a[j],
        _ => f64::from(u8::from(j + 1 == i)),
    });
    let eig = companion
        .eigenvalues()
        .map_err(|_| FeedbackError::NoConvergence)?;
    let roots: Vec<Complex64> = eig.into_iter().map(|x| polish(c, x * sigma)).collect();
    let error = rebuild_error(c, &roots);
    if error <= ROOT_TOLERANCE {
        Ok(roots)
    } else {
        Err(FeedbackError::InaccuratePoles { error })
    }
}

/// How far $c_0 \prod (s - z_i)$ is from the polynomial `c` (highest degree first), each
/// coefficient relative to $|c_i| + |c_0| e_i(|z|)$, the size rounding gives it: a root
/// missed or repeated shows here even where every root found solves $P(z) = 0$.
fn rebuild_error(c: &[f64], roots: &[Complex64]) -> f64 {
    let mut rebuilt = vec![Complex64::new(c[0], 0.0)];
    let mut bound = vec![c[0].abs()];
    for z in roots {
        rebuilt.push(Complex64::new(0.0, 0.0));
        bound.push(0.0);
        for i in (1..rebuilt.len()).rev() {
            let prev = rebuilt[i - 1];
            rebuilt[i] -= prev * z;
            bound[i] += bound[i - 1] * z.norm();
        }
    }
    c.iter()
        .zip(rebuilt.iter().zip(&bound))
        .map(|(ci, (ri, bi))| (ri - ci).norm() / (ci.abs() + bi))
        .fold(
            0.0f64,
            |a, e| if e.is_nan() { f64::INFINITY } else { a.max(e) },
        )
}

/// Newton's method on the polynomial, keeping only steps that reduce |p|.
///
/// The eigenvalues are backward stable for the companion matrix, not for the polynomial;
/// a few Newton steps recover full relative accuracy for simple roots.
fn polish(c: &[f64], mut z: Complex64) -> Complex64 {
    let (mut pz, _) = horner(c, z);
    for _ in 0..NEWTON_STEPS {
        let (_, dp) = horner(c, z);
        if dp.norm() == 0.0 {
            break;
        }
        let next = z - pz / dp;
        let (pn, _) = horner(c, next);
        // NaN compares as unordered and also stops the iteration.
        if pn.norm().partial_cmp(&pz.norm()) != Some(std::cmp::Ordering::Less) {
            break;
        }
        let done = (next - z).norm() <= f64::EPSILON * next.norm();
        z = next;
        pz = pn;
        if done {
            break;
        }
    }
    z
}
