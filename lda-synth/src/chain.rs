//! The LDA observer chain as linear maps of the unknowns.
//!
//! With F* the k × k shift matrix and C* = [1 0 … 0], eq. 8 reads row by row
//! $$\varphi_1 = N C,\qquad \varphi_{i+1} = \varphi_i F - m_i C,\qquad \varphi_k F = m_k C,$$
//! where $m_i$ is row i of M*. Every $\varphi_i$ is linear in the unknown vector
//! $v = [N, m_1, \dots, m_k] \in \mathbb{R}^{p(k+1)}$: $\varphi_i^T = P_i v$ with
//! $P_1 = C^T S_0$ and $P_{i+1} = F^T P_i - C^T S_i$, $S_i$ selecting block i of v.
//! The chain end and any condition $\varphi_i w = 0$ are then rows of one homogeneous system.

use faer::Mat;

/// The maps $P_1, \dots, P_k$ of one observer order.
#[derive(Debug, Clone)]
pub struct Chain {
    /// Observer order k.
    pub k: usize,
    /// Number of outputs p.
    pub p: usize,
    /// `maps[i]` is $P_{i+1}$ (n × p(k+1)).
    maps: Vec<Mat<f64>>,
    /// The chain-end rows $F^T P_k - C^T S_k$ (n × p(k+1)).
    end: Mat<f64>,
}

impl Chain {
    /// Build the chain of order `k` for the pair (F, C).
    pub fn new(f: &Mat<f64>, c: &Mat<f64>, k: usize) -> Chain {
        let (n, p) = (f.nrows(), c.nrows());
        let nv = p * (k + 1);
        // C^T S_i: C^T placed at the columns of block i.
        let ct_block = |i: usize| {
            Mat::from_fn(
                n,
                nv,
                |r, col| {
                    if col / p == i {
                        c[(col % p, r)]
                    } else {
                        0.0
                    }
                },
            )
        };
        let ft = f.transpose().to_owned();
        let mut maps = vec![ct_block(0)];
        for i in 1..=k {
            let next = &ft * &maps[i - 1] - ct_block(i);
            if i < k {
                maps.push(next);
            } else {
                return Chain {
                    k,
                    p,
                    maps,
                    end: next,
                };
            }
        }
        unreachable!("the loop returns at i = k")
    }

    /// Number of unknowns p(k+1).
    pub fn unknowns(&self) -> usize {
        self.p * (self.k + 1)
    }

    /// The n rows of the chain end $\varphi_k F - m_k C = 0$.
    pub fn end_rows(&self) -> &Mat<f64> {
        &self.end
    }

    /// The k rows $w^T P_i$, i = 1…k: $\Phi w$ as a linear map of v.
    pub fn column_rows(&self, w: &[f64]) -> Mat<f64> {
        Mat::from_fn(self.k, self.unknowns(), |i, col| {
            w.iter()
                .enumerate()
                .map(|(r, wr)| wr * self.maps[i][(r, col)])
                .sum()
        })
    }

    /// Φ (k × n) for the unknowns v.
    pub fn phi(&self, v: &[f64]) -> Mat<f64> {
        let n = self.maps[0].nrows();
        Mat::from_fn(self.k, n, |i, r| {
            v.iter()
                .enumerate()
                .map(|(col, x)| self.maps[i][(r, col)] * x)
                .sum()
        })
    }

    /// |P_i|·|v| entrywise (k × n): the size of the terms summed into each entry of Φ, the
    /// scale against which a computed entry is judged to be zero.
    pub fn phi_magnitude(&self, v: &[f64]) -> Mat<f64> {
        let n = self.maps[0].nrows();
        Mat::from_fn(self.k, n, |i, r| {
            v.iter()
                .enumerate()
                .map(|(col, x)| (self.maps[i][(r, col)] * x).abs())
                .sum()
        })
    }

    /// N (length p) from the unknowns v.
    pub fn n_vec(&self, v: &[f64]) -> Vec<f64> {
        v[..self.p].to_vec()
    }

    /// M* (k × p) from the unknowns v.
    pub fn m_star(&self, v: &[f64]) -> Mat<f64> {
        Mat::from_fn(self.k, self.p, |i, j| v[(i + 1) * self.p + j])
    }
}

/// The k × k shift matrix F* of eq. 7.
pub fn shift_matrix(k: usize) -> Mat<f64> {
    Mat::from_fn(k, k, |i, j| if j == i + 1 { 1.0 } else { 0.0 })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chain_rows_follow_the_recursion() {
        // F, C small and arbitrary; check φ_{i+1} = φ_i F − m_i C entry by entry.
        let f = Mat::from_fn(3, 3, |i, j| (1 + i * 3 + j) as f64 * 0.5 - 2.0);
        let c = Mat::from_fn(2, 3, |i, j| if i == j { 1.0 } else { 0.25 });
        let ch = Chain::new(&f, &c, 3);
        let v: Vec<f64> = (0..ch.unknowns()).map(|i| (i as f64).sin()).collect();
        let phi = ch.phi(&v);
        let m = ch.m_star(&v);
        let nv = ch.n_vec(&v);
        for r in 0..3 {
            let nc: f64 = (0..2).map(|l| nv[l] * c[(l, r)]).sum();
            assert!((phi[(0, r)] - nc).abs() < 1e-14);
        }
        for i in 0..2 {
            for r in 0..3 {
                let pf: f64 = (0..3).map(|l| phi[(i, l)] * f[(l, r)]).sum();
                let mc: f64 = (0..2).map(|l| m[(i, l)] * c[(l, r)]).sum();
                assert!((phi[(i + 1, r)] - (pf - mc)).abs() < 1e-12);
            }
        }
        // The end rows give φ_k F − m_k C.
        let end = ch.end_rows();
        for r in 0..3 {
            let pf: f64 = (0..3).map(|l| phi[(2, l)] * f[(l, r)]).sum();
            let mc: f64 = (0..2).map(|l| m[(2, l)] * c[(l, r)]).sum();
            let got: f64 = (0..ch.unknowns()).map(|col| end[(r, col)] * v[col]).sum();
            assert!((got - (pf - mc)).abs() < 1e-12);
        }
    }
}
