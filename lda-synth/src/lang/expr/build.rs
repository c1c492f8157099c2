//! Expressions made from others: names substituted, signed sums and linear combinations.

use super::{BinOp, Expr};

impl Expr {
    /// Replaces names by expressions (names for which `map` gives `None` stay).
    #[must_use]
    pub fn substitute(&self, map: &dyn Fn(&str) -> Option<Expr>) -> Expr {
        match self {
            Expr::Num(v) => Expr::Num(*v),
            Expr::Name(n) => map(n).unwrap_or_else(|| Expr::Name(n.clone())),
            Expr::Neg(e) => Expr::Neg(Box::new(e.substitute(map))),
            Expr::Bin(op, l, r) => Expr::Bin(
                *op,
                Box::new(l.substitute(map)),
                Box::new(r.substitute(map)),
            ),
            Expr::Call(func, args) => {
                Expr::Call(*func, args.iter().map(|a| a.substitute(map)).collect())
            }
        }
    }
}

/// Σ coefficient · term over the nonzero coefficients (0 when there are none): unit
/// coefficients are left out and negative ones subtracted.
pub fn linear_combination(terms: impl IntoIterator<Item = (f64, Expr)>) -> Expr {
    signed_sum(terms.into_iter().filter(|(c, _)| *c != 0.0).map(|(c, e)| {
        let mag = c.abs();
        (c < 0.0, (mag != 1.0).then_some(Expr::Num(mag)), e)
    }))
}

/// Σ ± cᵢ·eᵢ as one expression: each item is (negative, coefficient or `None` for 1, term);
/// negative items are subtracted (the first is negated); 0 when there are none.
pub fn signed_sum(terms: impl IntoIterator<Item = (bool, Option<Expr>, Expr)>) -> Expr {
    let mut out: Option<Expr> = None;
    for (negative, coef, e) in terms {
        let term = match coef {
            None => e,
            Some(c) => Expr::Bin(BinOp::Mul, Box::new(c), Box::new(e)),
        };
        out = Some(match (out, negative) {
            (None, false) => term,
            (None, true) => Expr::Neg(Box::new(term)),
            (Some(acc), false) => Expr::Bin(BinOp::Add, Box::new(acc), Box::new(term)),
            (Some(acc), true) => Expr::Bin(BinOp::Sub, Box::new(acc), Box::new(term)),
        });
    }
    out.unwrap_or(Expr::Num(0.0))
}
