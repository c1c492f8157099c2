//! The identification law: from the residual feedback to the size of the fault (eq. 21, 25).
//!
//! With the integral scheme the residual settles at zero and the integral $z = \int r\,dt$
//! carries the fault, $\hat d = z / (f_v T_0)$ (eq. 21); with the proportional scheme of a
//! first-order observer the residual itself does, $\hat d = T r / f_v$. The fault is a known
//! regressor times an unknown change, $d = \psi(x, \rho)\,\Delta$ (eq. 3), so
//! $$\hat\Delta = \hat d / \psi.$$
//! Near a zero of the excitation (a speed through `sign`, a current) the division carries no
//! information, and for `sign` regressors the fault itself jumps there, so the observer needs
//! a transient to re-converge. The estimate is therefore *held* while
//! $|\text{excitation}| < \varepsilon$ and for `hold_s` seconds after, and flagged unexcited;
//! it never becomes infinite or NaN.

use serde::Serialize;

/// How the additive fault follows from the feedback signals.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "from", rename_all = "snake_case")]
pub enum Additive {
    /// $\hat d = z \cdot$ `gain` with $z = \int r\,dt$, gain $= 1/(f_v T_0)$.
    Integral {
        /// 1/(f_v T₀).
        gain: f64,
    },
    /// $\hat d = r \cdot$ `gain`, gain $= T / f_v$.
    Residual {
        /// T / f_v.
        gain: f64,
    },
}

impl Additive {
    /// The law for feedback gains `t` (T₀…T_v, or the single T of the proportional scheme).
    ///
    /// Parameters: `integral` (which scheme), `t` (the gains), `fv` (the fault's coefficient
    /// in the entry row). Returns `None` when a division would be by zero.
    pub fn new(integral: bool, t: &[f64], fv: f64) -> Option<Additive> {
        let t0 = *t.first()?;
        let ok = |g: f64| g.is_finite().then_some(g);
        if integral {
            ok(1.0 / (fv * t0)).map(|gain| Additive::Integral { gain })
        } else {
            ok(t0 / fv).map(|gain| Additive::Residual { gain })
        }
    }

    /// $\hat d$ from the residual `r` and its integral `z`.
    pub fn estimate(&self, r: f64, z: f64) -> f64 {
        match *self {
            Additive::Integral { gain } => gain * z,
            Additive::Residual { gain } => gain * r,
        }
    }
}

/// The guard on the division by the regressor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Guard {
    /// ε: below this |excitation| the estimate is held.
    pub min_excitation: f64,
    /// Seconds the estimate stays held after the excitation returns.
    pub hold_s: f64,
}

/// One estimate of the physical size.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SizeEstimate {
    /// $\hat\Delta$ (held while unexcited).
    pub size: f64,
    /// Whether this sample was computed (true) or held (false).
    pub excited: bool,
}

/// The running size estimator: the last excited estimate and the end of the hold
/// ([`crate::kernel::Estimator`], the same code the generated observers run).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SizeEstimator {
    inner: crate::kernel::Estimator,
}

impl SizeEstimator {
    /// A fresh estimator; the held value starts at 0 (no fault known).
    pub fn new(guard: Guard) -> SizeEstimator {
        SizeEstimator {
            inner: crate::kernel::Estimator::new(guard.min_excitation, guard.hold_s),
        }
    }

    /// The estimate at time `t` from $\hat d$, the regressor ψ and the excitation.
    ///
    /// Held (and flagged) when |excitation| < ε (NaN counts as low), within `hold_s` after
    /// that, or when $\hat d/\psi$ is not finite; otherwise $\hat d/\psi$.
    pub fn update(&mut self, t: f64, d_hat: f64, regressor: f64, excitation: f64) -> SizeEstimate {
        let (size, excited) = self.inner.update(t, d_hat, regressor, excitation);
        SizeEstimate { size, excited }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integral_law_is_eq_21() {
        // d = (1/(f_v T0)) ∫r: with T0 = 1/90³, f_v = 2, z = 3e-6 gives 3e-6·90³/2.
        let law = Additive::new(true, &[1.0 / 729_000.0, 3.0 / 8100.0, 3.0 / 90.0], 2.0);
        let d = law.map(|l| l.estimate(123.0, 3e-6));
        assert!((d.unwrap_or(f64::NAN) - 3e-6 * 729_000.0 / 2.0).abs() < 1e-12);
    }

    #[test]
    fn proportional_law_is_eq_25() {
        // Eq. 25: R̃ = −r L T4 / I, with d3 = −(I/L)·ΔR and f_v = 1.
        let (l, t4, current, r) = (5e-4, 100.0, 0.7, 1.3e-3);
        let law = Additive::new(false, &[t4], 1.0).unwrap_or(Additive::Residual { gain: 0.0 });
        let mut est = SizeEstimator::new(Guard {
            min_excitation: 0.01,
            hold_s: 0.0,
        });
        let e = est.update(0.0, law.estimate(r, 0.0), -current / l, current);
        assert!(e.excited);
        assert!((e.size - (-r * l * t4 / current)).abs() <= 1e-15);
    }

    #[test]
    fn sign_regressor_matches_eq_25() {
        // Eq. 25: ΔM_cfg0 = −H sign(ȧ_g)/(f_v T0) ∫r for d1 = −sign(ȧ_g)/H · ΔM_cfg0.
        let (h, t0, fv, z) = (7.2, 1.372e-6, 1.0, -4.1e-9);
        let law = Additive::new(true, &[t0], fv).unwrap_or(Additive::Integral { gain: 0.0 });
        for speed in [0.3, -0.3] {
            let mut est = SizeEstimator::new(Guard {
                min_excitation: 0.01,
                hold_s: 0.0,
            });
            let e = est.update(1.0, law.estimate(0.0, z), -f64::signum(speed) / h, speed);
            let paper = -h * f64::signum(speed) / (fv * t0) * z;
            assert!((e.size - paper).abs() <= 1e-12 * paper.abs());
        }
    }

    #[test]
    fn guarded_division_holds_and_flags_at_a_zero() {
        let mut est = SizeEstimator::new(Guard {
            min_excitation: 0.05,
            hold_s: 0.1,
        });
        let first = est.update(0.0, 2.0, 4.0, 1.0);
        assert_eq!((first.size, first.excited), (0.5, true));
        // At and near the zero of the regressor: held, flagged, finite.
        for (t, reg, exc) in [
            (0.01, 0.0, 0.0),
            (0.02, 1e-300, 1e-300),
            (0.03, -0.02, -0.02),
        ] {
            let e = est.update(t, 2.0, reg, exc);
            assert_eq!((e.size, e.excited), (0.5, false), "t = {t}");
        }
        // Excited again, but within the hold after the last low sample (0.03 + 0.1).
        let e = est.update(0.12, 3.0, 1.0, 1.0);
        assert_eq!((e.size, e.excited), (0.5, false));
        let e = est.update(0.14, 3.0, 1.0, 1.0);
        assert_eq!((e.size, e.excited), (3.0, true));
    }

    #[test]
    fn non_finite_inputs_never_escape() {
        let mut est = SizeEstimator::new(Guard {
            min_excitation: 0.0,
            hold_s: 0.0,
        });
        for (d, reg, exc) in [
            (1.0, 0.0, 1.0),
            (f64::NAN, 1.0, 1.0),
            (1.0, 1.0, f64::NAN),
            (1e308, 1e-308, 1.0),
        ] {
            let e = est.update(0.0, d, reg, exc);
            assert!(e.size.is_finite() && !e.excited);
        }
        assert_eq!(Additive::new(true, &[0.0], 1.0), None);
        assert_eq!(Additive::new(false, &[1.0], 0.0), None);
    }
}
