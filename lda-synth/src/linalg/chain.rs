//! The LDA observer chain as linear maps of the unknowns.
//!
//! With F* the k × k shift matrix and C* = [1 0 … 0], eq. 8 reads row by row
//! $$\varphi_1 = N C,\qquad \varphi_{i+1} = \varphi_i F - m_i C,\qquad \varphi_k F = m_k C,$$
//! where $m_i$ is row i of M*. Every $\varphi_i$ is linear in the unknown vector
//! $v = [N, m_1, \dots, m_k] \in \mathbb{R}^{p(k+1)}$: $\varphi_i^T = P_i v$ with
//! $P_1 = C^T S_0$ and $P_{i+1} = F^T P_i - C^T S_i$, $S_i$ selecting block i of v.
//! The chain end and any condition $\varphi_i w = 0$ are then rows of one homogeneous system.
//!
//! By induction on the recursion, block b of $P_i$ is $K_{i-1}$ for b = 0, $-K_{i-1-b}$ for
//! 1 ≤ b < i and zero beyond, with the Krylov blocks $K_j = (F^T)^j C^T$ (n × p); the chain end
//! is $[K_k, -K_{k-1}, \dots, -K_0]$. The blocks do not depend on k, so [`Krylov`] computes them
//! once for every order, and a [`Chain`] of any order is assembled from them without a matrix
//! product (the maps $P_i$ themselves, k of n × p(k+1), are never formed).

use faer::Mat;

/// The Krylov blocks $K_j = (F^T)^j C^T$ of a pair (F, C), j = 0 … the largest order asked.
#[derive(Debug, Clone)]
pub struct Krylov {
    ft: Mat<f64>,
    blocks: Vec<Mat<f64>>,
}

impl Krylov {
    /// The blocks of (F, C) up to $K_k$.
    pub fn new(f: &Mat<f64>, c: &Mat<f64>, k: usize) -> Krylov {
        let mut kr = Krylov {
            ft: f.transpose().to_owned(),
            blocks: vec![c.transpose().to_owned()],
        };
        kr.extend_to(k);
        kr
    }

    /// Compute the blocks up to $K_k$ (nothing if they exist).
    pub fn extend_to(&mut self, k: usize) {
        while self.blocks.len() <= k {
            let next = &self.ft * &self.blocks[self.blocks.len() - 1];
            self.blocks.push(next);
        }
    }

    /// $K_j$ (n × p); j must not exceed the largest order computed.
    pub fn block(&self, j: usize) -> &Mat<f64> {
        &self.blocks[j]
    }

    /// The largest j with $K_j$ computed.
    pub fn len(&self) -> usize {
        self.blocks.len() - 1
    }

    /// Whether only $K_0$ exists.
    pub fn is_empty(&self) -> bool {
        self.blocks.len() == 1
    }
}

/// The maps $P_1, \dots, P_k$ of one observer order.
#[derive(Debug, Clone)]
pub struct Chain {
    /// Observer order k.
    pub k: usize,
    /// Number of outputs p.
    pub p: usize,
    /// $K_0, \dots, K_k$.
    blocks: Vec<Mat<f64>>,
    /// The chain-end rows $F^T P_k - C^T S_k$ (n × p(k+1)).
    end: Mat<f64>,
}

impl Chain {
    /// Build the chain of order `k` for the pair (F, C).
    pub fn new(f: &Mat<f64>, c: &Mat<f64>, k: usize) -> Chain {
        Chain::from_krylov(&Krylov::new(f, c, k), k)
    }

    /// The chain of order `k` from Krylov blocks computed up to at least $K_k$.
    ///
    /// # Panics
    /// If `krylov` holds fewer blocks (a caller's bug, not an input's).
    pub fn from_krylov(krylov: &Krylov, k: usize) -> Chain {
        assert!(krylov.len() >= k, "Krylov blocks up to {k} needed");
        let blocks: Vec<Mat<f64>> = (0..=k).map(|j| krylov.block(j).clone()).collect();
        let (n, p) = (blocks[0].nrows(), blocks[0].ncols());
        // Block b of the end is K_k for b = 0 and −K_{k−b} beyond.
        let end = Mat::from_fn(n, p * (k + 1), |r, col| {
            let (b, j) = (col / p, col % p);
            let x = blocks[k - b][(r, j)];
            if b == 0 {
                x
            } else {
                -x
            }
        });
        Chain { k, p, blocks, end }
    }

    /// Number of unknowns p(k+1).
    pub fn unknowns(&self) -> usize {
        self.p * (self.k + 1)
    }

    /// The n rows of the chain end $\varphi_k F - m_k C = 0$.
    pub fn end_rows(&self) -> &Mat<f64> {
        &self.end
    }

    /// The coefficient of unknown `col` in row `r` of $P_{i+1}$ (i 0-based).
    fn map(&self, i: usize, r: usize, col: usize) -> f64 {
        let (b, j) = (col / self.p, col % self.p);
        match b {
            0 => self.blocks[i][(r, j)],
            _ if b <= i => -self.blocks[i - b][(r, j)],
            _ => 0.0,
        }
    }

    /// The k rows $w^T P_i$, i = 1…k: $\Phi w$ as a linear map of v.
    pub fn column_rows(&self, w: &[f64]) -> Mat<f64> {
        // h_t = w^T K_t (length p): the Markov parameters of w.
        let h: Vec<Vec<f64>> = self.blocks[..self.k]
            .iter()
            .map(|kt| {
                (0..self.p)
                    .map(|j| w.iter().enumerate().map(|(r, wr)| wr * kt[(r, j)]).sum())
                    .collect()
            })
            .collect();
        Mat::from_fn(self.k, self.unknowns(), |i, col| {
            let (b, j) = (col / self.p, col % self.p);
            match b {
                0 => h[i][j],
                _ if b <= i => -h[i - b][j],
                _ => 0.0,
            }
        })
    }

    /// Φ (k × n) for the unknowns v.
    pub fn phi(&self, v: &[f64]) -> Mat<f64> {
        self.phi_terms(v, |x| x)
    }

    /// |P_i|·|v| entrywise (k × n): the size of the terms summed into each entry of Φ, the
    /// scale against which a computed entry is judged to be zero.
    pub fn phi_magnitude(&self, v: &[f64]) -> Mat<f64> {
        self.phi_terms(v, f64::abs)
    }

    /// Σ_col g(P_i[r, col]·v_col) for every row i and state r; only blocks b ≤ i contribute.
    fn phi_terms(&self, v: &[f64], g: impl Fn(f64) -> f64) -> Mat<f64> {
        let n = self.blocks[0].nrows();
        Mat::from_fn(self.k, n, |i, r| {
            (0..self.p * (i + 1))
                .map(|col| g(self.map(i, r, col) * v[col]))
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
        // column_rows(w)·v is Φw, with Φ from the recursion checked above.
        let w = [0.7, -1.3, 0.4];
        let rows = ch.column_rows(&w);
        for i in 0..3 {
            let want: f64 = (0..3).map(|r| phi[(i, r)] * w[r]).sum();
            let got: f64 = (0..ch.unknowns()).map(|col| rows[(i, col)] * v[col]).sum();
            assert!((got - want).abs() < 1e-12, "row {i}: {got} vs {want}");
        }
    }
}
