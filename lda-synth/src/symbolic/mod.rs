//! Exact algebra over the field $\mathbb{Q}(\text{atoms})$: polynomials ([`poly`]),
//! rational functions ([`ratfun`]), linear systems ([`solve`]) and the allowance for exact
//! work ([`budget`]). It knows expressions, not models.
//!
//! An *atom* is a name (a parameter, signal, named expression or state of a model) or any
//! subexpression that is not a rational function of atoms (`sin(q3)`, `sign(a_g_dot)`);
//! [`Atoms`] turns expressions into rational functions of them and back, so that the
//! closed forms of the synthesis ([`crate::synth::closed`]) print in the expression language.

pub mod budget;
pub mod poly;
pub mod ratfun;
pub mod solve;

use crate::lang::expr::{BinOp, Expr, MAX_DEGREE};
use num_bigint::BigInt;
use num_rational::BigRational;
use ratfun::RatFun;
use std::collections::HashMap;

/// The atoms of a model: names in declaration order, then opaque subexpressions as met.
/// (The default has none: a placeholder while a part of the model uses the table.)
#[derive(Debug, Clone, Default)]
pub struct Atoms {
    names: Vec<String>,
    /// For opaque atoms, the subexpression they stand for.
    opaque: Vec<Option<Expr>>,
    index: HashMap<String, usize>,
}

impl Atoms {
    /// The atoms named `names`, in that order (the order in which products and sums print).
    pub fn new(names: impl IntoIterator<Item = String>) -> Atoms {
        let mut atoms = Atoms::default();
        for n in names {
            atoms.intern(n, None);
        }
        atoms
    }

    fn intern(&mut self, name: String, opaque: Option<Expr>) -> usize {
        if let Some(&i) = self.index.get(&name) {
            return i;
        }
        self.index.insert(name.clone(), self.names.len());
        self.names.push(name);
        self.opaque.push(opaque);
        self.names.len() - 1
    }

    /// The atom for `name`, added if new.
    pub fn var(&mut self, name: &str) -> usize {
        self.intern(name.to_string(), None)
    }

    /// For an opaque atom, the subexpression it stands for.
    pub fn definition(&self, a: usize) -> Option<&Expr> {
        self.opaque.get(a).and_then(Option::as_ref)
    }

    /// Names for printing, indexed like the variables.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// Values of every atom from the values of the base symbols and named expressions;
    /// opaque atoms are evaluated (NaN where a name is missing).
    pub fn values(&self, lookup: &dyn Fn(&str) -> Option<f64>) -> Vec<f64> {
        self.names
            .iter()
            .zip(&self.opaque)
            .map(|(n, o)| match o {
                Some(e) => e.eval(lookup).unwrap_or(f64::NAN),
                None => lookup(n).unwrap_or(f64::NAN),
            })
            .collect()
    }

    /// `e` as a rational function of the atoms; `None` where it divides by zero or its
    /// degree exceeds [`MAX_DEGREE`] (model files are refused before that).
    pub fn ratfun(&mut self, e: &Expr) -> Option<RatFun> {
        if e.degree() > MAX_DEGREE {
            return None;
        }
        self.ratfun_of(e)
    }

    fn ratfun_of(&mut self, e: &Expr) -> Option<RatFun> {
        Some(match e {
            // A zero entry (most of a model of many parts) without a number allocated.
            Expr::Num(x) if *x == 0.0 => RatFun::zero(),
            Expr::Num(x) => RatFun::constant(decimal(*x)?),
            Expr::Name(n) => RatFun::var(self.var(n)),
            Expr::Neg(a) => self.ratfun_of(a)?.neg(),
            Expr::Bin(op, a, b) => {
                if let (BinOp::Pow, Some(k)) = (op, b.small_integer()) {
                    return self.ratfun_of(a)?.pow(k);
                }
                if *op == BinOp::Pow {
                    return Some(self.opaque(e));
                }
                let (x, y) = (self.ratfun_of(a)?, self.ratfun_of(b)?);
                match op {
                    BinOp::Add => x.add(&y),
                    BinOp::Sub => x.sub(&y),
                    BinOp::Mul => x.mul(&y),
                    BinOp::Div => x.div(&y)?,
                    BinOp::Pow => return Some(self.opaque(e)),
                }
            }
            Expr::Call(..) => self.opaque(e),
        })
    }

    fn opaque(&mut self, e: &Expr) -> RatFun {
        RatFun::var(self.intern(e.to_string(), Some(e.clone())))
    }

    /// Atom `a` as an expression: its name, or the subexpression an opaque atom stands for.
    fn atom(&self, a: usize) -> Expr {
        match self.opaque.get(a) {
            Some(Some(e)) => e.clone(),
            _ => poly::name_atom(&self.names, a),
        }
    }

    /// A rational function as an expression of the model's symbols.
    pub fn expr(&self, r: &RatFun) -> Expr {
        r.to_expr(&|a| self.atom(a))
    }

    /// A rational function printed in the expression language.
    pub fn show(&self, r: &RatFun) -> String {
        self.expr(r).to_string()
    }
}

/// The decimal number that `x` prints as, exactly: 0.1 is 1/10, not the binary double.
pub fn decimal(x: f64) -> Option<BigRational> {
    if !x.is_finite() {
        return None;
    }
    // Most entries of a model of many parts are zeros: no printing and parsing for them.
    if x == 0.0 {
        return Some(BigRational::from_integer(BigInt::from(0)));
    }
    let s = format!("{}", x.abs());
    let (int, frac) = s.split_once('.').unwrap_or((&s, ""));
    let digits: BigInt = format!("{int}{frac}").parse().ok()?;
    let scale = BigInt::from(10u32).pow(frac.len() as u32);
    let r = BigRational::new(digits, scale);
    Some(if x < 0.0 { -r } else { r })
}
