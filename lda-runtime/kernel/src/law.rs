//! The identification law: from the residual feedback to the size of the fault (eq. 20, 21,
//! 24, 25 of Filaretov et al. 2017).
//!
//! With the integral scheme the residual settles at zero and $z = \int r\ dt$ carries the
//! fault, $\hat d = z/(f_v T_0)$ (eq. 21); with the proportional scheme of a first-order
//! observer the residual itself does, $\hat d = T r/f_v$. Either way $\hat d$ is the fault seen
//! through the closed loop, $\hat d = d/P(s)$, with
//! $$P(s) = T_0 s^{v+1} + T_1 s^v + \dots + T_v s + 1 \quad\text{or}\quad P(s) = 1 + s/T.$$
//! The fault is a known regressor times the unknown change, $d = \psi\ \Delta$ (eq. 3). The
//! paper divides $\hat d$ by ψ itself, which is wrong wherever ψ moves faster than the loop (a
//! current through zero, a speed reversal under `sign`); here ψ passes through the same
//! $1/P(s)$, $\psi_f = \psi/P(s)$ ([`filter_rate`]), and $\hat\Delta = \hat d/\psi_f$ is exact for a
//! constant size once the initial transient has passed. Near a zero of the excitation the
//! division carries no information: the size is held ([`Estimator`]).
//!
//! Detection ([`Alarm`]) decides on $\hat d$, not on the size: $\hat d$ is what the noise
//! analysis predicts (sensor noise reaches it through the observer's error dynamics, whatever
//! the regressor), and it stays meaningful where the division is held.

use crate::Real;

/// The closed-loop polynomial P(s), constant term first: $1, T_v, \dots, T_0$ for the integral
/// scheme (gains $T_0 \dots T_v$), $1, 1/T$ for the proportional one (gain `t[0]` = T).
pub fn closed_loop_polynomial<R: Real>(integral: bool, t: &[R]) -> impl Iterator<Item = R> + '_ {
    let proportional = (!integral).then(|| R::ONE / t.first().copied().unwrap_or(R::NAN));
    let integral = t.iter().rev().copied().filter(move |_| integral);
    core::iter::once(R::ONE).chain(integral).chain(proportional)
}

/// The rate of the regressor filter $\psi_f = \psi/P(s)$ in controllable form: `q` holds
/// $(\psi_f, \dot\psi_f, \dots)$, one entry per degree of P, `c` the coefficients of P constant
/// term first ([`closed_loop_polynomial`]); `out` gets $\dot q$:
/// $\dot q_j = q_{j+1}$, $\dot q_{m-1} = (\psi - \sum_j c_j q_j)/c_m$.
#[inline]
pub fn filter_rate<R: Real>(c: &[R], q: &[R], psi: R, out: &mut [R]) {
    let m = q.len().min(out.len()).min(c.len().saturating_sub(1));
    if m == 0 {
        return;
    }
    out[..m - 1].copy_from_slice(&q[1..m]);
    let mut lower = c[0] * q[0];
    for j in 1..m {
        lower += c[j] * q[j];
    }
    out[m - 1] = (psi - lower) / c[m];
}

/// The additive fault estimate: $\hat d = z/(f_v T_0)$ (integral scheme) or $T r/f_v$
/// (proportional); NaN where the gain is not finite.
#[inline]
pub fn additive<R: Real>(integral: bool, t0: R, fv: R, r: R, z: R) -> R {
    let (gain, w) = if integral {
        (R::ONE / (fv * t0), z)
    } else {
        (t0 / fv, r)
    };
    if gain.is_finite() {
        gain * w
    } else {
        R::NAN
    }
}

/// The excitation, zeroed while the lag-matched regressor ψ_f is far from ψ itself.
#[inline]
pub fn gate<R: Real>(excitation: R, psi: R, psi_f: R) -> R {
    if psi_f.abs() >= R::from_f64(0.5) * psi.abs() {
        excitation
    } else {
        R::ZERO
    }
}

/// The guarded division size = d̂ / ψ: held at its last value (and flagged unexcited) while
/// |excitation| < `min_excitation`, for `hold_s` after, and where the quotient is not finite.
/// It never becomes infinite or NaN.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimator<R> {
    /// Excitation below which the division is not trusted.
    pub min_excitation: R,
    /// Time (s) the estimate stays held after the excitation returns.
    pub hold_s: R,
    held: R,
    hold_until: R,
}

impl<R: Real> Estimator<R> {
    /// A fresh estimator (held value 0: no fault known).
    pub fn new(min_excitation: R, hold_s: R) -> Estimator<R> {
        Estimator {
            min_excitation,
            hold_s,
            held: R::ZERO,
            hold_until: R::NEG_INFINITY,
        }
    }

    /// The size at time `t` from $\hat d$, the regressor and the excitation, and whether it
    /// was computed (true) or held (false). NaN excitation counts as low.
    #[inline]
    pub fn update(&mut self, t: R, d_hat: R, regressor: R, excitation: R) -> (R, bool) {
        let admitted = self.admit(t, excitation);
        self.divide(d_hat, regressor, admitted)
    }

    /// Whether the excitation at time `t` admits the division (not low, not within the hold
    /// after a low sample); a low sample starts the hold.
    #[inline]
    #[allow(clippy::neg_cmp_op_on_partial_ord)] // a NaN time is not within a hold
    pub fn admit(&mut self, t: R, excitation: R) -> bool {
        let low = excitation.is_nan() || excitation.abs() < self.min_excitation;
        if low {
            self.hold_until = t + self.hold_s;
        }
        !low && !(t < self.hold_until)
    }

    /// The size d̂ / ψ where `admitted` and finite (then kept), else the held value.
    #[inline]
    pub fn divide(&mut self, d_hat: R, regressor: R, admitted: bool) -> (R, bool) {
        let size = d_hat / regressor;
        if !admitted || !size.is_finite() {
            return (self.held, false);
        }
        self.held = size;
        (size, true)
    }
}

/// The alarm decision of one observer on its additive estimate: at time `t` an alarm iff
/// `t >= arm_s` and $|\hat d| >$ `threshold`.
///
/// `threshold` is absolute, in the unit of $\hat d$ (the additive fault in the state
/// equation: size × regressor). A threshold that is not a positive number (NaN, 0, negative)
/// never alarms, as does +∞ ([`Alarm::off`], the default): a threshold of 0 would alarm on
/// any round-off, which is never what was meant. A NaN $\hat d$ or `t` never alarms (a
/// run stops on a non-finite estimate anyway); a NaN `arm_s` never arms.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Alarm<R> {
    /// Alarm where $|\hat d|$ exceeds this.
    pub threshold: R,
    /// No alarm before this time (s): the observer's start transient is not a fault.
    pub arm_s: R,
}

impl<R: Real> Alarm<R> {
    /// Alarm above `threshold` from `arm_s` on.
    pub fn new(threshold: R, arm_s: R) -> Alarm<R> {
        Alarm { threshold, arm_s }
    }

    /// No alarm ever: threshold +∞.
    pub fn off() -> Alarm<R> {
        Alarm::new(R::INFINITY, R::ZERO)
    }

    /// Whether the estimate `d_hat` of time `t` raises the alarm.
    #[inline]
    pub fn decide(&self, t: R, d_hat: R) -> bool {
        self.threshold > R::ZERO && t >= self.arm_s && d_hat.abs() > self.threshold
    }
}

impl<R: Real> Default for Alarm<R> {
    fn default() -> Alarm<R> {
        Alarm::off()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_integral_law_is_eq_21() {
        // d = (1/(f_v T0)) ∫r: with T0 = 1/90³, f_v = 2, z = 3e-6 gives 3e-6·90³/2.
        let d = additive(true, 1.0 / 729_000.0, 2.0, 123.0, 3e-6);
        assert!((d - 3e-6 * 729_000.0 / 2.0).abs() < 1e-12);
    }

    #[test]
    fn the_proportional_law_with_the_division_is_eq_25() {
        // Eq. 25: R̃ = −r L T4 / I, with d3 = −(I/L)·ΔR and f_v = 1.
        let (l, t4, current, r) = (5e-4, 100.0, 0.7, 1.3e-3);
        let mut est = Estimator::new(0.01, 0.0);
        let (size, excited) =
            est.update(0.0, additive(false, t4, 1.0, r, 0.0), -current / l, current);
        assert!(excited);
        assert!((size - (-r * l * t4 / current)).abs() <= 1e-15);
    }

    #[test]
    fn a_sign_regressor_gives_eq_25() {
        // Eq. 25: ΔM_cfg0 = −H sign(ȧ_g)/(f_v T0) ∫r for d1 = −sign(ȧ_g)/H · ΔM_cfg0.
        let (h, t0, fv, z) = (7.2, 1.372e-6, 1.0, -4.1e-9);
        for speed in [0.3f64, -0.3] {
            let mut est = Estimator::new(0.01, 0.0);
            let (size, _) = est.update(
                1.0,
                additive(true, t0, fv, 0.0, z),
                -speed.signum() / h,
                speed,
            );
            let paper = -h * speed.signum() / (fv * t0) * z;
            assert!((size - paper).abs() <= 1e-12 * paper.abs());
        }
    }

    #[test]
    fn the_division_holds_and_flags_at_a_zero() {
        let mut est = Estimator::new(0.05, 0.1);
        assert_eq!(est.update(0.0, 2.0, 4.0, 1.0), (0.5, true));
        for (t, reg, exc) in [
            (0.01, 0.0, 0.0),
            (0.02, 1e-300, 1e-300),
            (0.03, -0.02, -0.02),
        ] {
            assert_eq!(est.update(t, 2.0, reg, exc), (0.5, false), "t = {t}");
        }
        // Excited again, but within the hold after the last low sample (0.03 + 0.1).
        assert_eq!(est.update(0.12, 3.0, 1.0, 1.0), (0.5, false));
        assert_eq!(est.update(0.14, 3.0, 1.0, 1.0), (3.0, true));
    }

    #[test]
    fn non_finite_values_never_escape() {
        let mut est = Estimator::new(0.0, 0.0);
        for (d, reg, exc) in [
            (1.0, 0.0, 1.0),
            (f64::NAN, 1.0, 1.0),
            (1.0, 1.0, f64::NAN),
            (1e308, 1e-308, 1.0),
        ] {
            let (size, excited) = est.update(0.0, d, reg, exc);
            assert!(size.is_finite() && !excited);
        }
        assert!(additive(true, 0.0, 1.0, 1.0, 1.0).is_nan());
        assert!(additive(false, 1.0, 0.0, 1.0, 1.0).is_nan());
    }

    #[test]
    fn the_filter_follows_p_of_s() {
        // P(s) = T0 s² + T1 s + 1 from T = [T0, T1]: coefficients 1, T1, T0.
        let p: [f64; 3] = {
            let mut it = closed_loop_polynomial(true, &[0.25, 1.5]);
            [0, 1, 2].map(|_| it.next().unwrap_or(f64::NAN))
        };
        assert_eq!(p, [1.0, 1.5, 0.25]);
        let q: [f64; 2] = {
            let mut it = closed_loop_polynomial(false, &[4.0]);
            [0, 1].map(|_| it.next().unwrap_or(f64::NAN))
        };
        assert_eq!(q, [1.0, 0.25]);
        // At rest on ψ = 2 (q = (2, 0)) the filter stays; its step response solves P(s) q = ψ.
        let mut out = [0.0; 2];
        filter_rate(&p, &[2.0, 0.0], 2.0, &mut out);
        assert_eq!(out, [0.0, 0.0]);
        filter_rate(&p, &[1.0, 3.0], 2.0, &mut out);
        assert_eq!(out, [3.0, (2.0 - (1.0 + 1.5 * 3.0)) / 0.25]);
    }

    #[test]
    fn an_alarm_needs_the_arming_time_and_a_larger_estimate() {
        let a = Alarm::new(0.5f64, 1.0);
        // Armed from t = 1 on (inclusive); |d̂| strictly above the threshold, either sign.
        assert!(!a.decide(0.999, 10.0));
        assert!(a.decide(1.0, 0.51));
        assert!(a.decide(2.0, -0.51));
        assert!(!a.decide(2.0, 0.5));
        assert!(!a.decide(2.0, -0.5));
        assert!(!a.decide(2.0, 0.0));
    }

    #[test]
    fn alarms_that_cannot_mean_anything_stay_quiet() {
        // The default is off: +∞ is never exceeded, not even by +∞.
        assert_eq!(Alarm::<f64>::default(), Alarm::off());
        assert!(!Alarm::<f64>::off().decide(1e300, f64::INFINITY));
        // Thresholds that are not positive numbers never alarm.
        for h in [0.0, -0.0, -1.0, f64::NAN, f64::NEG_INFINITY] {
            assert!(!Alarm::new(h, 0.0).decide(1.0, 5.0), "threshold {h}");
        }
        // A NaN estimate, time or arming time never alarms.
        let a = Alarm::new(0.5, 0.0);
        assert!(!a.decide(1.0, f64::NAN));
        assert!(!a.decide(f64::NAN, 5.0));
        assert!(!Alarm::new(0.5, f64::NAN).decide(1.0, 5.0));
        // Armed from −∞: always; in f32 as in f64.
        assert!(Alarm::new(0.5f32, f32::NEG_INFINITY).decide(-1e30, 0.75));
        assert!(Alarm::new(0.5f64, f64::NEG_INFINITY).decide(-1e30, f64::INFINITY));
    }
}
