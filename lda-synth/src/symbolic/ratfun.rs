//! Exact rational functions over Q, kept in a canonical lowest-terms form.
//!
//! A [`RatFun`] is an element num/den of the field Q(x_0, x_1, …) of fractions of
//! [`Poly`]. Since Q\[x_0, …\] is a unique factorisation domain, a fraction has a representation
//! with gcd(num, den) = 1 that is unique up to a common nonzero rational factor; we fix that
//! factor by requiring den to have coprime integer coefficients and a positive leading
//! coefficient (in [`Monomial`](super::poly::Monomial) order). Zero is 0/1. Hence equal rational
//! functions have identical representations (and print identically), and derived `==` is
//! mathematical equality; [`RatFun::equals`] checks num·den' = num'·den directly.
//!
//! Sums use Henrici's trick: with g = gcd(b, d), a/b + c/d = (a·d/g + c·b/g) / (b·d/g), and the
//! only possible common factor of that numerator and denominator is a divisor of g. Products
//! cancel crosswise: (a/b)(c/d) = ((a/g₁)(c/g₂)) / ((b/g₂)(d/g₁)) with g₁ = gcd(a, d),
//! g₂ = gcd(c, b), which is already in lowest terms.

use num_bigint::BigInt;
use num_integer::Integer;
use num_rational::BigRational;
use num_traits::{One, Signed};
use std::sync::LazyLock;

use super::poly::{integer, name_atom, product, term_factors, Poly};
use crate::lang::expr::{BinOp, Expr};

/// A rational function num/den in lowest terms.
///
/// Invariant: den ≠ 0, gcd(num, den) = 1, den has coprime integer coefficients and a positive
/// leading coefficient; zero is 0/1, stored with an empty `den` that stands for 1 (most
/// entries of a model of many parts are zeros: they allocate nothing), read by [`RatFun::den`].
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct RatFun {
    num: Poly,
    den: Poly,
}

impl Default for RatFun {
    fn default() -> Self {
        RatFun::zero()
    }
}

/// `a / g`, which the caller knows to be exact.
fn exact(a: &Poly, g: &Poly) -> Poly {
    if g.is_one() {
        return a.clone();
    }
    match a.div_exact(g) {
        Some(q) => q,
        None => {
            // Unreachable: g is a gcd of a and something else.
            debug_assert!(false, "gcd does not divide");
            a.clone()
        }
    }
}

impl RatFun {
    /// `num/den` in canonical lowest terms; `None` if `den` is zero.
    pub fn new(num: Poly, den: Poly) -> Option<Self> {
        if den.is_zero() {
            return None;
        }
        if num.is_zero() {
            return Some(RatFun::zero());
        }
        if den.as_constant().is_some() {
            return Some(RatFun::normalised(num, den));
        }
        let g = num.gcd(&den);
        if g.is_one() {
            return Some(RatFun::normalised(num, den));
        }
        let (n, d) = (exact(&num, &g), exact(&den, &g));
        Some(RatFun::normalised(n, d))
    }

    /// Scales coprime `num`, `den ≠ 0` so that `den` is integer-primitive with positive leading
    /// coefficient.
    fn normalised(num: Poly, den: Poly) -> Self {
        if num.is_zero() {
            return RatFun::zero();
        }
        let Some((_, lc)) = den.leading() else {
            return RatFun::zero();
        };
        let c = den.content();
        let s = if lc.is_negative() { -c } else { c };
        if s.is_one() {
            RatFun { num, den }
        } else {
            let inv = s.recip();
            RatFun {
                num: num.scale(&inv),
                den: den.scale(&inv),
            }
        }
    }

    /// The polynomial `p` as `p/1`.
    pub fn from_poly(p: Poly) -> Self {
        if p.is_zero() {
            return RatFun::zero();
        }
        RatFun {
            num: p,
            den: Poly::one(),
        }
    }

    /// The zero function `0/1`.
    pub fn zero() -> Self {
        RatFun {
            num: Poly::zero(),
            den: Poly::zero(),
        }
    }

    /// The constant 1.
    pub fn one() -> Self {
        RatFun::from_poly(Poly::one())
    }

    /// A rational constant.
    pub fn constant(c: BigRational) -> Self {
        RatFun::from_poly(Poly::constant(c))
    }

    /// Variable `i`.
    pub fn var(i: usize) -> Self {
        RatFun::from_poly(Poly::var(i))
    }

    /// The numerator.
    pub fn num(&self) -> &Poly {
        &self.num
    }

    /// The denominator (integer-primitive, positive leading coefficient).
    pub fn den(&self) -> &Poly {
        static ONE: LazyLock<Poly> = LazyLock::new(Poly::one);
        match self.num.is_zero() {
            true => &ONE,
            false => &self.den,
        }
    }

    /// Whether this is zero.
    pub fn is_zero(&self) -> bool {
        self.num.is_zero()
    }

    /// Whether this is the constant 1.
    pub fn is_one(&self) -> bool {
        self.num.is_one() && self.den.is_one()
    }

    /// Sum.
    pub fn add(&self, o: &Self) -> Self {
        if self.is_zero() {
            return o.clone();
        }
        if o.is_zero() {
            return self.clone();
        }
        let (a, b, c, d) = (&self.num, &self.den, &o.num, &o.den);
        if b == d {
            let n = a.add(c);
            return RatFun::new(n, b.clone()).unwrap_or_else(RatFun::zero);
        }
        let g = b.gcd(d);
        if g.is_one() {
            // Coprime denominators: the result is already in lowest terms.
            return RatFun::normalised(a.mul(d).add(&c.mul(b)), b.mul(d));
        }
        let (b1, d1) = (exact(b, &g), exact(d, &g));
        let n = a.mul(&d1).add(&c.mul(&b1));
        if n.is_zero() {
            return RatFun::zero();
        }
        let den = b1.mul(d);
        let t = n.gcd(&g);
        RatFun::normalised(exact(&n, &t), exact(&den, &t))
    }

    /// Difference `self - o`.
    pub fn sub(&self, o: &Self) -> Self {
        self.add(&o.neg())
    }

    /// Product.
    pub fn mul(&self, o: &Self) -> Self {
        if self.is_zero() || o.is_zero() {
            return RatFun::zero();
        }
        let (a, b, c, d) = (&self.num, &self.den, &o.num, &o.den);
        if b.is_one() && d.is_one() {
            return RatFun::from_poly(a.mul(c));
        }
        let g1 = a.gcd(d);
        let g2 = c.gcd(b);
        let num = exact(a, &g1).mul(&exact(c, &g2));
        let den = exact(b, &g2).mul(&exact(d, &g1));
        RatFun::normalised(num, den)
    }

    /// Negation.
    pub fn neg(&self) -> Self {
        RatFun {
            num: self.num.neg(),
            den: self.den.clone(),
        }
    }

    /// `1/self`, `None` for zero.
    fn inv(&self) -> Option<Self> {
        if self.is_zero() {
            return None;
        }
        Some(RatFun::normalised(self.den.clone(), self.num.clone()))
    }

    /// Quotient `self / o`; `None` for division by zero.
    pub fn div(&self, o: &Self) -> Option<Self> {
        Some(self.mul(&o.inv()?))
    }

    /// `self^e` for any integer `e` (with `f^0 = 1`, also for `f = 0`); `None` for `0^e`, `e < 0`.
    pub fn pow(&self, e: i32) -> Option<Self> {
        if e == 0 {
            return Some(RatFun::one());
        }
        let base = if e < 0 { self.inv()? } else { self.clone() };
        if base.is_zero() {
            return Some(RatFun::zero());
        }
        let k = e.unsigned_abs();
        // Powers of coprime polynomials stay coprime; Gauss's lemma keeps den primitive.
        Some(RatFun::normalised(base.num.pow(k), base.den.pow(k)))
    }

    /// Floating-point value num(values)/den(values) (see [`Poly::eval`]).
    pub fn eval(&self, values: &[f64]) -> f64 {
        if self.is_zero() {
            return 0.0;
        }
        self.num.eval(values) / self.den.eval(values)
    }

    /// Exact equality as rational functions (cross-multiplication), independent of
    /// normalisation.
    pub fn equals(&self, o: &Self) -> bool {
        self.num.mul(o.den()) == o.num.mul(self.den())
    }

    /// The rational function as an expression tree that reads like a paper: `(k_vg + h)/H`,
    /// `-(k_vg + h)/H`, `-c*i_g^2/H`, `c*i_g/J`, `0`, `1`, `x + 1`, `(a + b)/(c + d)`,
    /// `a/(b*c)`, `-a/(b*c)`, `3*a/(2*b)`; variable `i` is `atom(i)`. It is the tree the
    /// expression parser builds from its printed form.
    ///
    /// Rules: a denominator 1 gives the numerator alone ([`Poly::to_expr`]). Otherwise the
    /// numerator's coefficient denominators are moved to the denominator (`3*a/(2*b)` rather than
    /// `3*a/2/b`); a numerator whose coefficients are all negative is the negation of its
    /// negation; a denominator is bare only if it is one variable to some power with
    /// coefficient 1 (`a/x^2`), an integer factor multiplies it (`(2*b)`, `(6*(c + d))`).
    pub fn to_expr(&self, atom: &dyn Fn(usize) -> Expr) -> Expr {
        // Zero (most entries of a model of many parts) as `Poly::to_expr` writes it.
        if self.num.is_zero() {
            return Expr::Num(0.0);
        }
        if self.den().is_one() {
            return self.num.to_expr(atom);
        }
        // Common denominator of the numerator's coefficients.
        let q = self
            .num
            .terms()
            .fold(BigInt::one(), |l, (_, c)| l.lcm(c.denom()));
        let n = self.num.scale(&BigRational::from_integer(q.clone()));
        let negative = n.terms().all(|(_, c)| c.is_negative());
        let n = if negative { n.neg() } else { n };
        let num = match n.as_monomial() {
            // One term: a leading minus negates its first factor.
            Some((c, m)) => product(term_factors(&m, c.numer(), atom), negative, c.denom()),
            None if negative => Expr::Neg(Box::new(n.to_expr(atom))),
            None => n.to_expr(atom),
        };
        let den = match self.den.as_monomial() {
            // Primitive: a single-term denominator has coefficient 1.
            Some((_, m)) => {
                let mut factors = term_factors(&m, &BigInt::one(), atom);
                if !q.is_one() {
                    factors.insert(0, integer(&q));
                }
                product(factors, false, &BigInt::one())
            }
            None if q.is_one() => self.den.to_expr(atom),
            None => Expr::Bin(
                BinOp::Mul,
                Box::new(integer(&q)),
                Box::new(self.den.to_expr(atom)),
            ),
        };
        Expr::Bin(BinOp::Div, Box::new(num), Box::new(den))
    }

    /// [`RatFun::to_expr`] printed in the expression language (variable `i` is `names[i]`).
    pub fn display(&self, names: &[String]) -> String {
        self.to_expr(&|i| name_atom(names, i)).to_string()
    }

    /// The partial derivative with respect to variable `var` by the quotient rule,
    /// (num'·den − num·den')/den², in canonical lowest terms.
    pub fn derivative(&self, var: usize) -> RatFun {
        if self.is_zero() {
            return RatFun::zero();
        }
        let dn = self.num.derivative(var);
        let dd = self.den.derivative(var);
        // den ≠ 0, so `new` succeeds; num' may share factors with den (d/dx (xy + 1)/y = 1).
        let (num, den) = if dd.is_zero() {
            (dn, self.den.clone())
        } else {
            (dn.mul(&self.den).sub(&self.num.mul(&dd)), self.den.pow(2))
        };
        RatFun::new(num, den).unwrap_or_else(RatFun::zero)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::symbolic::poly::Monomial;
    use num_bigint::BigInt;
    use proptest::prelude::*;

    fn q(n: i64) -> BigRational {
        BigRational::from_integer(BigInt::from(n))
    }

    fn qq(n: i64, d: i64) -> BigRational {
        BigRational::new(BigInt::from(n), BigInt::from(d))
    }

    fn v(i: usize) -> RatFun {
        RatFun::var(i)
    }

    fn k(n: i64) -> RatFun {
        RatFun::constant(q(n))
    }

    fn div(a: &RatFun, b: &RatFun) -> RatFun {
        a.div(b).expect("nonzero divisor")
    }

    fn paper_names() -> Vec<String> {
        ["c", "i_g", "J", "k_vg", "h", "H", "k_u", "L"]
            .iter()
            .map(|s| s.to_string())
            .collect()
    }

    // indices into paper_names
    const C: usize = 0;
    const IG: usize = 1;
    const J: usize = 2;
    const KVG: usize = 3;
    const SH: usize = 4;
    const BH: usize = 5;
    const KU: usize = 6;
    const L: usize = 7;

    use lda_test_support::rng::Lcg;

    /// Random polynomial with small integer coefficients in `nvars` variables.
    fn rand_poly(rng: &mut Lcg, nvars: usize, nterms: usize) -> Poly {
        let mut terms = Vec::new();
        for _ in 0..nterms {
            let pairs: Vec<(usize, u32)> = (0..nvars)
                .map(|i| (i, (rng.below(3) as u32).saturating_sub(1)))
                .collect();
            let coef = rng.below(7) as i64 - 3;
            terms.push((Monomial::from_pairs(pairs), q(coef)));
        }
        Poly::from_terms(terms)
    }

    fn rand_nonzero(rng: &mut Lcg, nvars: usize, nterms: usize) -> Poly {
        loop {
            let p = rand_poly(rng, nvars, nterms);
            if !p.is_zero() {
                return p;
            }
        }
    }

    #[test]
    fn paper_display() {
        let n = paper_names();
        let s = |r: &RatFun| r.display(&n);
        let kh = v(KVG).add(&v(SH));
        assert_eq!(s(&div(&kh, &v(BH))), "(k_vg + h)/H");
        assert_eq!(s(&div(&kh, &v(BH)).neg()), "-(k_vg + h)/H");
        // the same built the other way round: (-h - k_vg)/H
        assert_eq!(s(&div(&v(SH).neg().sub(&v(KVG)), &v(BH))), "-(k_vg + h)/H");
        let ci2 = v(C).mul(&v(IG)).mul(&v(IG));
        assert_eq!(s(&div(&ci2, &v(BH)).neg()), "-c*i_g^2/H");
        assert_eq!(s(&div(&v(C).mul(&v(IG)), &v(J))), "c*i_g/J");
        assert_eq!(s(&div(&v(KU), &v(L))), "k_u/L");
        assert_eq!(s(&RatFun::zero()), "0");
        assert_eq!(s(&RatFun::one()), "1");
        assert_eq!(s(&v(C).add(&k(1))), "c + 1");
        let ab = v(C).add(&v(IG));
        let cd = v(J).add(&v(KVG));
        assert_eq!(s(&div(&ab, &cd)), "(c + i_g)/(J + k_vg)");
        assert_eq!(s(&div(&v(C), &v(IG).mul(&v(J)))), "c/(i_g*J)");
        assert_eq!(s(&div(&v(C), &v(IG).mul(&v(J))).neg()), "-c/(i_g*J)");
        assert_eq!(s(&div(&v(C).mul(&k(3)), &v(IG).mul(&k(2)))), "3*c/(2*i_g)");
        assert_eq!(
            s(&div(&v(C).mul(&k(-3)), &v(IG).mul(&k(2)))),
            "-3*c/(2*i_g)"
        );
        // more shapes
        assert_eq!(s(&div(&v(C), &v(BH).mul(&v(BH)))), "c/H^2");
        assert_eq!(s(&div(&k(1), &v(BH))), "1/H");
        assert_eq!(s(&div(&k(-2), &v(BH))), "-2/H");
        assert_eq!(s(&div(&v(C), &v(BH).mul(&k(2)))), "c/(2*H)");
        assert_eq!(s(&div(&v(C), &k(2))), "c/2");
        assert_eq!(s(&div(&v(C).sub(&v(IG)), &v(BH))), "(c - i_g)/H");
        assert_eq!(
            s(&div(&v(C), &v(BH).mul(&k(2)).add(&k(2)))),
            "c/(2*(H + 1))"
        );
        assert_eq!(s(&div(&v(C), &v(BH).mul(&k(3)))), "c/(3*H)");
        // numerator with fractional coefficients: (c/2 + i_g/3)/(J + 1)
        let n1 = v(C)
            .mul(&RatFun::constant(qq(1, 2)))
            .add(&v(IG).mul(&RatFun::constant(qq(1, 3))));
        assert_eq!(s(&div(&n1, &v(J).add(&k(1)))), "(3*c + 2*i_g)/(6*(J + 1))");
        // den sign normalisation: c/(i_g - ... ) with negative leading coefficient
        assert_eq!(s(&div(&v(C), &v(J).sub(&v(IG)))), "-c/(i_g - J)");
        // cancellation
        let g = v(J).add(&v(L));
        assert_eq!(s(&div(&kh.mul(&g), &v(BH).mul(&g))), "(k_vg + h)/H");
        assert_eq!(s(&div(&kh, &kh)), "1");
    }

    #[test]
    fn division_by_zero() {
        assert_eq!(v(0).div(&RatFun::zero()), None);
        assert_eq!(RatFun::new(Poly::one(), Poly::zero()), None);
        assert_eq!(RatFun::zero().pow(-1), None);
        assert_eq!(RatFun::zero().pow(0), Some(RatFun::one()));
        assert_eq!(v(0).sub(&v(0)).div(&v(0).sub(&v(0))), None);
        assert_eq!(RatFun::zero().div(&v(1)), Some(RatFun::zero()));
    }

    #[test]
    fn pow_and_identities() {
        let f = div(&v(0).add(&k(1)), &v(1).sub(&k(2)));
        assert_eq!(f.pow(2), Some(f.mul(&f)));
        assert_eq!(f.pow(-2), Some(div(&RatFun::one(), &f.mul(&f))));
        assert_eq!(f.pow(1), Some(f.clone()));
        assert!(f.pow(-1).is_some_and(|g| g.mul(&f).is_one()));
        assert!(f.sub(&f).is_zero());
        assert!(div(&f, &f).is_one());
        assert_eq!(RatFun::from_poly(Poly::var(3)), v(3));
        assert_eq!(RatFun::default(), RatFun::zero());
    }

    #[test]
    fn canonical_form_random() {
        let mut rng = Lcg(31337);
        for _ in 0..150 {
            let a = rand_poly(&mut rng, 4, 3);
            let b = rand_nonzero(&mut rng, 4, 3);
            let g = rand_nonzero(&mut rng, 4, 3);
            let s = Poly::constant(qq(rng.below(5) as i64 + 1, rng.below(5) as i64 + 1));
            let s = if rng.below(2) == 0 { s.neg() } else { s };
            let f1 = RatFun::new(a.clone(), b.clone()).expect("b nonzero");
            // (a g s) / (b g): the same function
            let f2 = RatFun::new(a.mul(&g).mul(&s), b.mul(&g).mul(&s)).expect("nonzero");
            assert_eq!(f1, f2);
            assert!(f1.equals(&f2));
            let n = ["a", "b", "c", "d"].map(String::from);
            assert_eq!(f1.display(&n), f2.display(&n));
            // invariants
            assert!(f1.den().leading().is_some_and(|(_, c)| c.is_positive()));
            assert!(f1.den().content().is_one());
            assert!(f1.den().terms().all(|(_, c)| c.is_integer()));
            assert!(f1.num().gcd(f1.den()).is_one() || f1.is_zero());
            // sum built two ways
            let h = RatFun::new(g.clone(), b.clone()).expect("nonzero");
            let lhs = f1.add(&h);
            let rhs = RatFun::new(a.add(&g), b.clone()).expect("nonzero");
            assert_eq!(lhs, rhs);
            assert!(!f1.add(&RatFun::one()).equals(&f1));
        }
    }

    #[test]
    fn equals_is_normalisation_independent() {
        let a = v(0).add(&v(1));
        let b = v(0).sub(&v(1));
        let f = div(&a, &b);
        let g = div(&a.mul(&a), &a.mul(&b));
        assert!(f.equals(&g));
        assert_eq!(f, g);
        assert!(!f.equals(&div(&b, &a)));
        assert!(RatFun::zero().equals(&v(2).sub(&v(2))));
    }

    #[test]
    fn eval_random_points() {
        // f = (x0^2 - x1) / (3 x2 + x0 x1) + x3 / (x0 - 1/2)
        let f = div(
            &v(0).mul(&v(0)).sub(&v(1)),
            &k(3).mul(&v(2)).add(&v(0).mul(&v(1))),
        )
        .add(&div(&v(3), &v(0).sub(&RatFun::constant(qq(1, 2)))));
        let mut rng = Lcg(5);
        let mut checked = 0;
        for _ in 0..200 {
            let p: Vec<f64> = (0..4).map(|_| rng.f64_in(-3.0, 3.0)).collect();
            let d1 = 3.0 * p[2] + p[0] * p[1];
            let d2 = p[0] - 0.5;
            if d1.abs() < 1e-2 || d2.abs() < 1e-2 {
                continue;
            }
            let want = (p[0] * p[0] - p[1]) / d1 + p[3] / d2;
            let got = f.eval(&p);
            assert!(
                (got - want).abs() <= 1e-9 * (1.0 + want.abs()),
                "{got} vs {want}"
            );
            checked += 1;
        }
        assert!(checked > 150);
    }

    #[test]
    fn derivative_quotient_rule() {
        // d/dx0 (1/x0) = -1/x0^2; d/dx1 (x0/x1 + x1) = 1 - x0/x1^2
        let inv = div(&k(1), &v(0));
        assert_eq!(inv.derivative(0), div(&k(-1), &v(0).mul(&v(0))));
        assert!(inv.derivative(1).is_zero());
        // The numerator's derivative cancels the denominator: d/dx0 (x0 x1 + 1)/x1 = 1.
        let g = div(&v(0).mul(&v(1)).add(&k(1)), &v(1));
        assert!(g.derivative(0).is_one());
        let f = div(&v(0), &v(1)).add(&v(1));
        let want = k(1).sub(&div(&v(0), &v(1).mul(&v(1))));
        assert_eq!(f.derivative(1), want);
        let mut rng = Lcg(77);
        for _ in 0..60 {
            let f = RatFun::new(rand_poly(&mut rng, 3, 3), rand_nonzero(&mut rng, 3, 3));
            let g = RatFun::new(rand_poly(&mut rng, 3, 3), rand_nonzero(&mut rng, 3, 3));
            let (f, g) = (f.expect("nonzero"), g.expect("nonzero"));
            for x in 0..3 {
                let d = f.mul(&g).derivative(x);
                let rule = f.derivative(x).mul(&g).add(&f.mul(&g.derivative(x)));
                assert_eq!(d, rule);
                let again = RatFun::new(d.num().clone(), d.den().clone());
                assert_eq!(again.as_ref(), Some(&d));
            }
        }
    }

    /// Expression trees for the property test.
    #[derive(Debug, Clone)]
    enum E {
        Var(usize),
        Const(i64),
        Add(Box<E>, Box<E>),
        Sub(Box<E>, Box<E>),
        Mul(Box<E>, Box<E>),
        Div(Box<E>, Box<E>),
    }

    fn arb_e() -> impl Strategy<Value = E> {
        let leaf = prop_oneof![
            3 => (0..4usize).prop_map(E::Var),
            1 => (-3i64..=3).prop_map(E::Const),
        ];
        leaf.prop_recursive(8, 80, 2, |inner| {
            prop_oneof![
                2 => (inner.clone(), inner.clone())
                    .prop_map(|(a, b)| E::Add(Box::new(a), Box::new(b))),
                2 => (inner.clone(), inner.clone())
                    .prop_map(|(a, b)| E::Sub(Box::new(a), Box::new(b))),
                3 => (inner.clone(), inner.clone())
                    .prop_map(|(a, b)| E::Mul(Box::new(a), Box::new(b))),
                3 => (inner.clone(), inner).prop_map(|(a, b)| E::Div(Box::new(a), Box::new(b))),
            ]
        })
    }

    /// Exact construction; `None` on division by zero.
    fn build(e: &E) -> Option<RatFun> {
        Some(match e {
            E::Var(i) => v(*i),
            E::Const(c) => k(*c),
            E::Add(a, b) => build(a)?.add(&build(b)?),
            E::Sub(a, b) => build(a)?.sub(&build(b)?),
            E::Mul(a, b) => build(a)?.mul(&build(b)?),
            E::Div(a, b) => build(a)?.div(&build(b)?)?,
        })
    }

    /// f64 evaluation of the same construction: (value, magnitude bound); `None` near a
    /// singularity (a divisor that is small or much smaller than its own magnitude).
    fn eval_f(e: &E, p: &[f64]) -> Option<(f64, f64)> {
        Some(match e {
            E::Var(i) => (p[*i], p[*i].abs()),
            E::Const(c) => (*c as f64, (*c as f64).abs()),
            E::Add(a, b) | E::Sub(a, b) => {
                let (x, mx) = eval_f(a, p)?;
                let (y, my) = eval_f(b, p)?;
                let v = if matches!(e, E::Add(..)) {
                    x + y
                } else {
                    x - y
                };
                (v, mx + my)
            }
            E::Mul(a, b) => {
                let (x, mx) = eval_f(a, p)?;
                let (y, my) = eval_f(b, p)?;
                (x * y, mx * my)
            }
            E::Div(a, b) => {
                let (x, mx) = eval_f(a, p)?;
                let (y, my) = eval_f(b, p)?;
                if y.abs() < 1e-3 || y.abs() < 1e-4 * my {
                    return None;
                }
                (x / y, mx / y.abs() + mx * my / (y * y))
            }
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(500))]
        #[test]
        fn eval_matches_f64_construction(
            e in arb_e(),
            p in prop::array::uniform4(-3.0f64..3.0),
        ) {
            let exact = build(&e);
            prop_assume!(exact.is_some());
            let f = exact.unwrap();
            let approx = eval_f(&e, &p);
            prop_assume!(approx.is_some());
            let (want, mag) = approx.unwrap();
            let den = f.den().eval(&p);
            prop_assume!(den.abs() > 1e-6);
            let got = f.eval(&p);
            let tol = 1e-9 * want.abs().max(1.0).max(mag.min(1e6));
            prop_assert!((got - want).abs() <= tol, "{} vs {} (mag {}) for {}", got, want, mag,
                f.display(&["a", "b", "c", "d"].map(String::from)));
            // canonical: rebuilding from num/den gives the same value object
            let again = RatFun::new(f.num().clone(), f.den().clone());
            prop_assert_eq!(again.as_ref(), Some(&f));
        }
    }
}
