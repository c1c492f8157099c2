//! What a [`Local`] does to the estimate: its marginal modes, the offset or drift of a
//! constant forcing, and the stationary RMS or random walk of white noise held between samples
//! (the discrete Lyapunov equation on the stable part).

use super::linearize::{Local, Spectrum};
use super::{Bias, Noise};
use crate::linalg::matrix_functions::{discrete_lyapunov, expm};
use crate::linalg::nullspace::{null_space_equilibrated, pinv, RANK_RTOL};
use faer::prelude::Solve;
use faer::Mat;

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

    /// Whether output `m` does not reach the error or the estimate at all (an output the
    /// observer does not read): its every response is then exactly zero, with no null space,
    /// exponential or Lyapunov solve per output (a model of many parts has many such outputs).
    fn unread(&self, m: usize) -> bool {
        self.d[m] == 0.0 && (0..self.a.nrows()).all(|i| self.b[(i, m)] == 0.0)
    }

    /// As [`Local::bias`] with a fault of size `delta` present.
    pub fn bias_at(&self, m: usize, delta: f64) -> Bias {
        if self.unread(m) && self.spectrum().stable {
            return Bias::Offset { gain: 0.0 };
        }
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
        if self.unread(m) {
            return Noise::Stationary { rms: 0.0 };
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

    /// The discrete error dynamics of output `m` sampled every `dt` and held, on the stable
    /// invariant part: $(A_d, b_d, c, d)$ with $e_{k+1} = A_d e_k + b_d w_k$,
    /// $\delta\hat d_k = c\,e_k + d\,w_k$ (a fault of size `delta` present).
    fn sampled(&self, m: usize, dt: f64, delta: f64) -> (Mat<f64>, Vec<f64>, Vec<f64>, f64) {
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
        (ad, bd, (0..n).map(|j| c[(0, j)]).collect(), self.d[m])
    }

    /// $|H(e^{j\omega})|^2$ of the estimate's response (d̂ units) to output `m` sampled every
    /// `dt` and held, at each ω (rad per sample) of `omegas`: what a coloured measurement
    /// error (an encoder's quantisation while the signal moves slowly) weighs. Its mean over
    /// ω ∈ [0, π] is the white-noise variance of [`Local::noise_at`]. `None` where that is
    /// not a stationary RMS (an unstable or integrating response).
    pub fn gain_squared(&self, m: usize, dt: f64, delta: f64, omegas: &[f64]) -> Option<Vec<f64>> {
        if !matches!(self.noise_at(m, dt, delta), Noise::Stationary { .. }) {
            return None;
        }
        if self.unread(m) {
            return Some(vec![0.0; omegas.len()]);
        }
        let (ad, bd, c, d) = self.sampled(m, dt, delta);
        let n = bd.len();
        // (e^{jω} I − A_d) x = b_d in real form: [[cI − A, −sI], [sI, cI − A]] [xr; xi] = [b; 0].
        let one = |w: f64| {
            let (sn, cs) = w.sin_cos();
            let k = Mat::from_fn(2 * n, 2 * n, |i, j| {
                let (bi, bj) = (i / n, j / n);
                let (i, j) = (i % n, j % n);
                let eye = f64::from(u8::from(i == j));
                match (bi, bj) {
                    (0, 0) | (1, 1) => cs * eye - ad[(i, j)],
                    (0, 1) => -sn * eye,
                    _ => sn * eye,
                }
            });
            let rhs = Mat::from_fn(2 * n, 1, |i, _| if i < n { bd[i] } else { 0.0 });
            let x = k.partial_piv_lu().solve(rhs);
            let re: f64 = d + (0..n).map(|i| c[i] * x[(i, 0)]).sum::<f64>();
            let im: f64 = (0..n).map(|i| c[i] * x[(n + i, 0)]).sum();
            re * re + im * im
        };
        Some(omegas.iter().map(|&w| one(w)).collect())
    }

    fn stationary(&self, m: usize, dt: f64, delta: f64) -> Noise {
        // On range A = ker Wᵀ, invariant and stable, where an input that does not reach the
        // marginal modes keeps the error.
        let (ad, bd, c, d) = self.sampled(m, dt, delta);
        match discrete_lyapunov(&ad, &bd) {
            Some(p) => {
                let c = Mat::from_fn(1, c.len(), |_, j| c[j]);
                let var = d * d + (&c * p * transpose(&c))[(0, 0)];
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
