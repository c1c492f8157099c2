//! The checks of an observer: the relative residuals of eq. 8 ($C^{\ast}\Phi = NC$,
//! $\Phi F = F^{\ast}\Phi + M^{\ast}C$, $G^{\ast} = \Phi G$) and the reconstruction of a state
//! from $(x^{\ast}, y)$ that decides whether a term of B is admissible.

use super::observer::{Eq8Residual, Tolerances};
use crate::linalg::nullspace::pinv;
use crate::model::Evaluated;
use faer::Mat;

/// Express state s as $x_s = \alpha x^{\ast} + \beta y$ from $x^{\ast} = \Phi x$, $y = Cx$, or `None`.
///
/// Columns are equilibrated first (so the decision does not depend on units). Among the many
/// solutions where $[\Phi; C]$ has dependent rows, measurements are preferred: α is the
/// least-norm solution on the part of the state space that C does not see, and β takes the rest.
pub fn reconstruct(
    phi: &Mat<f64>,
    c: &Mat<f64>,
    s: usize,
    tol: &Tolerances,
) -> Option<(Vec<f64>, Vec<f64>)> {
    let n = c.ncols();
    let w: Vec<f64> = (0..n)
        .map(|j| {
            let norm = (0..phi.nrows()).map(|i| phi[(i, j)].powi(2)).sum::<f64>()
                + (0..c.nrows()).map(|i| c[(i, j)].powi(2)).sum::<f64>();
            if norm > 0.0 {
                1.0 / norm.sqrt()
            } else {
                1.0
            }
        })
        .collect();
    let phiw = Mat::from_fn(phi.nrows(), n, |i, j| phi[(i, j)] * w[j]);
    let cw = Mat::from_fn(c.nrows(), n, |i, j| c[(i, j)] * w[j]);
    let t = Mat::from_fn(1, n, |_, j| if j == s { w[j] } else { 0.0 });
    let cw_pinv = pinv(&cw, tol.rank);
    let proj = Mat::<f64>::identity(n, n) - &cw_pinv * &cw;
    let alpha = &(&t * &proj) * &pinv(&(&phiw * &proj), tol.rank);
    let beta = &(&t - &alpha * &phiw) * &cw_pinv;
    let resid = &t - &alpha * &phiw - &beta * &cw;
    if frob(&resid) > tol.zero * frob(&t) {
        return None;
    }
    Some((
        column(&alpha.transpose().to_owned(), 0),
        column(&beta.transpose().to_owned(), 0),
    ))
}

/// Entrywise |a|·|b|: the size of the terms of a product, for relative residuals.
pub(super) fn abs_product(a: &Mat<f64>, b: &Mat<f64>) -> Mat<f64> {
    Mat::from_fn(a.nrows(), b.ncols(), |i, j| {
        (0..a.ncols()).map(|l| (a[(i, l)] * b[(l, j)]).abs()).sum()
    })
}

/// Max over columns of (max |residual| in the column) / (max size of the terms in the column).
fn column_relative(resid: &Mat<f64>, size: &Mat<f64>) -> f64 {
    (0..resid.ncols())
        .map(|j| {
            let r = (0..resid.nrows())
                .map(|i| resid[(i, j)].abs())
                .fold(0.0, f64::max);
            let s = (0..size.nrows()).map(|i| size[(i, j)]).fold(0.0, f64::max);
            match (r == 0.0, s > 0.0) {
                (true, _) => 0.0,
                (false, true) => r / s,
                (false, false) => f64::INFINITY,
            }
        })
        .fold(0.0, f64::max)
}

/// Residuals of eq. 8 for given observer matrices at an evaluated point.
pub fn eq8_residuals(
    phi: &Mat<f64>,
    n_vec: &[f64],
    fstar: &Mat<f64>,
    mstar: &Mat<f64>,
    gstar: &Mat<f64>,
    ev: &Evaluated,
) -> Eq8Residual {
    let nrow = Mat::from_fn(1, n_vec.len(), |_, j| n_vec[j]);
    let nc = &nrow * &ev.c;
    let phi1 = Mat::from_fn(1, phi.ncols(), |_, j| phi[(0, j)]);
    let output = column_relative(&(&phi1 - &nc), &{
        let a = abs_product(&nrow, &ev.c);
        Mat::from_fn(1, phi.ncols(), |_, j| a[(0, j)] + phi1[(0, j)].abs())
    });
    let dyn_resid = phi * &ev.f - fstar * phi - mstar * &ev.c;
    let dyn_size = abs_product(phi, &ev.f) + abs_product(fstar, phi) + abs_product(mstar, &ev.c);
    let pg = phi * &ev.g;
    let in_size = abs_product(phi, &ev.g)
        + Mat::from_fn(gstar.nrows(), gstar.ncols(), |i, j| gstar[(i, j)].abs());
    Eq8Residual {
        output,
        dynamics: column_relative(&dyn_resid, &dyn_size),
        input: column_relative(&(gstar - &pg), &in_size),
    }
}

pub(super) fn column(m: &Mat<f64>, j: usize) -> Vec<f64> {
    (0..m.nrows()).map(|i| m[(i, j)]).collect()
}

/// Frobenius norm.
pub(super) fn frob(m: &Mat<f64>) -> f64 {
    let mut s = 0.0;
    for j in 0..m.ncols() {
        for i in 0..m.nrows() {
            s += m[(i, j)] * m[(i, j)];
        }
    }
    s.sqrt()
}
