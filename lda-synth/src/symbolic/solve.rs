//! Exact solution of linear systems over $\mathbb{Q}(\text{atoms})$ by fraction-free
//! Gaussian elimination (Bareiss).
//!
//! Each row of $[A \mid b]$ is first multiplied by the least common multiple of its
//! denominators and then by that of its coefficients' denominators, so that every entry is a
//! polynomial with integer coefficients: the products of the elimination then need no gcd of
//! their coefficients (the rational normalisation dominated the time otherwise). Bareiss's step
//! $$a_{ij} \leftarrow \frac{a_{kk} a_{ij} - a_{ik} a_{kj}}{p_{k-1}}$$
//! divides exactly by the previous pivot $p_{k-1}$, so entries stay polynomials (minors of the
//! matrix) and never grow into nested fractions. Zero tests are exact.
//!
//! References: E. H. Bareiss, "Sylvester's identity and multistep integer-preserving
//! Gaussian elimination", Math. Comp. 22 (1968) 565–578.

use super::budget::{Budget, Exceeded, Meter, Stage};
use super::poly::Poly;
use super::ratfun::RatFun;
use num_bigint::BigInt;
use num_integer::Integer;
use num_rational::BigRational;
use num_traits::One;

/// Why a system could not be solved.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SolveError {
    /// Some equation contradicts the others.
    #[error("the equations are inconsistent")]
    Inconsistent,
    /// A Bareiss division was not exact (cannot happen for exact input; reported, not hidden).
    #[error("a fraction-free elimination step did not divide exactly")]
    NotExact,
    /// An intermediate polynomial grew past [`MAX_TERMS`] terms.
    #[error("the closed form grows past {MAX_TERMS} terms per entry; it is not given")]
    TooLarge,
    /// The work passed its budget.
    #[error(transparent)]
    Budget(#[from] Exceeded),
}

/// The largest number of terms an intermediate polynomial may have: closed forms beyond
/// that are unreadable anyway, and a bound keeps time and memory finite on dense models.
pub const MAX_TERMS: usize = 5000;

fn bounded(p: Poly) -> Result<Poly, SolveError> {
    if p.len() > MAX_TERMS {
        Err(SolveError::TooLarge)
    } else {
        Ok(p)
    }
}

/// The solution of $Ax = b$ with the free unknowns set to zero.
#[derive(Debug, Clone)]
pub struct Solution {
    /// The unknowns.
    pub x: Vec<RatFun>,
    /// Unknowns without a pivot (set to zero).
    pub free: Vec<usize>,
}

/// The row as polynomials with integer coefficients: multiplied by the lcm of its
/// denominators, then by the lcm of the denominators of its coefficients.
fn polynomial_row(row: &[RatFun], meter: &mut Meter) -> Result<Vec<Poly>, SolveError> {
    let l = row.iter().fold(Poly::one(), |acc, r| acc.lcm(r.den()));
    let polys: Vec<Poly> = row
        .iter()
        .map(|r| {
            let q = l.div_exact(r.den()).ok_or(SolveError::NotExact)?;
            meter.product(&q, r.num(), Stage::Elimination)?;
            bounded(q.mul(r.num()))
        })
        .collect::<Result<_, SolveError>>()?;
    let d = polys
        .iter()
        .flat_map(|p| p.terms().map(|(_, c)| c.denom().clone()))
        .fold(BigInt::one(), |acc, d| acc.lcm(&d));
    if d.is_one() {
        return Ok(polys);
    }
    let d = BigRational::from_integer(d);
    Ok(polys.iter().map(|p| p.scale(&d)).collect())
}

/// Solve $Ax = b$ exactly within the default [`Budget`]. A has any shape; rows may be
/// dependent.
///
/// Parameters: `a` (rows of equal length), `b` (one entry per row).
/// Returns: x with the free unknowns (columns without pivot) set to zero, or
/// [`SolveError::Inconsistent`].
pub fn solve(a: &[Vec<RatFun>], b: &[RatFun]) -> Result<Solution, SolveError> {
    solve_within(a, b, &mut Budget::default().meter())
}

/// As [`solve`], the work counted on `meter` ([`SolveError::Budget`] once it is spent).
pub fn solve_within(
    a: &[Vec<RatFun>],
    b: &[RatFun],
    meter: &mut Meter,
) -> Result<Solution, SolveError> {
    let cols = a.first().map_or(0, Vec::len);
    let mut m: Vec<Vec<Poly>> = a
        .iter()
        .zip(b)
        .map(|(row, bi)| {
            let mut full = row.clone();
            full.push(bi.clone());
            polynomial_row(&full, meter)
        })
        .collect::<Result<_, _>>()?;
    let mut pivots: Vec<usize> = Vec::new();
    let mut prev = Poly::one();
    for c in 0..cols {
        let r0 = pivots.len();
        // The sparsest nonzero candidate keeps fill-in low.
        let Some(p) = (r0..m.len())
            .filter(|&r| !m[r][c].is_zero())
            .min_by_key(|&r| m[r][c].len())
        else {
            continue;
        };
        m.swap(r0, p);
        for i in r0 + 1..m.len() {
            for j in c + 1..=cols {
                meter.product(&m[r0][c], &m[i][j], Stage::Elimination)?;
                meter.product(&m[i][c], &m[r0][j], Stage::Elimination)?;
                let t = m[r0][c].mul(&m[i][j]).sub(&m[i][c].mul(&m[r0][j]));
                // The exact division costs about the product of the quotient and divisor.
                meter.product(&t, &prev, Stage::Elimination)?;
                m[i][j] = bounded(t.div_exact(&prev).ok_or(SolveError::NotExact)?)?;
            }
            m[i][c] = Poly::zero();
        }
        prev = m[r0][c].clone();
        pivots.push(c);
    }
    if m[pivots.len()..].iter().any(|row| !row[cols].is_zero()) {
        return Err(SolveError::Inconsistent);
    }
    let mut x = vec![RatFun::zero(); cols];
    for (r, &c) in pivots.iter().enumerate().rev() {
        let mut acc = RatFun::from_poly(m[r][cols].clone());
        for &j in &pivots[r + 1..] {
            let mj = RatFun::from_poly(m[r][j].clone());
            meter.ratfun_product(&mj, &x[j], Stage::Elimination)?;
            acc = acc.sub(&mj.mul(&x[j]));
        }
        let pivot = RatFun::from_poly(m[r][c].clone());
        meter.ratfun_product(&acc, &pivot, Stage::Elimination)?;
        x[c] = acc.div(&pivot).ok_or(SolveError::NotExact)?;
        bounded(x[c].num().clone())?;
    }
    let free = (0..cols).filter(|c| !pivots.contains(c)).collect();
    Ok(Solution { x, free })
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_rational::BigRational;

    fn v(i: usize) -> RatFun {
        RatFun::var(i)
    }

    fn k(n: i64) -> RatFun {
        RatFun::constant(BigRational::from_integer(n.into()))
    }

    #[test]
    fn a_symbolic_two_by_two_system_matches_cramers_rule() {
        // [a b; c d] x = [e; f] ⇒ x1 = (e d − b f)/(a d − b c), x2 = (a f − c e)/(a d − b c).
        let (a, b, c, d, e, f) = (v(0), v(1), v(2), v(3), v(4), v(5));
        let sol = solve(
            &[vec![a.clone(), b.clone()], vec![c.clone(), d.clone()]],
            &[e.clone(), f.clone()],
        )
        .unwrap_or_else(|e| panic!("{e}"));
        let det = a.mul(&d).sub(&b.mul(&c));
        let x1 = e
            .mul(&d)
            .sub(&b.mul(&f))
            .div(&det)
            .unwrap_or_else(RatFun::zero);
        let x2 = a
            .mul(&f)
            .sub(&c.mul(&e))
            .div(&det)
            .unwrap_or_else(RatFun::zero);
        assert!(sol.x[0].equals(&x1) && sol.x[1].equals(&x2));
        assert!(sol.free.is_empty());
    }

    #[test]
    fn dependent_rows_are_dropped_and_contradictions_reported() {
        // x + y = a, 2x + 2y = 2a, x − y = b: x = (a + b)/2, y = (a − b)/2.
        let (a, b) = (v(0), v(1));
        let rows = vec![vec![k(1), k(1)], vec![k(2), k(2)], vec![k(1), k(-1)]];
        let sol =
            solve(&rows, &[a.clone(), a.mul(&k(2)), b.clone()]).unwrap_or_else(|e| panic!("{e}"));
        let half = RatFun::constant(BigRational::new(1.into(), 2.into()));
        assert!(sol.x[0].equals(&a.add(&b).mul(&half)));
        assert!(sol.x[1].equals(&a.sub(&b).mul(&half)));
        let bad = solve(&rows, &[a.clone(), a.clone(), b]);
        assert_eq!(bad.err(), Some(SolveError::Inconsistent));
    }

    #[test]
    fn rational_entries_are_cleared_exactly() {
        // (1/H) x = c/H² ⇒ x = c/H.
        let (h, c) = (v(0), v(1));
        let inv_h = k(1).div(&h).unwrap_or_else(RatFun::zero);
        let rhs = c.div(&h.mul(&h)).unwrap_or_else(RatFun::zero);
        let sol = solve(&[vec![inv_h]], &[rhs]).unwrap_or_else(|e| panic!("{e}"));
        assert!(sol.x[0].equals(&c.div(&h).unwrap_or_else(RatFun::zero)));
    }
}
