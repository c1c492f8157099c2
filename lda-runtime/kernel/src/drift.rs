//! Drift-free identification: the fault size jointly with the offsets of the open-loop rows
//! and the sensor biases, so that a constant nuisance no longer passes for a fault.
//!
//! A row past the fault's entry row integrates its inputs open loop, so a sensor bias b or
//! an initial error e₀ of that row reaches the additive estimate as a nuisance that grows or
//! stays, whatever the fault. The observer's error dynamics are linear in (b, e₀), so their
//! effect is $\sum_i c_i s_i(t)$, with $s_i$ the response of $\hat d$ to a unit bias of one
//! sensor or a unit initial error of one open-loop row (propagated beside the observer) and
//! $c_i$ the unknown constants:
//! $$\hat d(t) = \theta(t)\ \psi_f(t) + \sum_i c_i\ s_i(t).$$
//! A constant size is indistinguishable from such an offset as long as ψ keeps its sign, but
//! the regressors of friction (−sign(ȧ)/H) and of a resistance (−I/L) change sign or shape,
//! and the $s_i$ do not.
//!
//! The unknowns $x = (\theta, c_1 \dots c_m)$ follow by recursive least squares with
//! forgetting in the direction of θ only: θ may move (a random walk of variance
//! $q = (\Delta t/(\tau\ \psi_{\text{ref}}))^2$ per sample), the $c_i$ are constants and are
//! never forgotten. This is the Kalman filter of that model, written in information form
//! $(\Lambda, \eta)$, $\Lambda x = \eta$, which needs no prior: each sample
//! $$\Lambda \leftarrow \Lambda - \frac{q}{1 + q\Lambda_{00}}\ \Lambda e_0 e_0^T \Lambda,
//! \quad \eta \leftarrow \eta - \frac{q\ \eta_0}{1 + q\Lambda_{00}}\ \Lambda e_0,
//! \qquad \Lambda \leftarrow \Lambda + \varphi\varphi^T,\quad \eta \leftarrow \eta + \varphi\ \hat d,$$
//! with $\varphi = (\psi_f, s_1 \dots s_m)$, the update skipped while the division is held
//! (unexcited: the regressors carry no information there). The estimate at time t minimises
//! $\sum_k (\hat d_k - \varphi_k^T x_k)^2 + (\tau/\Delta t)^2 \sum_k ((\theta_k - \theta_{k-1})\psi_{\text{ref}})^2$ with constant c:
//! the size may change on the time scale τ, a nuisance never. Fault free (or with the true
//! c) the data fit exactly with a piecewise-constant θ, so ĉ stays at the true constants; a
//! wrong ĉ would make θ jump by $2\delta c\ s/\psi$ at every reversal of ψ.
//!
//! The size itself is the guarded division of the corrected estimate,
//! $\hat\theta = (\hat d - \sum_i \hat c_i s_i)/\psi_f$ ([`Estimator`]): no lag beyond the
//! divide law's, the divide law exactly where ĉ = 0. A random walk (integrated white noise)
//! is no constant nuisance: it is not removed.

use crate::law::Estimator;
use crate::{Buffer, Real};

/// The drift-free identification law of one observer with `m` nuisance signals: vectors of
/// `m + 1` entries in `V`, the information matrix in `M` (`(m + 1)²`, row-major).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriftFree<R: Real, V: Buffer<R>, M: Buffer<R>> {
    /// The guarded division and its hold.
    pub est: Estimator<R>,
    /// $1/(\tau\ \psi_{\text{ref}})$: θ's random walk is $q = (\Delta t \cdot$ `rate`$)^2$ per sample.
    pub rate: R,
    info: M,
    eta: V,
    /// (θ, ĉ) of the last sample.
    x: V,
    /// Cholesky scratch.
    chol: M,
    last_t: R,
}

impl<R: Real, V: Buffer<R>, M: Buffer<R>> DriftFree<R, V, M> {
    /// A fresh law for `nuisances` signals: no information yet (ĉ = 0, so the divide law
    /// until the data say otherwise). `tracking_s` is τ, `psi_ref` a typical |ψ|.
    pub fn new(est: Estimator<R>, nuisances: usize, tracking_s: R, psi_ref: R) -> Self {
        let n = nuisances + 1;
        DriftFree {
            est,
            rate: R::ONE / (tracking_s * psi_ref),
            info: M::filled(R::ZERO, n * n),
            eta: V::filled(R::ZERO, n),
            x: V::filled(R::ZERO, n),
            chol: M::filled(R::ZERO, n * n),
            last_t: R::NAN,
        }
    }

    /// Forget everything learnt (a restart of the observer): no information, the estimator
    /// fresh.
    pub fn restart(&mut self) {
        self.est = Estimator::new(self.est.min_excitation, self.est.hold_s);
        for v in [self.info.as_mut(), self.eta.as_mut(), self.x.as_mut()] {
            v.iter_mut().for_each(|x| *x = R::ZERO);
        }
        self.last_t = R::NAN;
    }

    /// The current estimates (θ of the regression, then ĉ₁ … ĉ_m).
    pub fn coefficients(&self) -> &[R] {
        self.x.as_ref()
    }

    /// The size at time `t` from the additive estimate `d_hat`, the lag-matched regressor
    /// `psi_f`, the nuisance signals `s` (m of them) and the excitation; whether it was
    /// computed (true) or held. A sample of another length than the law's is ignored by the
    /// regression.
    #[inline]
    pub fn update(&mut self, t: R, d_hat: R, psi_f: R, s: &[R], excitation: R) -> (R, bool) {
        let step = t - self.last_t;
        self.last_t = t;
        let excited = self.est.admit(t, excitation);
        let n = self.eta.as_ref().len();
        let finite = d_hat.is_finite() && psi_f.is_finite() && s.iter().all(|v| v.is_finite());
        if excited && finite && s.len() + 1 == n {
            self.forget(step);
            self.accumulate(d_hat, psi_f, s);
            self.solve();
        }
        let mut d = d_hat;
        for (c, v) in self.x.as_ref().iter().skip(1).zip(s) {
            d -= *c * *v;
        }
        self.est.divide(d, psi_f, excited)
    }

    /// θ's random walk over one sample interval `dt`.
    #[inline]
    fn forget(&mut self, dt: R) {
        let q = dt * self.rate * (dt * self.rate);
        if !(q > R::ZERO && q.is_finite()) {
            return;
        }
        let (info, eta) = (self.info.as_mut(), self.eta.as_mut());
        let n = eta.len();
        let f = R::ONE / (R::ONE + q * info[0]);
        let g = q * f;
        let eta0 = eta[0];
        for i in 1..n {
            let li0 = info[i * n];
            eta[i] -= g * li0 * eta0;
            for j in 1..n {
                info[i * n + j] -= g * li0 * info[j];
            }
        }
        eta[0] = eta0 * f;
        for v in &mut info[..n] {
            *v *= f;
        }
        for i in 1..n {
            info[i * n] = info[i];
        }
    }

    /// Λ += φφᵀ, η += φ d̂.
    #[inline]
    fn accumulate(&mut self, d_hat: R, psi_f: R, s: &[R]) {
        let (info, eta) = (self.info.as_mut(), self.eta.as_mut());
        let n = eta.len();
        let phi = |i: usize| if i == 0 { psi_f } else { s[i - 1] };
        for i in 0..n {
            let pi = phi(i);
            eta[i] += pi * d_hat;
            for j in 0..n {
                info[i * n + j] += pi * phi(j);
            }
        }
    }

    /// x = (Λ + εD)⁻¹η by Cholesky, D = diag(Λ) on the nuisance coefficients: the ridge
    /// keeps near-collinear nuisances (two sensors whose biases both show as an offset) from
    /// amplifying each other, and while θ alone explains the data ĉ = 0 (not a split of the
    /// data between θ and c). A direction without information gets x = 0.
    #[inline]
    fn solve(&mut self) {
        let (info, eta) = (self.info.as_ref(), self.eta.as_ref());
        let (a, x) = (self.chol.as_mut(), self.x.as_mut());
        let n = eta.len();
        let ridge = R::ONE + R::from_f64(RIDGE);
        for i in 0..n {
            for j in 0..n {
                a[i * n + j] = info[i * n + j];
            }
            // θ is not regularised: where it alone explains the data, ĉ = 0 exactly.
            let scale = if i == 0 { R::ONE } else { ridge };
            a[i * n + i] = if info[i * n + i] > R::ZERO {
                info[i * n + i] * scale
            } else {
                R::ONE
            };
        }
        // In place: the lower triangle becomes L with LLᵀ = A.
        for j in 0..n {
            let mut d = a[j * n + j];
            for k in 0..j {
                d -= a[j * n + k] * a[j * n + k];
            }
            // Not positive definite (round-off, or NaN): keep the last estimate.
            if d.partial_cmp(&R::ZERO) != Some(core::cmp::Ordering::Greater) {
                return;
            }
            let l = d.sqrt();
            a[j * n + j] = l;
            for i in j + 1..n {
                let mut v = a[i * n + j];
                for k in 0..j {
                    v -= a[i * n + k] * a[j * n + k];
                }
                a[i * n + j] = v / l;
            }
        }
        for i in 0..n {
            let mut v = eta[i];
            for k in 0..i {
                v -= a[i * n + k] * x[k];
            }
            x[i] = v / a[i * n + i];
        }
        for i in (0..n).rev() {
            let mut v = x[i];
            for k in i + 1..n {
                v -= a[k * n + i] * x[k];
            }
            x[i] = v / a[i * n + i];
        }
    }
}

/// The relative ridge ε on the diagonal of Λ.
const RIDGE: f64 = 1e-9;

#[cfg(test)]
mod tests {
    use super::*;

    type Law = DriftFree<f64, [f64; 3], [f64; 9]>;

    /// A reversing regressor, a ramp and a constant nuisance (`c`), a size that steps: each
    /// sample's (true size, estimate, excited) to `check`.
    fn run(
        law: &mut Law,
        c: [f64; 2],
        size: impl Fn(f64) -> f64,
        mut check: impl FnMut(usize, f64, f64, bool),
    ) {
        let dt = 1e-3;
        for k in 0..20_000 {
            let t = k as f64 * dt;
            let psi = if (t % 4.0) < 2.0 { 0.5 } else { -0.5 };
            let s = [3.0 * t, 1.0 + 0.1 * (0.3 * t).sin()];
            let d = size(t) * psi + c[0] * s[0] + c[1] * s[1];
            let (est, excited) = law.update(t, d, psi, &s, psi);
            check(k, size(t), est, excited);
        }
    }

    #[test]
    fn a_constant_nuisance_is_found_and_removed() {
        let mut law = Law::new(Estimator::new(0.1, 0.0), 2, 0.005, 0.5);
        let c = [0.01, -0.3];
        let size = |t: f64| if (5.0..15.0).contains(&t) { 0.02 } else { 0.0 };
        // From the first reversal on the size is within 1 % of the fault (the steps of the
        // size, which no constant nuisance can make, move ĉ a little: 0.15 % at most).
        let mut worst = 0.0f64;
        run(&mut law, c, size, |k, s, e, _| {
            if k > 2100 {
                worst = worst.max((s - e).abs());
            }
        });
        assert!(worst < 0.01 * 0.02, "worst error {worst}");
        let x = law.coefficients();
        let near = |a: f64, b: f64| (a - b).abs() <= 1e-3 * b.abs();
        assert!(near(x[1], c[0]) && near(x[2], c[1]), "{x:?}");
    }

    #[test]
    fn without_nuisance_it_is_the_divide_law() {
        // A constant size is the divide law: to 1e-9 from the first reversal on, to 1e-4
        // before it, where ψ and the constant nuisance are collinear and the ridge decides.
        let mut law = Law::new(Estimator::new(0.1, 0.0), 2, 0.005, 0.5);
        run(
            &mut law,
            [0.0, 0.0],
            |_| 0.02,
            |k, s, e, _| {
                let tol = if k < 2000 { 1e-4 } else { 1e-9 };
                assert!((s - e).abs() <= tol * s, "{k}: {s} {e}");
            },
        );
        // A size that moves all the time is no constant θ: between reversals its trend looks
        // like the ramp nuisance, so ĉ leaves 0 until reversals tell them apart.
        let mut law = Law::new(Estimator::new(0.1, 0.0), 2, 0.005, 0.5);
        let size = |t: f64| 0.02 * (1.0 + 0.5 * (0.7 * t).sin());
        let mut worst = 0.0f64;
        run(&mut law, [0.0, 0.0], size, |k, s, e, _| {
            if k > 6100 {
                worst = worst.max((s - e).abs() / s);
            }
        });
        assert!(worst <= 3e-3, "{worst}");
    }

    #[test]
    fn held_samples_teach_nothing_and_nothing_escapes() {
        let mut law = Law::new(Estimator::new(0.1, 0.0), 2, 0.05, 0.5);
        // Unexcited: held at 0, no information gathered.
        assert_eq!(law.update(0.0, 5.0, 1.0, &[1.0, 2.0], 0.0), (0.0, false));
        assert_eq!(law.coefficients(), &[0.0; 3]);
        // Non-finite samples and a wrong length are not regressed on.
        for (d, s) in [(f64::NAN, [1.0, 1.0]), (1.0, [f64::INFINITY, 1.0])] {
            let (size, _) = law.update(0.1, d, 1.0, &s, 1.0);
            assert!(size.is_finite() || size == 0.0);
        }
        assert_eq!(law.coefficients(), &[0.0; 3]);
        let (size, excited) = law.update(0.2, 1.0, 1.0, &[1.0], 1.0);
        assert!(excited && size == 1.0 && law.coefficients() == [0.0; 3]);
    }
}
