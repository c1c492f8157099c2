//! Matrix functions: the exponential $e^M$ and the solution of the discrete Lyapunov equation
//! $P = A P A^T + b b^T$.

use faer::prelude::Solve;
use faer::Mat;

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
