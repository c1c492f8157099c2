//! A deterministic allowance for exact work.
//!
//! Exact elimination over $\mathbb{Q}(\text{atoms})$ can grow without bound: the entries of a
//! fraction-free elimination are minors of the matrix, whose terms and digits multiply with
//! its size. Time limits would make results depend on the machine, so the work is counted
//! instead: every product of two polynomials costs the product of their *weights*, a weight
//! being the number of 64-bit words of all their coefficients (numerators and denominators)
//! plus one per term. That is, up to a constant, the number of word multiplications the
//! schoolbook product takes, so the count follows the time closely whatever dominates it —
//! many terms (symbolic models) or long coefficients (numeric ones) — and the same model
//! always spends the same count. A [`Meter`] carries the count through one closed form and
//! its Φ̇x correction; when it passes the [`Budget`], the work stops with [`Exceeded`].

use super::poly::Poly;
use super::ratfun::RatFun;
use std::fmt;

/// The work one closed form (with its correction) may take, in word products.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Budget {
    /// The largest count of word products.
    pub work: u64,
}

/// The default allowance: a few tenths of a second of exact arithmetic on a current machine,
/// 3000 times what the servo's largest closed form takes (1.6·10⁴ for O1), less than the
/// closed forms of order 8 or more of a random sparse model with two parameters and a signal.
pub const DEFAULT_WORK: u64 = 50_000_000;

impl Default for Budget {
    fn default() -> Self {
        Budget { work: DEFAULT_WORK }
    }
}

impl Budget {
    /// No limit (for callers that accept any cost).
    pub fn unlimited() -> Self {
        Budget { work: u64::MAX }
    }

    /// A fresh meter for this budget.
    pub fn meter(&self) -> Meter {
        Meter {
            limit: self.work,
            spent: 0,
        }
    }
}

/// Where the exact work stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// The symbolic chain $\varphi_{i+1} = \varphi_i F - m_i C$ and its products.
    Chain,
    /// The fraction-free elimination of the observer's unknowns.
    Elimination,
    /// The Φ̇x correction.
    Correction,
}

impl fmt::Display for Stage {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Stage::Chain => "the symbolic chain",
            Stage::Elimination => "the exact elimination",
            Stage::Correction => "the Φ̇x correction",
        })
    }
}

/// The budget was spent before the exact work was done.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("budget exceeded ({spent} word products in {stage}, budget {limit})")]
pub struct Exceeded {
    /// Where the work stopped.
    pub stage: Stage,
    /// The count when it stopped (above `limit`).
    pub spent: u64,
    /// The budget.
    pub limit: u64,
}

/// The running count of one closed form's work.
#[derive(Debug, Clone)]
pub struct Meter {
    limit: u64,
    spent: u64,
}

impl Meter {
    /// Add `units` of work done (or about to be done) in `stage`.
    ///
    /// # Errors
    /// The count passes the budget.
    pub fn charge(&mut self, units: u64, stage: Stage) -> Result<(), Exceeded> {
        self.spent = self.spent.saturating_add(units);
        if self.spent > self.limit {
            Err(Exceeded {
                stage,
                spent: self.spent,
                limit: self.limit,
            })
        } else {
            Ok(())
        }
    }

    /// Charge the product of two polynomials.
    ///
    /// # Errors
    /// As [`Meter::charge`].
    pub fn product(&mut self, a: &Poly, b: &Poly, stage: Stage) -> Result<(), Exceeded> {
        self.charge(weight(a).saturating_mul(weight(b)), stage)
    }

    /// Charge the product of two rational functions (numerators and denominators crosswise,
    /// and the gcds that normalise the result, of the same order).
    ///
    /// # Errors
    /// As [`Meter::charge`].
    pub fn ratfun_product(&mut self, a: &RatFun, b: &RatFun, stage: Stage) -> Result<(), Exceeded> {
        let (wa, wb) = (ratfun_weight(a), ratfun_weight(b));
        self.charge(wa.saturating_mul(wb).saturating_mul(2), stage)
    }

    /// The count so far.
    pub fn spent(&self) -> u64 {
        self.spent
    }
}

/// One per term plus the 64-bit words of every coefficient.
pub fn weight(p: &Poly) -> u64 {
    p.terms()
        .map(|(_, c)| 1 + words(c.numer()) + words(c.denom()))
        .sum()
}

/// The weights of numerator and denominator.
pub fn ratfun_weight(r: &RatFun) -> u64 {
    weight(r.num()) + weight(r.den())
}

fn words(n: &num_bigint::BigInt) -> u64 {
    n.bits().div_ceil(64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_bigint::BigInt;
    use num_rational::BigRational;

    #[test]
    fn weights_count_terms_and_words() {
        // x0 + 2^70·x1: two terms, coefficients of 1 and 2 words over denominators of 1 word.
        let big = BigRational::from_integer(BigInt::from(1u8) << 70);
        let p = Poly::var(0).add(&Poly::var(1).scale(&big));
        assert_eq!(weight(&p), (1 + 1 + 1) + (1 + 2 + 1));
    }

    #[test]
    fn the_meter_stops_past_its_budget_and_says_where() {
        let mut m = Budget { work: 10 }.meter();
        assert!(m.charge(10, Stage::Chain).is_ok());
        let e = m.charge(1, Stage::Elimination).err();
        assert_eq!(
            e,
            Some(Exceeded {
                stage: Stage::Elimination,
                spent: 11,
                limit: 10
            })
        );
        let text = e.map(|e| e.to_string()).unwrap_or_default();
        assert_eq!(
            text,
            "budget exceeded (11 word products in the exact elimination, budget 10)"
        );
    }
}
