//! Rank, null spaces and pseudo-inverses by the singular value decomposition.
//!
//! For $A \in \mathbb{R}^{m \times n}$ with $A = U S V^T$, the numerical rank is the
//! number of singular values $s_i > \tau\  s_1$ and the null space is spanned by the last
//! $n - \operatorname{rank}$ columns of $V$.
//!
//! The LDA matrices mix scales (R/L = 1000 beside 1, c·i_g²/H ≈ 7·10³), and the units of
//! the states are the user's choice. A change of units scales rows (equations) of the
//! problem; [`equilibrate`] divides every row, then every column, by its Euclidean norm,
//! which undoes any such scaling exactly, so that rank decisions made on the equilibrated
//! matrix do not depend on units.

use faer::Mat;

/// Relative tolerance for rank decisions on equilibrated matrices: a singular value counts
/// as zero when it is below `RANK_RTOL · s_max`.
pub const RANK_RTOL: f64 = 1e-9;

/// The result of a null-space computation.
#[derive(Debug, Clone)]
pub struct NullSpace {
    /// Orthonormal basis of the null space, one vector per column (`n × (n − rank)`).
    pub basis: Mat<f64>,
    /// Numerical rank of the matrix.
    pub rank: usize,
    /// Smallest singular value counted as nonzero, relative to the largest (1 if none).
    pub smallest_kept: f64,
    /// Largest singular value counted as zero, relative to the largest (0 if none).
    pub largest_dropped: f64,
    /// Column scale of the equilibration (all 1 without): `basis = diag(col_scale) · z_basis`.
    pub col_scale: Vec<f64>,
    /// The orthonormal basis in equilibrated coordinates.
    pub z_basis: Mat<f64>,
}

/// A matrix with its rows and columns scaled to unit norm: `scaled = diag(row) · A · diag(col)`.
#[derive(Debug, Clone)]
pub struct Equilibrated {
    /// The scaled matrix (rows of zero norm removed).
    pub scaled: Mat<f64>,
    /// Column scale factors: a null vector `z` of `scaled` is `diag(col) · z`-scaled back.
    pub col: Vec<f64>,
}

/// Singular values of `a`, nonincreasing; empty for an empty matrix.
fn singular_values_and_v(a: &Mat<f64>) -> (Vec<f64>, Mat<f64>) {
    let n = a.ncols();
    if a.nrows() == 0 || n == 0 {
        return (Vec::new(), Mat::identity(n, n));
    }
    match a.svd() {
        Ok(svd) => {
            let s = svd.S().column_vector();
            let vals = (0..s.nrows()).map(|i| s[i]).collect();
            (vals, svd.V().to_owned())
        }
        // The SVD only fails to converge on non-finite input, which callers reject earlier;
        // treat it as full rank so that nothing is claimed to exist.
        Err(_) => (vec![1.0; n.min(a.nrows())], Mat::identity(n, n)),
    }
}

/// Null space of `a` with rank decided at relative tolerance `rtol`.
///
/// Parameters: `a` (m × n, any m including 0), `rtol` relative to the largest singular value.
/// Returns: an orthonormal basis of dimension `n − rank`.
pub fn null_space(a: &Mat<f64>, rtol: f64) -> NullSpace {
    let n = a.ncols();
    let (s, v) = singular_values_and_v(a);
    let s_max = s.first().copied().unwrap_or(0.0);
    let rank = if s_max > 0.0 {
        s.iter().filter(|&&x| x > rtol * s_max).count()
    } else {
        0
    };
    let rel = |i: usize| if s_max > 0.0 { s[i] / s_max } else { 0.0 };
    let basis = Mat::from_fn(n, n - rank, |i, j| v[(i, rank + j)]);
    NullSpace {
        z_basis: basis.clone(),
        col_scale: vec![1.0; n],
        basis,
        rank,
        smallest_kept: if rank > 0 { rel(rank - 1) } else { 1.0 },
        largest_dropped: if rank < s.len() { rel(rank) } else { 0.0 },
    }
}

/// Numerical rank of `a` at relative tolerance `rtol`.
pub fn rank(a: &Mat<f64>, rtol: f64) -> usize {
    null_space(a, rtol).rank
}

/// Number of Ruiz sweeps in [`equilibrate`].
const RUIZ_SWEEPS: usize = 40;

/// Scale rows to unit Euclidean norm (zero rows dropped), then balance rows and columns by
/// Ruiz's iteration (divide each row and column by the square root of its largest entry
/// until all are near 1); zero columns keep scale 1. Any prior scaling of the rows of `a` is
/// undone exactly by the first step, so the result does not depend on it.
///
/// The sweeps run over the columns, which faer stores contiguously.
///
/// References: D. Ruiz, "A scaling algorithm to equilibrate both rows and columns norms in
/// matrices", RAL-TR-2001-034 (2001).
pub fn equilibrate(a: &Mat<f64>) -> Equilibrated {
    let (m, n) = (a.nrows(), a.ncols());
    let mut norm2 = vec![0.0f64; m];
    for j in 0..n {
        for (s, x) in norm2.iter_mut().zip(a.col_as_slice(j)) {
            *s += x * x;
        }
    }
    let rows: Vec<(usize, f64)> = norm2
        .iter()
        .enumerate()
        .filter(|(_, s)| **s > 0.0)
        .map(|(i, s)| (i, s.sqrt()))
        .collect();
    let mut scaled = Mat::from_fn(rows.len(), n, |i, j| a[(rows[i].0, j)] / rows[i].1);
    let mut col = vec![1.0; n];
    let mut row_max = vec![0.0f64; rows.len()];
    for _ in 0..RUIZ_SWEEPS {
        row_max.iter_mut().for_each(|x| *x = 0.0);
        for j in 0..n {
            for (r, x) in row_max.iter_mut().zip(scaled.col_as_slice(j)) {
                *r = r.max(x.abs());
            }
        }
        let row_scale: Vec<f64> = row_max
            .iter()
            .map(|&r| if r > 0.0 { 1.0 / r.sqrt() } else { 1.0 })
            .collect();
        for (j, cj) in col.iter_mut().enumerate() {
            let c = scaled.col_as_slice_mut(j);
            c.iter_mut().zip(&row_scale).for_each(|(x, s)| *x *= s);
            let m = c.iter().fold(0.0f64, |acc, x| acc.max(x.abs()));
            if m > 0.0 {
                let s = 1.0 / m.sqrt();
                c.iter_mut().for_each(|x| *x *= s);
                *cj *= s;
            }
        }
    }
    Equilibrated { scaled, col }
}

/// Numerical rank of `a` decided on its equilibrated form, from its singular values only
/// (cheaper than [`null_space_equilibrated`], whose rank it equals).
pub fn rank_equilibrated(a: &Mat<f64>, rtol: f64) -> usize {
    let eq = equilibrate(a);
    let (m, n) = (eq.scaled.nrows(), eq.scaled.ncols());
    if m == 0 || n == 0 {
        return 0;
    }
    match eq.scaled.singular_values() {
        Ok(s) => {
            let s_max = s.first().copied().unwrap_or(0.0);
            if s_max > 0.0 {
                s.iter().filter(|&&x| x > rtol * s_max).count()
            } else {
                0
            }
        }
        // As in `null_space`: non-finite input claims nothing exists.
        Err(_) => n.min(m),
    }
}

/// Null space of `a` decided on its equilibrated form, mapped back to the unknowns of `a`
/// (`basis`; the orthonormal `z_basis` stays in equilibrated coordinates).
pub fn null_space_equilibrated(a: &Mat<f64>, rtol: f64) -> NullSpace {
    let eq = equilibrate(a);
    let mut ns = null_space(&eq.scaled, rtol);
    for j in 0..ns.basis.ncols() {
        for i in 0..ns.basis.nrows() {
            ns.basis[(i, j)] *= eq.col[i];
        }
    }
    ns.col_scale = eq.col;
    ns
}

/// Moore–Penrose pseudo-inverse of `a`, singular values below `rtol · s_max` treated as zero.
pub fn pinv(a: &Mat<f64>, rtol: f64) -> Mat<f64> {
    let (m, n) = (a.nrows(), a.ncols());
    if m == 0 || n == 0 {
        return Mat::zeros(n, m);
    }
    let Ok(svd) = a.thin_svd() else {
        return Mat::zeros(n, m);
    };
    let s = svd.S().column_vector();
    let s_max = if s.nrows() > 0 { s[0] } else { 0.0 };
    let (u, v) = (svd.U(), svd.V());
    Mat::from_fn(n, m, |i, j| {
        (0..s.nrows())
            .filter(|&l| s[l] > rtol * s_max && s[l] > 0.0)
            .map(|l| v[(i, l)] * u[(j, l)] / s[l])
            .sum()
    })
}

/// The rows of a matrix as vectors.
pub fn rows(m: &Mat<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect())
        .collect()
}

/// Euclidean norm of a slice.
pub fn norm(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum::<f64>().sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mat(rows: &[&[f64]]) -> Mat<f64> {
        Mat::from_fn(rows.len(), rows[0].len(), |i, j| rows[i][j])
    }

    fn apply(a: &Mat<f64>, x: &[f64]) -> Vec<f64> {
        (0..a.nrows())
            .map(|i| (0..a.ncols()).map(|j| a[(i, j)] * x[j]).sum())
            .collect()
    }

    fn column(m: &Mat<f64>, j: usize) -> Vec<f64> {
        (0..m.nrows()).map(|i| m[(i, j)]).collect()
    }

    #[test]
    fn known_null_space_of_a_rank_one_matrix() {
        // Rows are multiples of [1, 2, 3]: null space {x : x1 + 2 x2 + 3 x3 = 0}, dimension 2.
        let a = mat(&[&[1.0, 2.0, 3.0], &[2.0, 4.0, 6.0]]);
        let ns = null_space(&a, RANK_RTOL);
        assert_eq!(ns.rank, 1);
        assert_eq!(ns.basis.ncols(), 2);
        for j in 0..2 {
            let x = column(&ns.basis, j);
            assert!((x[0] + 2.0 * x[1] + 3.0 * x[2]).abs() < 1e-14);
            assert!((norm(&x) - 1.0).abs() < 1e-14);
        }
    }

    #[test]
    fn known_one_dimensional_null_space() {
        // x = [1, -1, 1] spans the null space of this 2×3 matrix (checked by hand).
        let a = mat(&[&[1.0, 1.0, 0.0], &[0.0, 1.0, 1.0]]);
        let ns = null_space(&a, RANK_RTOL);
        assert_eq!(ns.rank, 2);
        let x = column(&ns.basis, 0);
        let s = 1.0 / x[0];
        for (xi, want) in x.iter().zip([1.0, -1.0, 1.0]) {
            assert!((xi * s - want).abs() < 1e-14);
        }
    }

    #[test]
    fn full_rank_square_matrix_has_trivial_null_space() {
        let a = mat(&[&[2.0, 1.0], &[1.0, 3.0]]);
        assert_eq!(null_space(&a, RANK_RTOL).basis.ncols(), 0);
    }

    #[test]
    fn empty_matrix_leaves_every_vector_free() {
        let a = Mat::<f64>::zeros(0, 3);
        let ns = null_space(&a, RANK_RTOL);
        assert_eq!((ns.rank, ns.basis.ncols()), (0, 3));
    }

    #[test]
    fn equilibration_undoes_row_scaling_of_badly_scaled_rows() {
        // Row 2 is row 1 times 1e-12 plus a tiny independent part that raw SVD would drop
        // at 1e-9 relative tolerance, but that is a genuine independent equation.
        let a = mat(&[&[1e6, 2e6, 0.0], &[0.0, 1e-8, 1e-8]]);
        assert_eq!(rank(&a, RANK_RTOL), 1, "raw SVD loses the small row");
        let ns = null_space_equilibrated(&a, RANK_RTOL);
        assert_eq!(ns.rank, 2);
        // By hand: x1 + 2 x2 = 0 and x2 + x3 = 0 give x ∝ [2, −1, 1].
        let x = column(&ns.basis, 0);
        let s = x[0] / 2.0;
        for (xi, want) in x.iter().zip([2.0, -1.0, 1.0]) {
            assert!((xi / s - want).abs() < 1e-12, "{x:?}");
        }
        let r = apply(&a, &x);
        assert!(r[0].abs() < 1e-9 * norm(&x) * 1e6 && r[1].abs() < 1e-22 * norm(&x) * 1e6);
    }

    #[test]
    fn pinv_of_a_full_column_rank_matrix_is_a_left_inverse() {
        let a = mat(&[&[1.0, 0.0], &[0.0, 2.0], &[1.0, 1.0]]);
        let p = pinv(&a, RANK_RTOL);
        let prod = &p * &a;
        for i in 0..2 {
            for j in 0..2 {
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((prod[(i, j)] - want).abs() < 1e-14);
            }
        }
    }
}
