//! The numbers of an observer cleaned of rounding: entries of rounding size set to zero
//! relative to the size of their terms (so independent of units), the null vector's dust
//! removed where no equation needs it and the vector solved again on its support, and M*
//! solved again from the accurate Φ by eq. 8.

use super::observer::Tolerances;
use super::verify::{abs_product, column};
use crate::linalg::chain::shift_matrix;
use crate::linalg::nullspace::{equilibrate, null_space, pinv};
use faer::Mat;

/// M* from Φ by eq. 8, row by row $m_i = (\varphi_i F - \varphi_{i+1})\,C_{S_i}^+$ on the
/// outputs $S_i$ the null vector's $m_i$ uses, entries of rounding size set to zero.
///
/// The null vector carries the blocks $m_i$ with an error relative to the whole vector, whose
/// N block enters through $F^k$ and may be orders of magnitude larger; Φ itself (its zeros
/// snapped) is accurate, so solving eq. 8 for M* brings its residual down to rounding level.
/// Solving on the outputs the vector uses keeps its choice where outputs are redundant (twin
/// sensors): the pseudo-inverse of the whole C would share each row among them.
pub(super) fn mstar_from_phi(
    phi: &Mat<f64>,
    f: &Mat<f64>,
    c: &Mat<f64>,
    v_mstar: &Mat<f64>,
    tol: &Tolerances,
) -> Mat<f64> {
    let fstar = shift_matrix(phi.nrows());
    let lhs = phi * f - &fstar * phi;
    let size = abs_product(phi, f) + abs_product(&fstar, phi);
    let mut out = Mat::zeros(phi.nrows(), c.nrows());
    for i in 0..phi.nrows() {
        let used: Vec<usize> = (0..c.nrows()).filter(|&j| v_mstar[(i, j)] != 0.0).collect();
        if used.is_empty() {
            continue;
        }
        let cs = Mat::from_fn(used.len(), c.ncols(), |a, s| c[(used[a], s)]);
        let cs_pinv = pinv(&cs, tol.rank);
        let row = |m: &Mat<f64>| Mat::from_fn(1, m.ncols(), |_, j| m[(i, j)]);
        let m = snap(
            &(&row(&lhs) * &cs_pinv),
            &abs_product(&row(&size), &cs_pinv),
            tol.zero,
        );
        for (a, &j) in used.iter().enumerate() {
            out[(i, j)] = m[(0, a)];
        }
    }
    out
}

/// Set to zero the entries of `m` that are rounding dust: |m_ij| ≤ zero · size_ij, where
/// `size` holds the magnitudes of the terms summed into each entry. Both scale alike with
/// the units of the states, so the decision does not depend on them.
pub(super) fn snap(m: &Mat<f64>, size: &Mat<f64>, zero: f64) -> Mat<f64> {
    Mat::from_fn(m.nrows(), m.ncols(), |i, j| {
        if m[(i, j)].abs() <= zero * size[(i, j)] {
            0.0
        } else {
            m[(i, j)]
        }
    })
}

/// The null vector `v` of `a` (`z` in equilibrated coordinates) with its rounding dust set
/// to zero: the entries small against the whole vector (|z_j| ≤ `zero`·max|z|), except those
/// an equation needs: where zeroing them would leave an equation of the equilibrated system
/// unsatisfied (a residual above `zero` times the size of its terms and above rounding), the
/// entries that carry a share of it above `zero` are kept.
///
/// Smallness alone is not enough: where the scales of a model spread widely (R/L = 5·10¹¹
/// beside 1), the equilibrated system keeps entries of 10⁻¹⁰ that carry an equation, and a
/// coefficient of M* that balances them is small in those coordinates yet not dust. A change
/// of rounding size (a model built in floating point has such entries where it means zeros)
/// violates nothing.
pub(super) fn snap_null_vector(a: &Mat<f64>, z: &[f64], v: &[f64], zero: f64) -> Vec<f64> {
    let s = equilibrate(a).scaled;
    let zmax = z.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let n = s.ncols();
    let rounding = ROUNDING_ROWS * zmax;
    let mut keep: Vec<bool> = z.iter().map(|x| x.abs() > zero * zmax).collect();
    let (resid0, size0) = residuals(&s, z, &vec![true; n]);
    // Each pass keeps more entries, so at most n passes; one or two in practice.
    for _ in 0..n {
        let (resid, _) = residuals(&s, z, &keep);
        let violated: Vec<usize> = (0..s.nrows())
            .filter(|&i| resid[i].abs() > zero * size0[i] + resid0[i].abs() + rounding)
            .collect();
        let mut changed = false;
        for j in 0..n {
            let carries = |i: &usize| (s[(*i, j)] * z[j]).abs() > zero * size0[*i];
            if !keep[j] && violated.iter().any(carries) {
                keep[j] = true;
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    (0..n).map(|j| if keep[j] { v[j] } else { 0.0 }).collect()
}

/// Residuals of the equilibrated system (entries ≤ 1) below this, relative to the largest
/// entry of the null vector, are rounding.
const ROUNDING_ROWS: f64 = 1e-13;

/// The null vector with the support and normalisation of `v` (`v[pivot]` = 1) solved again
/// from the equations on that support alone, where they determine it: the SVD of the whole
/// system carries the small entries of a badly scaled problem with an error relative to the
/// largest, which the smaller, re-equilibrated least-squares problem does not. `None` where
/// the support leaves a free direction or the result fits the equations no better.
pub(super) fn polish(a: &Mat<f64>, v: &[f64], pivot: usize, tol: &Tolerances) -> Option<Vec<f64>> {
    let free: Vec<usize> = (0..v.len())
        .filter(|&j| j != pivot && v[j] != 0.0)
        .collect();
    if free.is_empty() {
        return None;
    }
    let sub = Mat::from_fn(a.nrows(), free.len() + 1, |i, c| {
        if c < free.len() {
            a[(i, free[c])]
        } else {
            a[(i, pivot)]
        }
    });
    // Rows of unit norm, columns scaled by Ruiz; the rank decided there.
    let eq = equilibrate(&sub);
    let ns = null_space(&eq.scaled, tol.rank);
    if ns.basis.ncols() != 1 {
        return None;
    }
    let z: Vec<f64> = (0..=free.len())
        .map(|c| ns.basis[(c, 0)] * eq.col[c])
        .collect();
    if z[free.len()] == 0.0 {
        return None;
    }
    let mut out = vec![0.0; v.len()];
    out[pivot] = 1.0;
    for (c, &j) in free.iter().enumerate() {
        out[j] = z[c] / z[free.len()];
    }
    let fit = |x: &[f64]| {
        let (r, s) = residuals(a, x, &vec![true; x.len()]);
        r.iter()
            .zip(&s)
            .map(|(r, s)| if *s > 0.0 { r.abs() / s } else { 0.0 })
            .fold(0.0, f64::max)
    };
    (fit(&out) < fit(v)).then_some(out)
}

/// A·v over the kept entries of v, and the sizes Σ|a_ij v_j| of the terms, row by row.
fn residuals(a: &Mat<f64>, v: &[f64], keep: &[bool]) -> (Vec<f64>, Vec<f64>) {
    let mut resid = vec![0.0f64; a.nrows()];
    let mut size = vec![0.0f64; a.nrows()];
    for (j, vj) in v.iter().enumerate().filter(|(j, _)| keep[*j]) {
        for (i, aij) in a.col_as_slice(j).iter().enumerate() {
            resid[i] += aij * vj;
            size[i] += (aij * vj).abs();
        }
    }
    (resid, size)
}

/// Φw with dust removed.
pub(super) fn image(phi: &Mat<f64>, w: &[f64], zero: f64) -> Vec<f64> {
    let wm = Mat::from_fn(w.len(), 1, |i, _| w[i]);
    let out = snap(&(phi * &wm), &abs_product(phi, &wm), zero);
    column(&out, 0)
}
