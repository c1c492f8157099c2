//! Questions about an expression tree that need no values: the names it uses, whether it is
//! zero, its extent once names are written out, its degree.

use super::{BinOp, Expr, Func};
use std::collections::BTreeSet;

impl Expr {
    /// The names this expression uses directly (not function names).
    #[must_use]
    pub fn names(&self) -> BTreeSet<String> {
        let mut names = BTreeSet::new();
        self.for_each_name(&mut |n| {
            names.insert(n.to_string());
        });
        names
    }

    /// Visits each name occurrence, left to right (repeated names are visited repeatedly).
    pub fn for_each_name(&self, f: &mut dyn FnMut(&str)) {
        match self {
            Expr::Num(_) => {}
            Expr::Name(n) => f(n),
            Expr::Neg(e) => e.for_each_name(f),
            Expr::Bin(_, l, r) => {
                l.for_each_name(f);
                r.for_each_name(f);
            }
            Expr::Call(_, args) => args.iter().for_each(|a| a.for_each_name(f)),
        }
    }

    /// True for the literal number 0 only (`Num(0.0)` or `Num(-0.0)`); no
    /// simplification is done, so `-0` or `0*x` are not zero.
    #[must_use]
    pub fn is_zero(&self) -> bool {
        matches!(self, Expr::Num(v) if *v == 0.0)
    }

    /// True where this expression is 0 for every value of its names (where it is defined),
    /// the names for which `zero_name` is true counting as 0. The test is sound, not complete:
    /// it follows `0*x`, `0/x`, `x^2` of a zero, `-0`, `x - x`, `x + -x`, `sin`, `tan`, `sqrt`,
    /// `abs`, `sign` and `sat` of a zero, `min`/`max` of zeros, but does not expand products
    /// (`x*y - y*x` is not found).
    #[must_use]
    pub fn is_identically_zero(&self, zero_name: &dyn Fn(&str) -> bool) -> bool {
        let zero = |e: &Expr| e.is_identically_zero(zero_name);
        match self {
            Expr::Num(v) => *v == 0.0,
            Expr::Name(n) => zero_name(n),
            Expr::Neg(a) => zero(a),
            Expr::Bin(BinOp::Add, a, b) => {
                (zero(a) && zero(b)) || **a == Expr::Neg(b.clone()) || Expr::Neg(a.clone()) == **b
            }
            Expr::Bin(BinOp::Sub, a, b) => a == b || (zero(a) && zero(b)),
            Expr::Bin(BinOp::Mul, a, b) => zero(a) || zero(b),
            Expr::Bin(BinOp::Div, a, _) => zero(a),
            Expr::Bin(BinOp::Pow, a, b) => zero(a) && matches!(**b, Expr::Num(k) if k > 0.0),
            Expr::Call(Func::Min | Func::Max, args) => args.iter().all(zero),
            Expr::Call(Func::Sat, args) => args.iter().any(zero),
            Expr::Call(Func::Sin | Func::Tan | Func::Sqrt | Func::Abs | Func::Sign, args) => {
                args.iter().all(zero)
            }
            Expr::Call(..) => false,
        }
    }

    /// The depth and the number of nodes of this tree once names are written out:
    /// `name(n)` gives the (depth, size) of the tree that stands for `n`, `None` for a
    /// leaf (1, 1). Sizes saturate; depths are those [`Expr::parse`] counts.
    #[must_use]
    pub fn extent(&self, name: &dyn Fn(&str) -> Option<(usize, usize)>) -> (usize, usize) {
        let node = |children: &mut dyn Iterator<Item = &Expr>| {
            children.fold((1, 1), |(d, s): (usize, usize), c| {
                let (cd, cs) = c.extent(name);
                (d.max(cd + 1), s.saturating_add(cs))
            })
        };
        match self {
            Expr::Num(_) => (1, 1),
            Expr::Name(n) => name(n).unwrap_or((1, 1)),
            Expr::Neg(a) => node(&mut std::iter::once(&**a)),
            Expr::Bin(_, a, b) => node(&mut [&**a, &**b].into_iter()),
            Expr::Call(_, args) => node(&mut args.iter()),
        }
    }

    /// The integer `k` if this is the literal exponent of a power that closed forms expand
    /// as a product: an integer with |k| ≤ 64, possibly negated (`x^2`, `H^-1`).
    #[must_use]
    pub fn small_integer(&self) -> Option<i32> {
        let v = match self {
            Expr::Num(x) => *x,
            Expr::Neg(a) => match a.as_ref() {
                Expr::Num(x) => -x,
                _ => return None,
            },
            _ => return None,
        };
        (v.fract() == 0.0 && v.abs() <= 64.0).then_some(v as i32)
    }

    /// The degree of this expression as a rational function of its names and opaque
    /// subterms (function calls, powers that are not [`Expr::small_integer`]): the sum of
    /// numerator and denominator degrees, saturating. Closed forms bound it
    /// ([`MAX_DEGREE`](super::MAX_DEGREE)).
    #[must_use]
    pub fn degree(&self) -> u64 {
        match self {
            Expr::Num(_) => 0,
            Expr::Name(_) | Expr::Call(..) => 1,
            Expr::Neg(a) => a.degree(),
            Expr::Bin(BinOp::Add | BinOp::Sub, a, b) => a.degree().max(b.degree()),
            Expr::Bin(BinOp::Mul | BinOp::Div, a, b) => a.degree().saturating_add(b.degree()),
            Expr::Bin(BinOp::Pow, a, b) => match b.small_integer() {
                Some(k) => a.degree().saturating_mul(u64::from(k.unsigned_abs())),
                None => 1,
            },
        }
    }
}
