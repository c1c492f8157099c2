//! Polynomials as expressions of the expression language: [`Poly::to_expr`] builds the tree
//! that the parser builds from the printed form, from pieces (a variable's name, an integer,
//! the factors of a term, their product over a denominator) that the rational functions
//! ([`crate::symbolic::ratfun`]) print with too.

use num_bigint::BigInt;
use num_traits::{One, Signed};

use super::{Monomial, Poly};
use crate::lang::expr::{BinOp, Expr};

impl Poly {
    /// The polynomial as an expression tree, terms in [`Monomial`] order: a coefficient `p/q`
    /// times monomial `M` is `M`, `-M`, `3*M`, `M/2`, `3*M/2`, `-3*M/2`; constants `3`,
    /// `-1/2`; powers `i_g^2`; zero `0`. Variable `i` is `atom(i)`. The tree is the one the
    /// expression parser builds from its printed form (a leading minus negates the first
    /// factor), so printing and parsing it again gives it back.
    pub fn to_expr(&self, atom: &dyn Fn(usize) -> Expr) -> Expr {
        let mut out: Option<Expr> = None;
        for (m, c) in &self.terms {
            let negative = c.is_negative();
            let term = |negate| product(term_factors(m, &c.numer().abs(), atom), negate, c.denom());
            out = Some(match out {
                None => term(negative),
                Some(acc) => {
                    let op = if negative { BinOp::Sub } else { BinOp::Add };
                    Expr::Bin(op, Box::new(acc), Box::new(term(false)))
                }
            });
        }
        out.unwrap_or(Expr::Num(0.0))
    }

    /// [`Poly::to_expr`] printed in the expression language; variable `i` is `names[i]`, or
    /// `x{i}` past the end of `names`.
    pub fn display(&self, names: &[String]) -> String {
        self.to_expr(&|i| name_atom(names, i)).to_string()
    }
}

/// Variable `i` as the name `names[i]`, or `x{i}` past the end of `names`.
pub(crate) fn name_atom(names: &[String], i: usize) -> Expr {
    Expr::Name(names.get(i).cloned().unwrap_or_else(|| format!("x{i}")))
}

/// An integer as the number the parser reads from its digits.
pub(crate) fn integer(n: &BigInt) -> Expr {
    Expr::Num(n.to_string().parse().unwrap_or(f64::NAN))
}

/// The factors of `p · M` (p > 0): `p` unless it is 1, then each variable, as a power where
/// its exponent is not 1.
pub(crate) fn term_factors(m: &Monomial, p: &BigInt, atom: &dyn Fn(usize) -> Expr) -> Vec<Expr> {
    let coefficient = (m.is_one() || !p.is_one()).then(|| integer(p));
    coefficient
        .into_iter()
        .chain(m.0.iter().map(|&(v, e)| match e {
            1 => atom(v),
            _ => Expr::Bin(
                BinOp::Pow,
                Box::new(atom(v)),
                Box::new(Expr::Num(f64::from(e))),
            ),
        }))
        .collect()
}

/// `f1*f2*…/q`, left to right as the parser groups it, the first factor negated if asked.
pub(crate) fn product(factors: Vec<Expr>, negate_first: bool, q: &BigInt) -> Expr {
    let mut it = factors.into_iter();
    let first = it.next().unwrap_or(Expr::Num(1.0));
    let first = if negate_first {
        Expr::Neg(Box::new(first))
    } else {
        first
    };
    let acc = it.fold(first, |acc, f| {
        Expr::Bin(BinOp::Mul, Box::new(acc), Box::new(f))
    });
    if q.is_one() {
        acc
    } else {
        Expr::Bin(BinOp::Div, Box::new(acc), Box::new(integer(q)))
    }
}
