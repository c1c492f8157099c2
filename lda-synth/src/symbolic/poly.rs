//! Exact multivariate polynomials with rational coefficients.
//!
//! A [`Poly`] is an element of Q\[x_0, x_1, …\]: a finite sum of terms c·M, c a nonzero rational
//! and M = x_0^e_0·x_1^e_1·… a [`Monomial`]; variables are identified by their index. Terms are
//! stored sorted in the lexicographic order with x_0 most significant and larger exponents first
//! (see the `Ord` of [`Monomial`]). That order is a monomial order — a well-order with
//! a < b ⇒ a·m < b·m — so the leading (first) term of a product is the product of the leading
//! terms, and division by leading terms terminates. [`Poly::div_exact`] is that division (with a
//! heap of pending products, after Monagan and Pearce), accepted only when it leaves no
//! remainder; the quotient's degree in every variable is at most the difference of the operands'
//! degrees, which also bounds the work when the division fails.
//!
//! [`Poly::gcd`] is a true multivariate gcd over Q (by Gauss's lemma: the gcd over Z of the
//! integer-primitive parts, up to a unit). First the integer contents and the common monomial
//! factor are split off. A variable occurring in only one argument cannot occur in the gcd, so the
//! gcd is then the gcd of that argument's coefficients with respect to it, in fewer variables.
//! For every remaining variable x both arguments are mapped to F_p\[x\] by substituting fixed
//! pseudo-random residues for the other variables; when both keep their x-degree, the degree of
//! the gcd of the images bounds deg_x of the gcd from above (the image of the gcd divides both
//! images and keeps its degree). A bound 0 means the gcd is free of x, and it is the gcd of the
//! x-coefficients; bounds equal to the degrees of one argument make that argument the candidate,
//! tried by exact division. Otherwise Brown's dense modular algorithm is used: modulo primes
//! p < 2^31 that do not divide the leading coefficients, the gcd in F_p\[x_1, …, x_k\] is computed
//! recursively by evaluating the last variable at successive points, taking gcds in one variable
//! fewer, and Newton-interpolating the images scaled by the gcd of the leading coefficients.
//! Images whose leading monomial is larger than another's are unlucky and discarded, and every
//! interpolated result is accepted only after trial division, so each modular gcd is exact. The
//! images modulo several primes are combined by Chinese remaindering until the primitive part of
//! the reconstruction divides both arguments over Q; as its leading monomial is that of the gcd
//! modulo a prime, it then is the gcd. Unlucky points and primes are finitely many, and a budget
//! on the number of evaluations hands the rare pathological case to the subresultant polynomial
//! remainder sequence (Collins, Brown; Cohen, *A Course in Computational Algebraic Number
//! Theory*, Alg. 3.3.1), which needs no luck. Every result is exact; randomness only affects speed.

use std::cmp::Ordering;
use std::cmp::Reverse;
use std::collections::{BTreeMap, BTreeSet, BinaryHeap};

use num_bigint::BigInt;
use num_integer::Integer;
use num_rational::BigRational;
use num_traits::{One, Signed, ToPrimitive, Zero};

use crate::lang::expr::{BinOp, Expr};

/// One term of a polynomial: its monomial and its (nonzero) coefficient.
type Term = (Monomial, BigRational);

/// Adds two exponents, saturating at `u32::MAX`. Callers bound degrees far below that
/// ([`crate::lang::expr::MAX_DEGREE`] for model entries, the term and work limits of the
/// elimination), so a saturated exponent is never a result, and no input panics.
fn add_exp(a: u32, b: u32) -> u32 {
    a.saturating_add(b)
}

/// Multiplies an exponent by a power, saturating like [`add_exp`].
fn mul_exp(a: u32, e: u32) -> u32 {
    a.saturating_mul(e)
}

/// `a * b`, skipping the gcd normalisation when both are integers.
fn q_mul(a: &BigRational, b: &BigRational) -> BigRational {
    if a.is_integer() && b.is_integer() {
        BigRational::from_integer(a.numer() * b.numer())
    } else {
        a * b
    }
}

/// `a + b` (or `a - b`), skipping the normalisation for integers.
fn q_add(a: &BigRational, b: &BigRational, negate_b: bool) -> BigRational {
    match (a.is_integer() && b.is_integer(), negate_b) {
        (true, false) => BigRational::from_integer(a.numer() + b.numer()),
        (true, true) => BigRational::from_integer(a.numer() - b.numer()),
        (false, false) => a + b,
        (false, true) => a - b,
    }
}

/// `*a += b` (or `-=`), skipping the normalisation for integers.
fn q_add_assign(a: &mut BigRational, b: &BigRational, negate_b: bool) {
    if a.is_integer() && b.is_integer() {
        let (mut n, _) = std::mem::take(a).into_raw();
        if negate_b {
            n -= b.numer();
        } else {
            n += b.numer();
        }
        *a = BigRational::from_integer(n);
    } else if negate_b {
        *a -= b;
    } else {
        *a += b;
    }
}

/// A monomial: sorted (variable index, exponent > 0) pairs.
///
/// The invariant is that the variable indices are strictly increasing and every exponent is
/// positive; [`Monomial::from_pairs`] establishes it for arbitrary input, and [`Poly::from_terms`]
/// normalises the monomials it is given. The empty monomial is 1.
///
/// **Order.** `Ord` is the lexicographic order on dense exponent vectors with variable 0 most
/// significant and *larger exponents first*: `a < b` (`a` is printed first, `a` is "leading")
/// when at the first variable where their exponents differ `a` has the larger exponent. So
/// `x0 < x1`, `x0^2 < x0*x1 < x0 < x1^5 < 1`: monomials with lower-index variables come first and
/// the constant monomial comes last. This is a monomial order (compatible with multiplication).
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct Monomial(pub Vec<(usize, u32)>);

impl Ord for Monomial {
    fn cmp(&self, other: &Self) -> Ordering {
        let (a, b) = (&self.0, &other.0);
        let mut i = 0;
        loop {
            match (a.get(i), b.get(i)) {
                (None, None) => return Ordering::Equal,
                // `self` has a further variable with a positive exponent where `other` has 0.
                (Some(_), None) => return Ordering::Less,
                (None, Some(_)) => return Ordering::Greater,
                (Some(&(va, ea)), Some(&(vb, eb))) => {
                    if va != vb {
                        // The one holding the smaller variable has the larger exponent there.
                        return va.cmp(&vb);
                    }
                    if ea != eb {
                        return eb.cmp(&ea);
                    }
                    i += 1;
                }
            }
        }
    }
}

impl PartialOrd for Monomial {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl Monomial {
    /// The monomial 1 (no variables).
    pub fn one() -> Self {
        Monomial(Vec::new())
    }

    /// The monomial consisting of variable `i` to the first power.
    pub fn var(i: usize) -> Self {
        Monomial(vec![(i, 1)])
    }

    /// Builds a monomial from arbitrary (variable, exponent) pairs: sorts them, adds the
    /// exponents of repeated variables (saturating) and drops zero exponents.
    pub fn from_pairs(pairs: impl IntoIterator<Item = (usize, u32)>) -> Self {
        let mut v: Vec<(usize, u32)> = pairs.into_iter().filter(|&(_, e)| e > 0).collect();
        v.sort_unstable_by_key(|&(var, _)| var);
        let mut out: Vec<(usize, u32)> = Vec::with_capacity(v.len());
        for (var, e) in v {
            match out.last_mut() {
                Some(last) if last.0 == var => last.1 = add_exp(last.1, e),
                _ => out.push((var, e)),
            }
        }
        Monomial(out)
    }

    /// Whether the pairs satisfy the invariant (strictly increasing variables, exponents > 0).
    fn is_normalised(&self) -> bool {
        self.0.iter().all(|&(_, e)| e > 0) && self.0.windows(2).all(|w| w[0].0 < w[1].0)
    }

    /// `self` if it satisfies the invariant, otherwise its normalisation.
    fn normalised(self) -> Self {
        if self.is_normalised() {
            self
        } else {
            Monomial::from_pairs(self.0)
        }
    }

    /// Whether this is the monomial 1.
    pub fn is_one(&self) -> bool {
        self.0.is_empty()
    }

    /// Total degree (sum of the exponents; saturates at `u32::MAX`).
    pub fn degree(&self) -> u32 {
        self.0.iter().fold(0u32, |s, &(_, e)| s.saturating_add(e))
    }

    /// Product of two monomials (exponents saturating at `u32::MAX`).
    pub fn mul(&self, o: &Self) -> Self {
        if o.0.is_empty() {
            return self.clone();
        }
        if self.0.is_empty() {
            return o.clone();
        }
        let (a, b) = (&self.0, &o.0);
        let mut out = Vec::with_capacity(a.len() + b.len());
        let (mut i, mut j) = (0, 0);
        while i < a.len() && j < b.len() {
            let (va, ea) = a[i];
            let (vb, eb) = b[j];
            match va.cmp(&vb) {
                Ordering::Less => {
                    out.push((va, ea));
                    i += 1;
                }
                Ordering::Greater => {
                    out.push((vb, eb));
                    j += 1;
                }
                Ordering::Equal => {
                    out.push((va, add_exp(ea, eb)));
                    i += 1;
                    j += 1;
                }
            }
        }
        out.extend_from_slice(&a[i..]);
        out.extend_from_slice(&b[j..]);
        Monomial(out)
    }

    /// Quotient `self / o`, or `None` if `o` does not divide `self`.
    pub fn div(&self, o: &Self) -> Option<Self> {
        let b = &o.0;
        let mut out = Vec::with_capacity(self.0.len());
        let mut j = 0;
        for &(va, ea) in &self.0 {
            if j < b.len() && b[j].0 < va {
                return None;
            }
            if j < b.len() && b[j].0 == va {
                let eb = b[j].1;
                j += 1;
                match ea.cmp(&eb) {
                    Ordering::Less => return None,
                    Ordering::Equal => {}
                    Ordering::Greater => out.push((va, ea - eb)),
                }
            } else {
                out.push((va, ea));
            }
        }
        if j < b.len() {
            return None;
        }
        Some(Monomial(out))
    }

    /// Greatest common divisor: the minimum of the exponents, variable by variable.
    pub fn gcd(&self, o: &Self) -> Self {
        let (a, b) = (&self.0, &o.0);
        let mut out = Vec::new();
        let (mut i, mut j) = (0, 0);
        while i < a.len() && j < b.len() {
            match a[i].0.cmp(&b[j].0) {
                Ordering::Less => i += 1,
                Ordering::Greater => j += 1,
                Ordering::Equal => {
                    out.push((a[i].0, a[i].1.min(b[j].1)));
                    i += 1;
                    j += 1;
                }
            }
        }
        Monomial(out)
    }

    /// Exponent of variable `var` (0 if it does not occur).
    pub fn exponent(&self, var: usize) -> u32 {
        match self.0.binary_search_by_key(&var, |&(v, _)| v) {
            Ok(k) => self.0[k].1,
            Err(_) => 0,
        }
    }

    /// Splits off variable `var`: its exponent and the monomial without it.
    fn split_var(&self, var: usize) -> (u32, Monomial) {
        match self.0.binary_search_by_key(&var, |&(v, _)| v) {
            Ok(k) => {
                let mut rest = self.0.clone();
                let (_, e) = rest.remove(k);
                (e, Monomial(rest))
            }
            Err(_) => (0, self.clone()),
        }
    }

    /// Splits into the part in the variables of `set` and the part outside it.
    fn split_set(&self, set: &BTreeSet<usize>) -> (Monomial, Monomial) {
        let (inside, outside): (Vec<_>, Vec<_>) = self.0.iter().partition(|(v, _)| set.contains(v));
        (Monomial(inside), Monomial(outside))
    }

    /// `self * var^e` where `var` does not occur in `self`.
    fn with_var(&self, var: usize, e: u32) -> Monomial {
        if e == 0 {
            return self.clone();
        }
        let mut v = self.0.clone();
        let pos = v.partition_point(|&(x, _)| x < var);
        v.insert(pos, (var, e));
        Monomial(v)
    }

    /// `self^e`.
    fn pow(&self, e: u32) -> Monomial {
        if e == 0 {
            return Monomial::one();
        }
        Monomial(self.0.iter().map(|&(v, x)| (v, mul_exp(x, e))).collect())
    }
}

/// A polynomial with rational coefficients; no zero coefficients are stored.
///
/// Terms are kept sorted by [`Monomial`] order (the leading term first) with distinct monomials,
/// so structural equality is equality of polynomials.
///
/// Exponents saturate at `u32::MAX` instead of overflowing; callers keep degrees far below
/// that ([`crate::lang::expr::MAX_DEGREE`]). No public method panics.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct Poly {
    /// Strictly increasing monomials, nonzero coefficients.
    terms: Vec<Term>,
}

impl Default for Poly {
    fn default() -> Self {
        Poly::zero()
    }
}

impl Poly {
    /// The zero polynomial.
    pub fn zero() -> Self {
        Poly { terms: Vec::new() }
    }

    /// The constant polynomial 1.
    pub fn one() -> Self {
        Poly::constant(BigRational::one())
    }

    /// A constant polynomial (zero if `c` is zero).
    pub fn constant(c: BigRational) -> Self {
        if c.is_zero() {
            Poly::zero()
        } else {
            Poly {
                terms: vec![(Monomial::one(), c)],
            }
        }
    }

    /// The polynomial consisting of variable `i`.
    pub fn var(i: usize) -> Self {
        Poly {
            terms: vec![(Monomial::var(i), BigRational::one())],
        }
    }

    /// The single term `c * m` (zero if `c` is zero); `m` is normalised.
    pub fn monomial(c: BigRational, m: Monomial) -> Self {
        if c.is_zero() {
            Poly::zero()
        } else {
            Poly {
                terms: vec![(m.normalised(), c)],
            }
        }
    }

    /// Builds a polynomial from terms in any order: monomials are normalised, coefficients of
    /// equal monomials are summed and zero coefficients dropped.
    pub fn from_terms(terms: impl IntoIterator<Item = (Monomial, BigRational)>) -> Self {
        Poly::from_unsorted(
            terms
                .into_iter()
                .filter(|(_, c)| !c.is_zero())
                .map(|(m, c)| (m.normalised(), c))
                .collect(),
        )
    }

    /// Sorts normalised terms, sums duplicates and drops zeros.
    fn from_unsorted(mut v: Vec<Term>) -> Self {
        v.sort_unstable_by(|a, b| a.0.cmp(&b.0));
        let mut out: Vec<Term> = Vec::with_capacity(v.len());
        for (m, c) in v {
            if let Some(last) = out.last_mut() {
                if last.0 == m {
                    q_add_assign(&mut last.1, &c, false);
                    continue;
                }
            }
            if out.last().is_some_and(|l| l.1.is_zero()) {
                out.pop();
            }
            out.push((m, c));
        }
        if out.last().is_some_and(|l| l.1.is_zero()) {
            out.pop();
        }
        Poly { terms: out }
    }

    /// The terms in [`Monomial`] order (the first is the leading term).
    pub fn terms(&self) -> impl Iterator<Item = (&Monomial, &BigRational)> {
        self.terms.iter().map(|(m, c)| (m, c))
    }

    /// Whether this is the zero polynomial.
    pub fn is_zero(&self) -> bool {
        self.terms.is_empty()
    }

    /// Whether this is the constant 1.
    pub fn is_one(&self) -> bool {
        self.terms.len() == 1 && self.terms[0].0.is_one() && self.terms[0].1.is_one()
    }

    /// Whether this is a constant (including zero).
    fn is_constant(&self) -> bool {
        self.terms.is_empty() || (self.terms.len() == 1 && self.terms[0].0.is_one())
    }

    /// The value of a constant polynomial (`Some(0)` for zero), `None` otherwise.
    pub fn as_constant(&self) -> Option<BigRational> {
        match self.terms.as_slice() {
            [] => Some(BigRational::zero()),
            [(m, c)] if m.is_one() => Some(c.clone()),
            _ => None,
        }
    }

    /// Coefficient and monomial of a single-term polynomial, `None` otherwise (also for zero).
    pub fn as_monomial(&self) -> Option<(BigRational, Monomial)> {
        match self.terms.as_slice() {
            [(m, c)] => Some((c.clone(), m.clone())),
            _ => None,
        }
    }

    /// Number of terms.
    pub fn len(&self) -> usize {
        self.terms.len()
    }

    /// Whether there are no terms, i.e. the polynomial is zero.
    pub fn is_empty(&self) -> bool {
        self.terms.is_empty()
    }

    /// The leading (first in [`Monomial`] order) term, `None` for zero.
    pub fn leading(&self) -> Option<(&Monomial, &BigRational)> {
        self.terms.first().map(|(m, c)| (m, c))
    }

    /// Sum.
    pub fn add(&self, o: &Self) -> Self {
        Poly {
            terms: merge(&self.terms, &o.terms, false),
        }
    }

    /// Difference `self - o`.
    pub fn sub(&self, o: &Self) -> Self {
        Poly {
            terms: merge(&self.terms, &o.terms, true),
        }
    }

    /// Product.
    pub fn mul(&self, o: &Self) -> Self {
        match (self.terms.as_slice(), o.terms.as_slice()) {
            ([], _) | (_, []) => Poly::zero(),
            ([(m, c)], _) => o.mul_term(m, c),
            (_, [(m, c)]) => self.mul_term(m, c),
            (a, b) => {
                let mut v = Vec::with_capacity(a.len() * b.len());
                for (ma, ca) in a {
                    for (mb, cb) in b {
                        v.push((ma.mul(mb), q_mul(ca, cb)));
                    }
                }
                Poly::from_unsorted(v)
            }
        }
    }

    /// `self * c * m` for a nonzero `c` and a normalised `m` (order is preserved).
    fn mul_term(&self, m: &Monomial, c: &BigRational) -> Self {
        Poly {
            terms: self
                .terms
                .iter()
                .map(|(tm, tc)| (tm.mul(m), q_mul(tc, c)))
                .collect(),
        }
    }

    /// Negation.
    pub fn neg(&self) -> Self {
        Poly {
            terms: self.terms.iter().map(|(m, c)| (m.clone(), -c)).collect(),
        }
    }

    /// Multiplication by a rational constant.
    pub fn scale(&self, c: &BigRational) -> Self {
        if c.is_zero() {
            return Poly::zero();
        }
        if c.is_one() {
            return self.clone();
        }
        Poly {
            terms: self
                .terms
                .iter()
                .map(|(m, t)| (m.clone(), q_mul(t, c)))
                .collect(),
        }
    }

    /// `self^e` (with `p^0 = 1`, also for `p = 0`).
    pub fn pow(&self, e: u32) -> Self {
        if e == 0 {
            return Poly::one();
        }
        if let [(m, c)] = self.terms.as_slice() {
            let c = BigRational::new_raw(c.numer().pow(e), c.denom().pow(e));
            return Poly {
                terms: vec![(m.pow(e), c)],
            };
        }
        let mut result = Poly::one();
        let mut base = self.clone();
        let mut e = e;
        loop {
            if e & 1 == 1 {
                result = result.mul(&base);
            }
            e >>= 1;
            if e == 0 {
                return result;
            }
            base = base.mul(&base);
        }
    }

    /// Multiplication by a monomial.
    pub fn mul_monomial(&self, m: &Monomial) -> Self {
        let m = m.clone().normalised();
        if m.is_one() {
            return self.clone();
        }
        Poly {
            terms: self
                .terms
                .iter()
                .map(|(tm, c)| (tm.mul(&m), c.clone()))
                .collect(),
        }
    }

    /// Division by a monomial, `None` if it does not divide every term.
    fn div_monomial(&self, m: &Monomial) -> Option<Self> {
        if m.is_one() {
            return Some(self.clone());
        }
        let terms = self
            .terms
            .iter()
            .map(|(tm, c)| tm.div(m).map(|q| (q, c.clone())))
            .collect::<Option<Vec<_>>>()?;
        Some(Poly { terms })
    }

    /// Exact division: `Some(q)` with `self = q*d`, `None` if `d` does not divide `self`
    /// (and `None` for `d = 0`).
    pub fn div_exact(&self, d: &Self) -> Option<Self> {
        let (lm, lc) = d.leading()?;
        if self.is_zero() {
            return Some(Poly::zero());
        }
        if d.terms.len() == 1 {
            let q = self.div_monomial(lm)?;
            return Some(q.scale(&lc.recip()));
        }
        // Degree box: the quotient's degree in each variable is deg(self) - deg(d).
        let max_var = self
            .terms
            .iter()
            .filter_map(|(m, _)| m.0.last().map(|&(v, _)| v))
            .max();
        let mut bound = vec![0u32; max_var.map_or(0, |v| v + 1)];
        for (m, _) in &self.terms {
            for &(v, e) in &m.0 {
                bound[v] = bound[v].max(e);
            }
        }
        for (m, _) in &d.terms {
            for &(v, e) in &m.0 {
                match bound.get(v) {
                    Some(&b) if b >= e => {}
                    _ => return None,
                }
            }
        }
        for v in d.vars() {
            bound[v] -= d.degree_in(v);
        }
        // Heap division (Monagan & Pearce): the heap holds the next product q_i * d_j of every
        // quotient term, so the current leading term of self - q*d is found without ever
        // forming the remainder.
        let lc_inv = lc.recip();
        let dt = &d.terms;
        let mut q: Vec<Term> = Vec::new();
        let mut heap: BinaryHeap<Reverse<(Monomial, usize, usize)>> = BinaryHeap::new();
        let mut next = 0;
        loop {
            let mono = match (self.terms.get(next), heap.peek()) {
                (None, None) => break,
                (Some((m, _)), None) => m.clone(),
                (None, Some(Reverse((m, _, _)))) => m.clone(),
                (Some((m1, _)), Some(Reverse((m2, _, _)))) => {
                    if m1 <= m2 {
                        m1.clone()
                    } else {
                        m2.clone()
                    }
                }
            };
            let mut coef = BigRational::zero();
            if let Some((m, c)) = self.terms.get(next) {
                if *m == mono {
                    q_add_assign(&mut coef, c, false);
                    next += 1;
                }
            }
            while let Some(Reverse((m, i, j))) = heap.peek() {
                if *m != mono {
                    break;
                }
                let (i, j) = (*i, *j);
                heap.pop();
                q_add_assign(&mut coef, &q_mul(&q[i].1, &dt[j].1), true);
                if j + 1 < dt.len() {
                    heap.push(Reverse((q[i].0.mul(&dt[j + 1].0), i, j + 1)));
                }
            }
            if coef.is_zero() {
                continue;
            }
            let tm = mono.div(lm)?;
            if tm
                .0
                .iter()
                .any(|&(v, e)| bound.get(v).is_none_or(|&b| e > b))
            {
                return None;
            }
            heap.push(Reverse((tm.mul(&dt[1].0), q.len(), 1)));
            q.push((tm, q_mul(&coef, &lc_inv)));
        }
        // The current leading monomials strictly increase, hence so do the quotient's.
        Some(Poly { terms: q })
    }

    /// The same polynomial scaled to leading coefficient 1 (zero stays zero).
    pub fn monic(&self) -> Self {
        match self.leading() {
            Some((_, c)) => self.scale(&c.recip()),
            None => Poly::zero(),
        }
    }

    /// Greatest common divisor, monic (leading coefficient 1 in [`Monomial`] order);
    /// `gcd(0, b)` is `b` made monic, `gcd(0, 0) = 0`, and the gcd of nonzero constants is 1.
    pub fn gcd(&self, o: &Self) -> Self {
        match (self.is_zero(), o.is_zero()) {
            (true, true) => Poly::zero(),
            (true, false) => o.monic(),
            (false, true) => self.monic(),
            (false, false) => match gcd_prim(self, o) {
                Some(g) => g.monic(),
                None => {
                    // Unreachable: every division inside is exact by construction.
                    debug_assert!(false, "inexact division inside gcd");
                    Poly::one()
                }
            },
        }
    }

    /// Least common multiple, monic; zero if either argument is zero.
    pub fn lcm(&self, o: &Self) -> Self {
        if self.is_zero() || o.is_zero() {
            return Poly::zero();
        }
        let g = self.gcd(o);
        match self.div_exact(&g) {
            Some(q) => q.mul(o).monic(),
            None => {
                debug_assert!(false, "gcd does not divide its argument");
                self.mul(o).monic()
            }
        }
    }

    /// The gcd of all monomials (the largest monomial dividing every term); one() for zero.
    pub fn monomial_content(&self) -> Monomial {
        let mut it = self.terms.iter();
        let Some((first, _)) = it.next() else {
            return Monomial::one();
        };
        let mut g = first.clone();
        for (m, _) in it {
            if g.is_one() {
                break;
            }
            g = g.gcd(m);
        }
        g
    }

    /// Rational content: the positive rational `c` such that `self/c` has coprime integer
    /// coefficients (the gcd of the numerators over the lcm of the denominators); 1 for zero.
    pub fn content(&self) -> BigRational {
        if self.is_zero() {
            return BigRational::one();
        }
        let mut g = BigInt::zero();
        let mut l = BigInt::one();
        for (_, c) in &self.terms {
            if !g.is_one() {
                g = g.gcd(c.numer());
            }
            if !c.denom().is_one() {
                l = l.lcm(c.denom());
            }
        }
        BigRational::new(g, l)
    }

    /// `self` divided by ± its content: coprime integer coefficients, positive leading one.
    fn primitive_pos(&self) -> Self {
        let Some((_, lc)) = self.leading() else {
            return Poly::zero();
        };
        let c = self.content();
        let c = if lc.is_negative() { -c } else { c };
        self.scale(&c.recip())
    }

    /// The set of variables that occur.
    pub fn vars(&self) -> BTreeSet<usize> {
        self.terms
            .iter()
            .flat_map(|(m, _)| m.0.iter().map(|&(v, _)| v))
            .collect()
    }

    /// Degree in variable `var` (0 for zero).
    pub fn degree_in(&self, var: usize) -> u32 {
        self.terms
            .iter()
            .map(|(m, _)| m.exponent(var))
            .max()
            .unwrap_or(0)
    }

    /// Floating-point value; variable `i` takes `values[i]` (a missing value counts as NaN).
    pub fn eval(&self, values: &[f64]) -> f64 {
        let mut s = 0.0;
        for (m, c) in &self.terms {
            let mut t = c.to_f64().unwrap_or(f64::NAN);
            for &(v, e) in &m.0 {
                t *= powu(values.get(v).copied().unwrap_or(f64::NAN), e);
            }
            s += t;
        }
        s
    }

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

    /// The polynomial as univariate in `x`: coefficient of `x^i` (free of `x`) at index `i`.
    fn to_univariate(&self, x: usize) -> Vec<Poly> {
        let deg = self.degree_in(x) as usize;
        let mut out: Vec<Vec<Term>> = vec![Vec::new(); deg + 1];
        for (m, c) in &self.terms {
            let (e, rest) = m.split_var(x);
            // Removing x keeps the relative order of terms with equal x-exponent.
            out[e as usize].push((rest, c.clone()));
        }
        out.into_iter().map(|terms| Poly { terms }).collect()
    }

    /// Inverse of [`Poly::to_univariate`].
    fn from_univariate(coeffs: &[Poly], x: usize) -> Poly {
        let mut v = Vec::new();
        for (i, c) in coeffs.iter().enumerate() {
            let e = u32::try_from(i).unwrap_or(u32::MAX);
            v.extend(c.terms.iter().map(|(m, t)| (m.with_var(x, e), t.clone())));
        }
        Poly::from_unsorted(v)
    }

    /// The coefficients (free of the variables in `set`) of `self` viewed as a polynomial in the
    /// variables of `set`; `[self]` if `set` is empty.
    fn coefficients_wrt(&self, set: &BTreeSet<usize>) -> Vec<Poly> {
        if set.is_empty() {
            return vec![self.clone()];
        }
        let mut groups: BTreeMap<Monomial, Vec<Term>> = BTreeMap::new();
        for (m, c) in &self.terms {
            let (inside, outside) = m.split_set(set);
            // Equal inside-parts: removing them keeps the relative order.
            groups.entry(inside).or_default().push((outside, c.clone()));
        }
        groups.into_values().map(|terms| Poly { terms }).collect()
    }

    /// The exact partial derivative with respect to variable `var`.
    pub fn derivative(&self, var: usize) -> Poly {
        let terms = self
            .terms
            .iter()
            .filter(|(m, _)| m.exponent(var) > 0)
            .map(|(m, c)| {
                let (e, rest) = m.split_var(var);
                let c = q_mul(c, &BigRational::from_integer(BigInt::from(e)));
                (rest.with_var(var, e - 1), c)
            })
            .collect();
        // Lowering one exponent of every surviving term keeps them distinct and in order
        // (the order is compatible with division by a common monomial).
        Poly { terms }
    }
}

/// `x^e` in floating point.
fn powu(x: f64, e: u32) -> f64 {
    match i32::try_from(e) {
        Ok(i) => x.powi(i),
        Err(_) => x.powf(f64::from(e)),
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

/// Merges two sorted term lists into `a + b` (or `a - b`).
fn merge(a: &[Term], b: &[Term], negate_b: bool) -> Vec<Term> {
    let mut out = Vec::with_capacity(a.len() + b.len());
    let (mut i, mut j) = (0, 0);
    while i < a.len() && j < b.len() {
        match a[i].0.cmp(&b[j].0) {
            Ordering::Less => {
                out.push(a[i].clone());
                i += 1;
            }
            Ordering::Greater => {
                let c = if negate_b { -&b[j].1 } else { b[j].1.clone() };
                out.push((b[j].0.clone(), c));
                j += 1;
            }
            Ordering::Equal => {
                let c = q_add(&a[i].1, &b[j].1, negate_b);
                if !c.is_zero() {
                    out.push((a[i].0.clone(), c));
                }
                i += 1;
                j += 1;
            }
        }
    }
    out.extend_from_slice(&a[i..]);
    for (m, c) in &b[j..] {
        out.push((m.clone(), if negate_b { -c } else { c.clone() }));
    }
    out
}

// ---------------------------------------------------------------------------------------------
// GCD machinery. Internal functions return `None` only if an exact division unexpectedly fails,
// which cannot happen (every division performed is exact by construction).

/// gcd of two nonzero polynomials: integer-primitive with positive leading coefficient.
fn gcd_prim(a: &Poly, b: &Poly) -> Option<Poly> {
    if a.is_constant() || b.is_constant() {
        return Some(Poly::one());
    }
    let a = a.primitive_pos();
    let b = b.primitive_pos();
    if a == b {
        return Some(a);
    }
    let ma = a.monomial_content();
    let mb = b.monomial_content();
    let mg = ma.gcd(&mb);
    let a = a.div_monomial(&ma)?;
    let b = b.div_monomial(&mb)?;
    let g = gcd_core(&a, &b)?;
    Some(g.mul_monomial(&mg))
}

/// gcd of integer-primitive polynomials with positive leading coefficients and no monomial
/// factor; the result is integer-primitive with positive leading coefficient.
fn gcd_core(a: &Poly, b: &Poly) -> Option<Poly> {
    if a.is_constant() || b.is_constant() {
        return Some(Poly::one());
    }
    if a == b {
        return Some(a.clone());
    }
    let va = a.vars();
    let vb = b.vars();
    if va != vb {
        // A common divisor involves only common variables, so it divides every coefficient with
        // respect to the others.
        let only_a: BTreeSet<usize> = va.difference(&vb).copied().collect();
        let only_b: BTreeSet<usize> = vb.difference(&va).copied().collect();
        let mut list = a.coefficients_wrt(&only_a);
        list.extend(b.coefficients_wrt(&only_b));
        return gcd_many(list);
    }
    let mut bounds: Vec<(usize, usize)> = Vec::with_capacity(va.len());
    let probe = Probe::new(&va);
    let values = probe.term_values(a).zip(probe.term_values(b));
    for &x in &va {
        let d = values
            .as_ref()
            .and_then(|(ta, tb)| probe.gcd_degree_bound((a, ta), (b, tb), x));
        if d == Some(0) {
            // The gcd is free of x: it is the gcd of all x-coefficients.
            let mut list: Vec<Poly> = a.to_univariate(x);
            list.extend(b.to_univariate(x));
            return gcd_many(list);
        }
        bounds.push((x, d.unwrap_or(usize::MAX)));
    }
    // If the bounds equal the degrees of one argument, the gcd is probably that argument.
    for (p, o) in [(a, b), (b, a)] {
        if bounds.iter().all(|&(x, d)| d == p.degree_in(x) as usize) && o.div_exact(p).is_some() {
            return Some(p.clone());
        }
    }
    // The variable with the largest degree bound stays univariate (it is never evaluated).
    let mut order: Vec<usize> = va.iter().copied().collect();
    if let Some(&(base, _)) = bounds.iter().max_by_key(|&&(x, d)| (d, Reverse(x))) {
        order.retain(|&v| v != base);
        order.insert(0, base);
    }
    if let Some(g) = modular_gcd(a, b, &order) {
        return Some(g);
    }
    // Fallback (never needed in practice): subresultant PRS in the variable of least degree.
    let x = va
        .iter()
        .copied()
        .min_by_key(|&x| {
            let (da, db) = (a.degree_in(x), b.degree_in(x));
            (da.min(db), da.max(db))
        })
        .unwrap_or(0);
    prs_gcd(a, b, x)
}

/// gcd of a list of polynomials (zeros ignored); integer-primitive, positive leading
/// coefficient; 1 for an empty list.
fn gcd_many(mut list: Vec<Poly>) -> Option<Poly> {
    list.retain(|p| !p.is_zero());
    if list.is_empty() || list.iter().any(Poly::is_constant) {
        return Some(Poly::one());
    }
    list.sort_by_key(Poly::len);
    list.dedup();
    let mut g = list[0].primitive_pos();
    for p in &list[1..] {
        if g.is_constant() {
            break;
        }
        if p.div_exact(&g).is_none() {
            g = gcd_prim(&g, p)?;
        }
    }
    Some(g)
}

/// Divides every coefficient of a univariate polynomial by `c`.
fn div_coeffs(u: &mut [Poly], c: &Poly) -> Option<()> {
    if c.is_one() {
        return Some(());
    }
    for t in u.iter_mut() {
        if !t.is_zero() {
            *t = t.div_exact(c)?;
        }
    }
    Some(())
}

/// gcd via the subresultant PRS in variable `x` (both arguments involve `x`).
fn prs_gcd(a: &Poly, b: &Poly, x: usize) -> Option<Poly> {
    let mut ua = a.to_univariate(x);
    let mut ub = b.to_univariate(x);
    if ua.len() < ub.len() {
        std::mem::swap(&mut ua, &mut ub);
    }
    let ca = gcd_many(ua.clone())?;
    let cb = gcd_many(ub.clone())?;
    div_coeffs(&mut ua, &ca)?;
    div_coeffs(&mut ub, &cb)?;
    let c = gcd_prim(&ca, &cb)?;
    let mut g = Poly::one();
    let mut h = Poly::one();
    let mut last = loop {
        let delta = u32::try_from(ua.len() - ub.len()).unwrap_or(u32::MAX);
        let r = prem(&ua, &ub);
        if r.is_empty() {
            break ub;
        }
        if r.len() == 1 {
            break vec![Poly::one()];
        }
        let divisor = g.mul(&h.pow(delta));
        ua = ub;
        ub = r;
        div_coeffs(&mut ub, &divisor)?;
        g = ua.last()?.clone();
        h = match delta {
            0 => h,
            1 => g.clone(),
            _ => g.pow(delta).div_exact(&h.pow(delta - 1))?,
        };
    };
    let cl = gcd_many(last.clone())?;
    div_coeffs(&mut last, &cl)?;
    Some(Poly::from_univariate(&last, x).mul(&c).primitive_pos())
}

/// Pseudo-remainder `lc(b)^(deg a - deg b + 1) * a mod b` of univariate polynomials (index =
/// degree, no leading zeros, `deg a >= deg b`); the result has no leading zeros.
fn prem(a: &[Poly], b: &[Poly]) -> Vec<Poly> {
    let Some(lb) = b.last() else {
        return a.to_vec();
    };
    let n = b.len() - 1;
    let mut r: Vec<Poly> = a.to_vec();
    let mut e = (a.len() + 1).saturating_sub(b.len());
    while r.len() > n {
        let dr = r.len() - 1;
        let Some(lr) = r.pop() else { break };
        let shift = dr - n;
        if !lb.is_one() {
            for t in r.iter_mut() {
                if !t.is_zero() {
                    *t = t.mul(lb);
                }
            }
        }
        for (j, bj) in b[..n].iter().enumerate() {
            if !bj.is_zero() {
                r[j + shift] = r[j + shift].sub(&lr.mul(bj));
            }
        }
        while r.last().is_some_and(Poly::is_zero) {
            r.pop();
        }
        e = e.saturating_sub(1);
    }
    if e > 0 && !lb.is_one() && !r.is_empty() {
        let f = lb.pow(u32::try_from(e).unwrap_or(u32::MAX));
        for t in r.iter_mut() {
            if !t.is_zero() {
                *t = t.mul(&f);
            }
        }
    }
    r
}

// ---------------------------------------------------------------------------------------------
// Arithmetic modulo a prime p < 2^31 (products fit in u64).

/// The prime field F_p, p < 2^31.
#[derive(Clone, Copy, Debug)]
struct Zp(u64);

impl Zp {
    fn add(self, a: u64, b: u64) -> u64 {
        let s = a + b;
        if s >= self.0 {
            s - self.0
        } else {
            s
        }
    }
    fn sub(self, a: u64, b: u64) -> u64 {
        if a >= b {
            a - b
        } else {
            a + self.0 - b
        }
    }
    fn mul(self, a: u64, b: u64) -> u64 {
        a * b % self.0
    }
    fn pow(self, mut b: u64, mut e: u64) -> u64 {
        let mut r = 1 % self.0;
        while e > 0 {
            if e & 1 == 1 {
                r = self.mul(r, b);
            }
            b = self.mul(b, b);
            e >>= 1;
        }
        r
    }
    /// Inverse of a nonzero element (Fermat).
    fn inv(self, a: u64) -> u64 {
        self.pow(a, self.0 - 2)
    }
    /// An integer reduced into [0, p).
    fn int(self, n: &BigInt) -> u64 {
        let r = n % self.0;
        match r.to_i64() {
            Some(v) if v < 0 => (v + self.0 as i64) as u64,
            Some(v) => v as u64,
            None => 0,
        }
    }
    /// A rational reduced modulo p, `None` if p divides its denominator.
    fn rat(self, c: &BigRational) -> Option<u64> {
        let d = self.int(c.denom());
        if d == 0 {
            None
        } else {
            Some(self.mul(self.int(c.numer()), self.inv(d)))
        }
    }
}

/// Deterministic Miller–Rabin for n < 2^32 (bases 2, 7, 61).
fn is_prime_u32(n: u64) -> bool {
    if n < 2 {
        return false;
    }
    for sp in [2u64, 3, 5, 7, 11, 13, 61] {
        if Integer::is_multiple_of(&n, &sp) {
            return n == sp;
        }
    }
    let f = Zp(n);
    // n - 1 = d * 2^s with d odd
    let s = (n - 1).trailing_zeros();
    let d = (n - 1) >> s;
    'bases: for a in [2u64, 7, 61] {
        let mut x = f.pow(a, d);
        if x == 1 || x == n - 1 {
            continue;
        }
        for _ in 1..s {
            x = f.mul(x, x);
            if x == n - 1 {
                continue 'bases;
            }
        }
        return false;
    }
    true
}

/// The primes below 2^31, descending.
fn primes() -> impl Iterator<Item = u64> {
    (1u64 << 20..1u64 << 31).rev().filter(|&n| is_prime_u32(n))
}

/// Dense univariate polynomials over F_p: coefficient of x^i at index i, no trailing zeros.
fn u_trim(v: &mut Vec<u64>) {
    while v.last() == Some(&0) {
        v.pop();
    }
}

fn u_eval(f: Zp, u: &[u64], x: u64) -> u64 {
    u.iter().rev().fold(0, |acc, &c| f.add(f.mul(acc, x), c))
}

fn u_mul(f: Zp, a: &[u64], b: &[u64]) -> Vec<u64> {
    if a.is_empty() || b.is_empty() {
        return Vec::new();
    }
    let mut out = vec![0; a.len() + b.len() - 1];
    for (i, &x) in a.iter().enumerate() {
        if x != 0 {
            for (j, &y) in b.iter().enumerate() {
                out[i + j] = f.add(out[i + j], f.mul(x, y));
            }
        }
    }
    out
}

/// Quotient and remainder; `b` must be nonzero (trimmed).
fn u_divmod(f: Zp, a: &[u64], b: &[u64]) -> (Vec<u64>, Vec<u64>) {
    let mut r = a.to_vec();
    u_trim(&mut r);
    let Some(&lb) = b.last() else {
        return (Vec::new(), r);
    };
    let n = b.len();
    if r.len() < n {
        return (Vec::new(), r);
    }
    let inv = f.inv(lb);
    let mut q = vec![0; r.len() - n + 1];
    while r.len() >= n {
        let Some(&lr) = r.last() else { break };
        let t = f.mul(lr, inv);
        let shift = r.len() - n;
        q[shift] = t;
        for (j, &bj) in b.iter().enumerate() {
            r[shift + j] = f.sub(r[shift + j], f.mul(t, bj));
        }
        r.pop();
        u_trim(&mut r);
    }
    (q, r)
}

/// Monic gcd (empty for gcd(0, 0)).
fn u_gcd(f: Zp, mut a: Vec<u64>, mut b: Vec<u64>) -> Vec<u64> {
    u_trim(&mut a);
    u_trim(&mut b);
    while let Some(&lb) = b.last() {
        // a <- a mod b, in place
        let inv = f.inv(lb);
        let n = b.len();
        while a.len() >= n {
            let Some(&la) = a.last() else { break };
            let t = f.mul(la, inv);
            let shift = a.len() - n;
            for (j, &bj) in b[..n - 1].iter().enumerate() {
                a[shift + j] = f.sub(a[shift + j], f.mul(t, bj));
            }
            a.pop();
            u_trim(&mut a);
        }
        std::mem::swap(&mut a, &mut b);
    }
    match a.last() {
        Some(&l) => {
            let inv = f.inv(l);
            a.iter().map(|&c| f.mul(c, inv)).collect()
        }
        None => a,
    }
}

/// A sparse polynomial over F_p in `k` variables: terms sorted by exponent vector, lexicographic
/// descending (variable 0 most significant), nonzero coefficients; exponents stored flat.
#[derive(Clone, Debug, PartialEq)]
struct MP {
    k: usize,
    e: Vec<u32>,
    c: Vec<u64>,
}

impl MP {
    fn new(k: usize) -> Self {
        MP {
            k,
            e: Vec::new(),
            c: Vec::new(),
        }
    }
    fn len(&self) -> usize {
        self.c.len()
    }
    fn is_zero(&self) -> bool {
        self.c.is_empty()
    }
    fn exps(&self, i: usize) -> &[u32] {
        &self.e[i * self.k..(i + 1) * self.k]
    }
    fn prefix(&self, i: usize) -> &[u32] {
        &self.e[i * self.k..(i + 1) * self.k - 1]
    }
    fn last_exp(&self, i: usize) -> usize {
        self.e[(i + 1) * self.k - 1] as usize
    }
    fn push(&mut self, e: &[u32], c: u64) {
        self.e.extend_from_slice(e);
        self.c.push(c);
    }
    /// Leading exponent vector (empty slice for zero).
    fn lm(&self) -> &[u32] {
        if self.is_zero() {
            &[]
        } else {
            self.exps(0)
        }
    }
    /// Whether the polynomial is a constant (or zero).
    fn is_const(&self) -> bool {
        self.is_zero() || (self.len() == 1 && self.exps(0).iter().all(|&x| x == 0))
    }
    /// Ranges of terms sharing all exponents but the last (k ≥ 1).
    fn groups(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        let n = self.len();
        let mut s = 0;
        std::iter::from_fn(move || {
            if s >= n {
                return None;
            }
            let mut t = s + 1;
            while t < n && self.prefix(t) == self.prefix(s) {
                t += 1;
            }
            let r = (s, t);
            s = t;
            Some(r)
        })
    }
    /// The coefficient (in F_p\[last variable\]) of one group.
    fn uni(&self, (s, t): (usize, usize)) -> Vec<u64> {
        let mut v = vec![0; self.last_exp(s) + 1];
        for i in s..t {
            v[self.last_exp(i)] = self.c[i];
        }
        v
    }
    /// Appends the terms `prefix * x_last^i * u[i]`.
    fn push_group(&mut self, prefix: &[u32], u: &[u64]) {
        for (i, &c) in u.iter().enumerate().rev() {
            if c != 0 {
                self.e.extend_from_slice(prefix);
                self.e.push(u32::try_from(i).unwrap_or(u32::MAX));
                self.c.push(c);
            }
        }
    }
    /// Applies `g` to the coefficient of every group.
    fn map_groups(&self, mut g: impl FnMut(Vec<u64>) -> Option<Vec<u64>>) -> Option<MP> {
        let mut out = MP::new(self.k);
        for r in self.groups() {
            let u = g(self.uni(r))?;
            out.push_group(self.prefix(r.0), &u);
        }
        Some(out)
    }
    /// Content as a polynomial in the other variables with coefficients in F_p\[last variable\].
    fn content_last(&self, f: Zp) -> Vec<u64> {
        // A group consisting of one term with last exponent 0 is a nonzero constant.
        if self
            .groups()
            .any(|(s, t)| t == s + 1 && self.last_exp(s) == 0)
        {
            return vec![1];
        }
        let mut g: Vec<u64> = Vec::new();
        for r in self.groups() {
            g = u_gcd(f, g, self.uni(r));
            if g.len() == 1 {
                break;
            }
        }
        g
    }
    fn div_content(&self, f: Zp, c: &[u64]) -> Option<MP> {
        if c.len() == 1 && c[0] == 1 {
            return Some(self.clone());
        }
        self.map_groups(|u| {
            let (q, r) = u_divmod(f, &u, c);
            r.is_empty().then_some(q)
        })
    }
    fn mul_content(&self, f: Zp, c: &[u64]) -> MP {
        let mut out = MP::new(self.k);
        for r in self.groups() {
            out.push_group(self.prefix(r.0), &u_mul(f, &self.uni(r), c));
        }
        out
    }
    /// Leading coefficient in F_p\[last variable\].
    fn lc_last(&self) -> Vec<u64> {
        match self.groups().next() {
            Some(r) => self.uni(r),
            None => Vec::new(),
        }
    }
    fn deg_last(&self) -> usize {
        (0..self.len()).map(|i| self.last_exp(i)).max().unwrap_or(0)
    }
    /// Substitutes `x` for the last variable.
    fn eval_last(&self, f: Zp, x: u64) -> MP {
        let mut pw = vec![1 % f.0];
        for _ in 0..self.deg_last() {
            let l = pw[pw.len() - 1];
            pw.push(f.mul(l, x));
        }
        let mut out = MP::new(self.k - 1);
        for (s, t) in self.groups() {
            let v = (s..t).fold(0, |acc, i| {
                f.add(acc, f.mul(self.c[i], pw[self.last_exp(i)]))
            });
            if v != 0 {
                out.push(self.prefix(s), v);
            }
        }
        out
    }
    fn scale(&self, f: Zp, s: u64) -> MP {
        MP {
            k: self.k,
            e: self.e.clone(),
            c: self.c.iter().map(|&c| f.mul(c, s)).collect(),
        }
    }
    fn monic(&self, f: Zp) -> MP {
        match self.c.first() {
            Some(&l) => self.scale(f, f.inv(l)),
            None => self.clone(),
        }
    }
    /// Maximum exponent of each variable.
    fn degrees(&self) -> Vec<u32> {
        let mut d = vec![0; self.k];
        for i in 0..self.len() {
            for (j, &x) in self.exps(i).iter().enumerate() {
                d[j] = d[j].max(x);
            }
        }
        d
    }
    /// Whether `d` divides `self` exactly.
    fn divisible_by(&self, f: Zp, d: &MP) -> bool {
        if d.is_zero() {
            return false;
        }
        if self.is_zero() {
            return true;
        }
        let k = self.k;
        let (da, dd) = (self.degrees(), d.degrees());
        if da.iter().zip(&dd).any(|(a, b)| a < b) {
            return false;
        }
        let bound: Vec<u32> = da.iter().zip(&dd).map(|(a, b)| a - b).collect();
        // Exponent vectors packed into u64 keys, variable 0 most significant: every product
        // q_i * d_j stays within the degree box of `self`, so fields never overflow and integer
        // order is the lexicographic order.
        let bits: Vec<u32> = da.iter().map(|&x| u32::BITS - x.leading_zeros()).collect();
        if bits.iter().sum::<u32>() > 64 {
            return self.divisible_by_unpacked(f, d, &bound);
        }
        let pack = |e: &[u32]| -> u64 {
            e.iter()
                .zip(&bits)
                .fold(0u64, |acc, (&x, &b)| (acc << b) | u64::from(x))
        };
        let fields = |key: u64| -> Vec<u32> {
            let mut out = vec![0u32; k];
            let mut key = key;
            for j in (0..k).rev() {
                out[j] = (key & ((1u64 << bits[j]) - 1)) as u32;
                key = key.checked_shr(bits[j]).unwrap_or(0);
            }
            out
        };
        let ak: Vec<u64> = (0..self.len()).map(|i| pack(self.exps(i))).collect();
        let dk: Vec<u64> = (0..d.len()).map(|i| pack(d.exps(i))).collect();
        let lm = d.exps(0);
        let lc_inv = f.inv(d.c[0]);
        let mut q: Vec<(u64, u64)> = Vec::new();
        let mut heap: BinaryHeap<(u64, usize, usize)> = BinaryHeap::new();
        let mut next = 0;
        loop {
            let key = match (ak.get(next), heap.peek()) {
                (None, None) => return true,
                (Some(&x), None) => x,
                (None, Some(&(y, _, _))) => y,
                (Some(&x), Some(&(y, _, _))) => x.max(y),
            };
            let mut coef = 0;
            if ak.get(next) == Some(&key) {
                coef = self.c[next];
                next += 1;
            }
            while let Some(&(y, i, j)) = heap.peek() {
                if y != key {
                    break;
                }
                heap.pop();
                coef = f.sub(coef, f.mul(q[i].1, d.c[j]));
                if j + 1 < d.len() {
                    heap.push((q[i].0 + dk[j + 1], i, j + 1));
                }
            }
            if coef == 0 {
                continue;
            }
            let e = fields(key);
            for j in 0..k {
                if e[j] < lm[j] || e[j] - lm[j] > bound[j] {
                    return false;
                }
            }
            let t = key - dk[0];
            if d.len() > 1 {
                heap.push((t + dk[1], q.len(), 1));
            }
            q.push((t, f.mul(coef, lc_inv)));
        }
    }

    /// [`MP::divisible_by`] for exponent vectors too wide to pack.
    fn divisible_by_unpacked(&self, f: Zp, d: &MP, bound: &[u32]) -> bool {
        let k = self.k;
        let lc_inv = f.inv(d.c[0]);
        let mut r = self.clone();
        let mut t = vec![0u32; k];
        let mut buf = vec![0u32; k];
        while !r.is_zero() {
            for j in 0..k {
                let (x, y) = (r.e[j], d.e[j]);
                if x < y || x - y > bound[j] {
                    return false;
                }
                t[j] = x - y;
            }
            let tc = f.mul(r.c[0], lc_inv);
            // r <- r - tc * x^t * d, whose leading terms cancel.
            let mut out = MP::new(k);
            let (mut i, mut j) = (1, 1);
            while i < r.len() || j < d.len() {
                if j < d.len() {
                    for (x, b) in buf.iter_mut().enumerate() {
                        *b = d.e[j * k + x] + t[x];
                    }
                }
                let ord = if j >= d.len() {
                    Ordering::Greater
                } else if i >= r.len() {
                    Ordering::Less
                } else {
                    r.exps(i).cmp(&buf[..])
                };
                match ord {
                    Ordering::Greater => {
                        out.push(r.exps(i), r.c[i]);
                        i += 1;
                    }
                    Ordering::Less => {
                        out.push(&buf, f.sub(0, f.mul(tc, d.c[j])));
                        j += 1;
                    }
                    Ordering::Equal => {
                        let v = f.sub(r.c[i], f.mul(tc, d.c[j]));
                        if v != 0 {
                            out.push(&buf, v);
                        }
                        i += 1;
                        j += 1;
                    }
                }
            }
            r = out;
        }
        true
    }
}

/// Newton interpolation step for polynomials in the prefix variables with coefficients in
/// F_p\[x\]: `h` (sorted descending by prefix) is replaced by the polynomial that agrees with it at
/// the roots of `q` and takes the value `s * img` at `x = alpha` (q(alpha) ≠ 0). Returns whether
/// anything changed.
fn newton_update(
    f: Zp,
    h: &mut Vec<(Vec<u32>, Vec<u64>)>,
    q: &[u64],
    alpha: u64,
    img: &MP,
    s: u64,
) -> bool {
    let qinv = f.inv(u_eval(f, q, alpha));
    let mut changed = false;
    let mut fix = |u: &mut Vec<u64>, v: u64| {
        let d = f.mul(f.sub(v, u_eval(f, u, alpha)), qinv);
        if d != 0 {
            changed = true;
            if u.len() < q.len() {
                u.resize(q.len(), 0);
            }
            for (x, &qi) in u.iter_mut().zip(q) {
                *x = f.add(*x, f.mul(d, qi));
            }
            u_trim(u);
        }
    };
    let old = std::mem::take(h);
    let mut it = old.into_iter().peekable();
    let mut j = 0;
    loop {
        let ord = match (it.peek(), j < img.len()) {
            (Some((p, _)), true) => p.as_slice().cmp(img.exps(j)),
            (Some(_), false) => Ordering::Greater,
            (None, true) => Ordering::Less,
            (None, false) => break,
        };
        match ord {
            Ordering::Greater => {
                if let Some((p, mut u)) = it.next() {
                    fix(&mut u, 0);
                    if !u.is_empty() {
                        h.push((p, u));
                    }
                }
            }
            Ordering::Less => {
                let mut u = Vec::new();
                fix(&mut u, f.mul(s, img.c[j]));
                h.push((img.exps(j).to_vec(), u));
                j += 1;
            }
            Ordering::Equal => {
                if let Some((p, mut u)) = it.next() {
                    fix(&mut u, f.mul(s, img.c[j]));
                    if !u.is_empty() {
                        h.push((p, u));
                    }
                }
                j += 1;
            }
        }
    }
    changed
}

/// Multiplier for deriving evaluation-point offsets.
fn mix(a: u64, b: u64) -> u64 {
    let mut z = a.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ b.wrapping_add(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Monic gcd over F_p by Brown's dense evaluation/interpolation scheme, recursive in the
/// variables (the last one is evaluated). Every result is verified by trial division, so it is
/// the true gcd; `None` only when the evaluation budget runs out.
fn pgcd(f: Zp, a: &MP, b: &MP, salt: u64, budget: &mut u64) -> Option<MP> {
    if a.is_zero() {
        return Some(b.monic(f));
    }
    if b.is_zero() {
        return Some(a.monic(f));
    }
    let k = a.k;
    if a.is_const() || b.is_const() {
        let mut one = MP::new(k);
        one.push(&vec![0; k], 1);
        return Some(one);
    }
    if k == 1 {
        let g = u_gcd(f, a.uni((0, a.len())), b.uni((0, b.len())));
        let mut out = MP::new(1);
        out.push_group(&[], &g);
        return Some(out);
    }
    let ca = a.content_last(f);
    let cb = b.content_last(f);
    let a1 = a.div_content(f, &ca)?;
    let b1 = b.div_content(f, &cb)?;
    let c = u_gcd(f, ca, cb);
    let content_only = |c: &[u64]| {
        let mut out = MP::new(k);
        out.push_group(&vec![0; k - 1], c);
        out
    };
    let prefix_free = |p: &MP| p.prefix(0).iter().all(|&x| x == 0);
    if prefix_free(&a1) || prefix_free(&b1) {
        return Some(content_only(&c));
    }
    let la = a1.lc_last();
    let lb = b1.lc_last();
    let gamma = u_gcd(f, la.clone(), lb.clone());
    let max_deg = a1.deg_last().min(b1.deg_last()) + gamma.len() - 1;
    let mut lm: Option<Vec<u32>> = None;
    let mut h: Vec<(Vec<u32>, Vec<u64>)> = Vec::new();
    let mut q: Vec<u64> = vec![1];
    let mut npts = 0usize;
    let mut alpha = mix(salt, k as u64) % f.0;
    loop {
        *budget = budget.checked_sub(1)?;
        alpha = (alpha + 1) % f.0;
        let ga_at = u_eval(f, &gamma, alpha);
        if ga_at == 0 || u_eval(f, &la, alpha) == 0 || u_eval(f, &lb, alpha) == 0 {
            continue;
        }
        let img = pgcd(
            f,
            &a1.eval_last(f, alpha),
            &b1.eval_last(f, alpha),
            mix(salt, alpha),
            budget,
        )?;
        if img.is_const() {
            return Some(content_only(&c));
        }
        match lm.as_deref().map(|l| img.lm().cmp(l)) {
            Some(Ordering::Greater) => continue,
            Some(Ordering::Equal) => {}
            None | Some(Ordering::Less) => {
                lm = Some(img.lm().to_vec());
                h.clear();
                q = vec![1];
                npts = 0;
            }
        }
        let changed = newton_update(f, &mut h, &q, alpha, &img, ga_at);
        q = u_mul(f, &q, &[f.sub(0, alpha), 1]);
        npts += 1;
        if !changed || npts > max_deg {
            let mut cand = MP::new(k);
            for (p, u) in &h {
                cand.push_group(p, u);
            }
            let cc = cand.content_last(f);
            let cand = cand.div_content(f, &cc)?;
            if a1.divisible_by(f, &cand) && b1.divisible_by(f, &cand) {
                return Some(cand.mul_content(f, &c).monic(f));
            }
        }
    }
}

/// Integer polynomial in local variables: exponent vectors (descending) and coefficients.
type IntLocal = Vec<(Vec<u32>, BigInt)>;

/// `p` (integer coefficients) with variable `order[i]` as local variable `i`, sorted descending.
fn to_local(p: &Poly, order: &[usize]) -> Option<IntLocal> {
    let mut out: IntLocal = Vec::with_capacity(p.len());
    for (m, c) in &p.terms {
        if !c.is_integer() {
            return None;
        }
        let mut e = vec![0u32; order.len()];
        for &(v, x) in &m.0 {
            let i = order.iter().position(|&o| o == v)?;
            e[i] = x;
        }
        out.push((e, c.numer().clone()));
    }
    out.sort_unstable_by(|a, b| b.0.cmp(&a.0));
    Some(out)
}

fn reduce_local(f: Zp, p: &IntLocal) -> MP {
    let k = p.first().map_or(0, |t| t.0.len());
    let mut out = MP::new(k);
    for (e, c) in p {
        let v = f.int(c);
        if v != 0 {
            out.push(e, v);
        }
    }
    out
}

/// Evaluation budget of one modular gcd (a guard; practical inputs use far fewer).
const BUDGET: u64 = 1 << 22;

/// Brown's modular gcd of integer-primitive `a`, `b` with positive leading coefficients, in the
/// variables `order` (local order; the last is evaluated first): images modulo primes are
/// combined by Chinese remaindering, scaled by the gcd of the leading coefficients, until the
/// primitive part of the reconstruction divides both. `None` if the budget runs out.
fn modular_gcd(a: &Poly, b: &Poly, order: &[usize]) -> Option<Poly> {
    let ia = to_local(a, order)?;
    let ib = to_local(b, order)?;
    let gamma = ia.first()?.1.gcd(&ib.first()?.1);
    let mut budget = BUDGET;
    // Accumulated residues modulo `m`, with the leading exponent vector of the images.
    let mut acc: Vec<(Vec<u32>, BigInt)> = Vec::new();
    let mut acc_lm: Option<Vec<u32>> = None;
    let mut m = BigInt::one();
    let mut last_failed: Option<Poly> = None;
    for p in primes().take(200) {
        let f = Zp(p);
        if f.int(&ia[0].1) == 0 || f.int(&ib[0].1) == 0 {
            continue;
        }
        let g = pgcd(
            f,
            &reduce_local(f, &ia),
            &reduce_local(f, &ib),
            p,
            &mut budget,
        )?;
        if g.is_const() {
            return Some(Poly::one());
        }
        let g = g.scale(f, f.int(&gamma));
        match acc_lm.as_deref().map(|l| g.lm().cmp(l)) {
            Some(Ordering::Greater) => continue,
            Some(Ordering::Equal) => {
                // CRT: x = r + m * ((v - r) * m^-1 mod p).
                let minv = f.inv(f.int(&m));
                let old = std::mem::take(&mut acc);
                let mut it = old.into_iter().peekable();
                let mut j = 0;
                let mut combine = |e: Vec<u32>, r: BigInt, v: u64| {
                    let t = f.mul(f.sub(v, f.int(&r)), minv);
                    let x = r + &m * BigInt::from(t);
                    if !x.is_zero() {
                        acc.push((e, x));
                    }
                };
                loop {
                    let ord = match (it.peek(), j < g.len()) {
                        (Some((e, _)), true) => e.as_slice().cmp(g.exps(j)),
                        (Some(_), false) => Ordering::Greater,
                        (None, true) => Ordering::Less,
                        (None, false) => break,
                    };
                    match ord {
                        Ordering::Greater => {
                            if let Some((e, r)) = it.next() {
                                combine(e, r, 0);
                            }
                        }
                        Ordering::Less => {
                            combine(g.exps(j).to_vec(), BigInt::zero(), g.c[j]);
                            j += 1;
                        }
                        Ordering::Equal => {
                            if let Some((e, r)) = it.next() {
                                combine(e, r, g.c[j]);
                            }
                            j += 1;
                        }
                    }
                }
                m *= BigInt::from(p);
            }
            None | Some(Ordering::Less) => {
                acc_lm = Some(g.lm().to_vec());
                acc = (0..g.len())
                    .map(|i| (g.exps(i).to_vec(), BigInt::from(g.c[i])))
                    .collect();
                m = BigInt::from(p);
            }
        }
        // Symmetric reconstruction and trial division over Q.
        let half = &m >> 1u32;
        let terms = acc.iter().map(|(e, r)| {
            let v = if r > &half { r - &m } else { r.clone() };
            let mono = Monomial::from_pairs(order.iter().copied().zip(e.iter().copied()));
            (mono, BigRational::from_integer(v))
        });
        let cand = Poly::from_terms(terms).primitive_pos();
        if last_failed.as_ref() == Some(&cand) {
            continue;
        }
        if a.div_exact(&cand).is_some() && b.div_exact(&cand).is_some() {
            return Some(cand);
        }
        last_failed = Some(cand);
    }
    None
}

/// The prime used by the coprimality probe.
const PROBE_PRIME: u64 = (1 << 31) - 1;

/// Fixed pseudo-random nonzero residue for variable `v`.
fn point(v: usize) -> u64 {
    mix(v as u64, 0x5EED) % (PROBE_PRIME - 2) + 2
}

/// Images of polynomials in F_p\[x\], for each variable x, with the other variables replaced by
/// fixed pseudo-random [`point`]s: the value of every term at the full point is computed once,
/// and the image in x divides x's own factor back out.
struct Probe {
    f: Zp,
    /// point value and its inverse for each variable (dense by index; zero where unused)
    pts: Vec<(u64, u64)>,
}

impl Probe {
    fn new(vars: &BTreeSet<usize>) -> Self {
        let f = Zp(PROBE_PRIME);
        let mut pts = vec![(0, 0); vars.last().map_or(0, |&v| v + 1)];
        for &v in vars {
            let x = point(v);
            pts[v] = (x, f.inv(x));
        }
        Probe { f, pts }
    }

    /// Value of every term of `a` at the full point, `None` if a denominator vanishes mod p.
    fn term_values(&self, a: &Poly) -> Option<Vec<u64>> {
        let f = self.f;
        a.terms
            .iter()
            .map(|(m, c)| {
                let mut t = if c.is_integer() {
                    f.int(c.numer())
                } else {
                    f.rat(c)?
                };
                for &(v, e) in &m.0 {
                    t = f.mul(t, f.pow(self.pts[v].0, u64::from(e)));
                }
                Some(t)
            })
            .collect()
    }

    /// Image of `a` in F_p\[x\] from its term values.
    fn image(&self, a: &Poly, values: &[u64], x: usize) -> Vec<u64> {
        let f = self.f;
        let deg = a.degree_in(x) as usize;
        let inv = self.pts[x].1;
        let mut inv_pows = vec![1u64; deg + 1];
        for i in 1..=deg {
            inv_pows[i] = f.mul(inv_pows[i - 1], inv);
        }
        let mut v = vec![0u64; deg + 1];
        for ((m, _), &t) in a.terms.iter().zip(values) {
            let e = m.exponent(x) as usize;
            v[e] = f.add(v[e], f.mul(t, inv_pows[e]));
        }
        v
    }

    /// An upper bound for deg_x gcd(a, b): the degree of the gcd of the images in F_p\[x\] when
    /// both keep their degree in `x` (the image of the gcd divides both images and keeps its
    /// degree); `None` if an image loses degree.
    fn gcd_degree_bound(&self, a: (&Poly, &[u64]), b: (&Poly, &[u64]), x: usize) -> Option<usize> {
        let ia = self.image(a.0, a.1, x);
        let ib = self.image(b.0, b.1, x);
        if ia.last() == Some(&0) || ib.last() == Some(&0) {
            return None;
        }
        u_gcd(self.f, ia, ib).len().checked_sub(1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn q(n: i64) -> BigRational {
        BigRational::from_integer(BigInt::from(n))
    }

    fn qq(n: i64, d: i64) -> BigRational {
        BigRational::new(BigInt::from(n), BigInt::from(d))
    }

    fn x(i: usize) -> Poly {
        Poly::var(i)
    }

    fn c(n: i64) -> Poly {
        Poly::constant(q(n))
    }

    fn names(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    /// Small deterministic generator (64-bit LCG, high bits).
    struct Lcg(u64);

    impl Lcg {
        fn next(&mut self) -> u64 {
            self.0 = self
                .0
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            self.0 >> 33
        }
        fn below(&mut self, n: u64) -> u64 {
            self.next() % n
        }
        fn coef(&mut self, r: i64) -> i64 {
            let v = self.below(2 * r as u64 + 1) as i64 - r;
            if v == 0 {
                1
            } else {
                v
            }
        }
        fn f64_in(&mut self, lo: f64, hi: f64) -> f64 {
            lo + (hi - lo) * (self.next() as f64 / (1u64 << 31) as f64)
        }
    }

    /// Random polynomial: `nterms` terms in variables `0..nvars`, each exponent ≤ `maxdeg`
    /// and total degree ≤ `maxdeg`, coefficients in [-r, r] \ {0}.
    fn rand_poly(rng: &mut Lcg, nvars: usize, maxdeg: u32, nterms: usize, r: i64) -> Poly {
        let mut terms = Vec::new();
        for _ in 0..nterms {
            let mut left = maxdeg;
            let mut pairs = Vec::new();
            for v in 0..nvars {
                let e = rng.below(u64::from(left) + 1) as u32;
                let e = if rng.below(2) == 0 { e } else { 0 };
                left -= e;
                pairs.push((v, e));
            }
            terms.push((Monomial::from_pairs(pairs), q(rng.coef(r))));
        }
        Poly::from_terms(terms)
    }

    fn rand_nonconst(rng: &mut Lcg, nvars: usize, maxdeg: u32, nterms: usize, r: i64) -> Poly {
        loop {
            let p = rand_poly(rng, nvars, maxdeg, nterms, r);
            if p.as_constant().is_none() {
                return p;
            }
        }
    }

    #[test]
    fn monomial_order_and_ops() {
        let m = |v: &[(usize, u32)]| Monomial::from_pairs(v.iter().copied());
        // x0^2 < x0*x1 < x0 < x1^5 < 1
        let seq = [
            m(&[(0, 2)]),
            m(&[(0, 1), (1, 1)]),
            m(&[(0, 1)]),
            m(&[(1, 5)]),
            Monomial::one(),
        ];
        for w in seq.windows(2) {
            assert!(w[0] < w[1], "{:?} < {:?}", w[0], w[1]);
        }
        assert_eq!(m(&[(2, 1), (0, 3), (2, 2), (1, 0)]), m(&[(0, 3), (2, 3)]));
        let a = m(&[(0, 2), (3, 1)]);
        let b = m(&[(0, 1), (1, 4)]);
        assert_eq!(a.mul(&b), m(&[(0, 3), (1, 4), (3, 1)]));
        assert_eq!(a.mul(&b).div(&b), Some(a.clone()));
        assert_eq!(a.div(&b), None);
        assert_eq!(b.div(&m(&[(1, 5)])), None);
        assert_eq!(a.gcd(&b), m(&[(0, 1)]));
        assert_eq!(a.exponent(3), 1);
        assert_eq!(a.exponent(1), 0);
        assert_eq!(a.degree(), 3);
        assert_eq!(Monomial::one().degree(), 0);
    }

    #[test]
    fn construction_and_accessors() {
        let p = Poly::from_terms(vec![
            (Monomial::var(1), q(2)),
            (Monomial::var(0), q(1)),
            (Monomial::var(1), q(-2)),
            (Monomial::one(), q(0)),
            (Monomial::one(), q(5)),
        ]);
        assert_eq!(p, x(0).add(&c(5)));
        assert_eq!(p.len(), 2);
        assert!(!p.is_empty());
        assert_eq!(p.leading(), Some((&Monomial::var(0), &q(1))));
        assert_eq!(c(5).as_constant(), Some(q(5)));
        assert_eq!(Poly::zero().as_constant(), Some(q(0)));
        assert_eq!(p.as_constant(), None);
        assert_eq!(
            x(2).mul(&x(0)).scale(&q(3)).as_monomial(),
            Some((q(3), Monomial::from_pairs([(0, 1), (2, 1)])))
        );
        assert_eq!(p.as_monomial(), None);
        assert!(Poly::one().is_one() && !c(2).is_one() && Poly::zero().is_zero());
        assert!(Poly::zero().is_empty());
        assert_eq!(
            x(3).mul(&x(1)).add(&x(1)).vars(),
            [1, 3].into_iter().collect()
        );
        assert_eq!(x(1).pow(3).add(&x(1).mul(&x(2))).degree_in(1), 3);
        assert_eq!(Poly::zero().degree_in(0), 0);
        assert_eq!(
            x(0).pow(2)
                .mul(&x(1))
                .add(&x(0).mul(&x(1).pow(2)))
                .monomial_content(),
            Monomial::from_pairs([(0, 1), (1, 1)])
        );
        assert_eq!(Poly::zero().monomial_content(), Monomial::one());
        // content of 4/3 x + 2/9 y is 2/9: 6x + y
        let p = x(0).scale(&qq(4, 3)).add(&x(1).scale(&qq(2, 9)));
        assert_eq!(p.content(), qq(2, 9));
        assert_eq!(p.neg().content(), qq(2, 9));
        assert_eq!(Poly::zero().content(), q(1));
        assert_eq!(Poly::constant(qq(-3, 7)).content(), qq(3, 7));
    }

    #[test]
    fn arithmetic_identities_random() {
        let mut rng = Lcg(12345);
        for _ in 0..200 {
            let a = rand_poly(&mut rng, 4, 3, 5, 5);
            let b = rand_poly(&mut rng, 4, 3, 5, 5);
            let d = rand_poly(&mut rng, 4, 3, 4, 5);
            assert_eq!(a.add(&b).mul(&d), a.mul(&d).add(&b.mul(&d)));
            assert_eq!(a.mul(&b), b.mul(&a));
            assert_eq!(a.add(&b).sub(&b), a);
            assert_eq!(a.sub(&a), Poly::zero());
            assert_eq!(a.add(&a.neg()), Poly::zero());
            assert_eq!(a.mul(&b).mul(&d), a.mul(&b.mul(&d)));
            assert_eq!(a.scale(&qq(3, 2)), a.mul(&Poly::constant(qq(3, 2))));
            let m = Monomial::from_pairs([(1, 2), (3, 1)]);
            assert_eq!(a.mul_monomial(&m), a.mul(&Poly::monomial(q(1), m)));
            if !b.is_zero() {
                assert_eq!(a.mul(&b).div_exact(&b), Some(a.clone()));
                // a*b + 1 is not divisible by b unless b is a constant
                if b.as_constant().is_none() {
                    assert_eq!(a.mul(&b).add(&c(1)).div_exact(&b), None);
                }
            }
            assert_eq!(a.pow(3), a.mul(&a).mul(&a));
            assert_eq!(a.pow(0), Poly::one());
            assert_eq!(a.pow(1), a);
            assert_eq!(
                a.add(&b).pow(2),
                a.pow(2).add(&a.mul(&b).scale(&q(2))).add(&b.pow(2))
            );
        }
    }

    #[test]
    fn division_failures() {
        assert_eq!(x(0).div_exact(&Poly::zero()), None);
        assert_eq!(Poly::zero().div_exact(&Poly::zero()), None);
        assert_eq!(Poly::zero().div_exact(&x(1)), Some(Poly::zero()));
        assert_eq!(x(0).div_exact(&x(1)), None);
        assert_eq!(x(0).div_exact(&x(0).pow(2)), None);
        assert_eq!(
            x(0).pow(2).sub(&c(1)).div_exact(&x(0).add(&c(1))),
            Some(x(0).sub(&c(1)))
        );
        assert_eq!(x(0).pow(2).add(&c(1)).div_exact(&x(0).add(&c(1))), None);
        assert_eq!(
            x(0).scale(&q(4)).div_exact(&c(8)),
            Some(x(0).scale(&qq(1, 2)))
        );
        // x0 - x1^10 is not divisible by x0 + x1: must fail quickly via the degree box
        let big = x(0).sub(&x(1).pow(10));
        assert_eq!(big.div_exact(&x(0).add(&x(1))), None);
    }

    #[test]
    fn eval_matches_formula() {
        // p = 3 x0^2 x1 - x1/2 + 7 x2^3 - 5
        let p = x(0)
            .pow(2)
            .mul(&x(1))
            .scale(&q(3))
            .sub(&x(1).scale(&qq(1, 2)))
            .add(&x(2).pow(3).scale(&q(7)))
            .sub(&c(5));
        let mut rng = Lcg(7);
        for _ in 0..50 {
            let v = [
                rng.f64_in(-2.0, 2.0),
                rng.f64_in(-2.0, 2.0),
                rng.f64_in(-2.0, 2.0),
            ];
            let want = 3.0 * v[0] * v[0] * v[1] - v[1] / 2.0 + 7.0 * v[2] * v[2] * v[2] - 5.0;
            assert!((p.eval(&v) - want).abs() <= 1e-12 * (1.0 + want.abs()));
        }
        assert!(p.eval(&[1.0, 2.0]).is_nan());
        assert_eq!(Poly::zero().eval(&[]), 0.0);
        assert_eq!(Poly::constant(qq(-1, 4)).eval(&[]), -0.25);
    }

    #[test]
    fn derivative_exact_and_numeric() {
        // d/dx0 (x0^2 x1 + 3 x0 - x2/2) = 2 x0 x1 + 3; d/dx2 = -1/2; d/dx3 = 0
        let p = x(0)
            .pow(2)
            .mul(&x(1))
            .add(&x(0).scale(&q(3)))
            .sub(&x(2).scale(&qq(1, 2)));
        assert_eq!(p.derivative(0), x(0).mul(&x(1)).scale(&q(2)).add(&c(3)));
        assert_eq!(p.derivative(2), Poly::constant(qq(-1, 2)));
        assert!(p.derivative(3).is_zero());
        assert!(Poly::zero().derivative(0).is_zero());
        let mut rng = Lcg(11);
        for _ in 0..40 {
            let f = rand_poly(&mut rng, 3, 4, 5, 5);
            let g = rand_poly(&mut rng, 3, 4, 5, 5);
            for v in 0..3 {
                // Product rule and a sorted, canonical result.
                let lhs = f.mul(&g).derivative(v);
                let rhs = f.derivative(v).mul(&g).add(&f.mul(&g.derivative(v)));
                assert_eq!(lhs, rhs);
                let d = f.derivative(v);
                assert_eq!(Poly::from_terms(d.terms.clone()), d);
                // Central difference at a random point.
                let pt: Vec<f64> = (0..3).map(|_| rng.f64_in(-1.5, 1.5)).collect();
                let h = 1e-5;
                let (mut lo, mut hi) = (pt.clone(), pt.clone());
                lo[v] -= h;
                hi[v] += h;
                let fd = (f.eval(&hi) - f.eval(&lo)) / (2.0 * h);
                assert!((fd - d.eval(&pt)).abs() <= 1e-6 * (1.0 + fd.abs()));
            }
        }
    }

    #[test]
    fn display_forms() {
        let n = names(&["c", "i_g", "J", "k_vg", "h", "H"]);
        assert_eq!(Poly::zero().display(&n), "0");
        assert_eq!(c(3).display(&n), "3");
        assert_eq!(Poly::constant(qq(-1, 2)).display(&n), "-1/2");
        assert_eq!(x(3).add(&x(4)).display(&n), "k_vg + h");
        assert_eq!(x(4).add(&x(3)).neg().display(&n), "-k_vg - h");
        let p = x(0)
            .mul(&x(1).pow(2))
            .sub(&x(2).scale(&q(3)))
            .add(&x(4).scale(&qq(1, 2)))
            .sub(&x(5).scale(&qq(3, 2)))
            .add(&x(5).pow(2).scale(&qq(-3, 2)))
            .add(&Poly::constant(qq(-1, 2)));
        assert_eq!(p.display(&n), "c*i_g^2 - 3*J + h/2 - 3*H^2/2 - 3*H/2 - 1/2");
        assert_eq!(x(7).add(&c(1)).display(&n), "x7 + 1");
        assert_eq!(x(0).scale(&qq(-3, 2)).display(&n), "-3*c/2");
    }

    /// Checks the gcd contract: monic, divides both.
    fn check_gcd(a: &Poly, b: &Poly) -> Poly {
        let g = a.gcd(b);
        assert_eq!(g, b.gcd(a), "gcd symmetric");
        if !g.is_zero() {
            assert!(g.leading().is_some_and(|(_, c)| c.is_one()), "monic");
            assert!(a.div_exact(&g).is_some(), "gcd divides a");
            assert!(b.div_exact(&g).is_some(), "gcd divides b");
        }
        g
    }

    #[test]
    fn gcd_special_cases() {
        let p = x(0).scale(&q(2)).add(&c(4));
        assert_eq!(Poly::zero().gcd(&Poly::zero()), Poly::zero());
        assert_eq!(Poly::zero().gcd(&p), x(0).add(&c(2)));
        assert_eq!(p.gcd(&Poly::zero()), x(0).add(&c(2)));
        assert_eq!(c(6).gcd(&c(4)), Poly::one());
        assert_eq!(Poly::constant(qq(2, 3)).gcd(&p), Poly::one());
        assert_eq!(p.gcd(&p.scale(&qq(-5, 7))), x(0).add(&c(2)));
        // gcd(2x+2, 4x+4) = x + 1
        let a = x(0).scale(&q(2)).add(&c(2));
        assert_eq!(a.gcd(&a.scale(&q(2))), x(0).add(&c(1)));
        // monomials
        let m1 = x(0).pow(3).mul(&x(1)).scale(&q(6));
        let m2 = x(0).mul(&x(1).pow(2)).mul(&x(2)).scale(&q(4));
        assert_eq!(m1.gcd(&m2), x(0).mul(&x(1)));
        // monomial with polynomial: gcd(x0^2 x1, x0^3 + x0 x1) = x0
        let pp = x(0).pow(3).add(&x(0).mul(&x(1)));
        assert_eq!(x(0).pow(2).mul(&x(1)).gcd(&pp), x(0));
        // lcm
        let u = x(0).add(&x(1));
        let v = x(0).sub(&x(1));
        assert_eq!(u.mul(&v).lcm(&u.pow(2)), u.pow(2).mul(&v));
        assert_eq!(u.lcm(&Poly::zero()), Poly::zero());
    }

    #[test]
    fn gcd_hand_examples() {
        // Expected values follow from the factorisations (checked with sympy's factor).
        let (a, b, cc, d) = (x(0), x(1), x(2), x(3));
        // (a + b)^2 (a - c) and (a + b)(a c + 1)(a - c): gcd (a + b)(a - c)
        let f1 = a.add(&b);
        let f2 = a.sub(&cc);
        let f3 = a.mul(&cc).add(&c(1));
        let p = f1.pow(2).mul(&f2);
        let r = f1.mul(&f3).mul(&f2);
        assert_eq!(check_gcd(&p, &r), f1.mul(&f2));
        // variables only in one argument: gcd(a^2 d - b^2 d, a + b) = a + b
        let p = a.pow(2).sub(&b.pow(2)).mul(&d);
        assert_eq!(check_gcd(&p, &f1), f1);
        // coprime: x^2 + y^2 and x + y
        assert_eq!(check_gcd(&a.pow(2).add(&b.pow(2)), &f1), Poly::one());
        // 3 (a b - c d)^2 (b + 2) / 2 and 4 (a b - c d)(b + 2)^3: gcd (a b - c d)(b + 2)
        let g1 = a.mul(&b).sub(&cc.mul(&d));
        let g2 = b.add(&c(2));
        let p = g1.pow(2).mul(&g2).scale(&qq(3, 2));
        let r = g1.mul(&g2.pow(3)).scale(&q(4));
        assert_eq!(check_gcd(&p, &r), g1.mul(&g2));
        // monic normalisation: gcd(-(2a + 3b) c, (2a + 3b) d) = a + 3/2 b
        let h = a.scale(&q(2)).add(&b.scale(&q(3)));
        let got = check_gcd(&h.mul(&cc).neg(), &h.mul(&d));
        assert_eq!(got, a.add(&b.scale(&qq(3, 2))));
        // univariate with repeated factors: gcd((x-1)^3 (x+2), (x-1)^2 (x+3)^2) = (x-1)^2
        let xm = a.sub(&c(1));
        let p = xm.pow(3).mul(&a.add(&c(2)));
        let r = xm.pow(2).mul(&a.add(&c(3)).pow(2));
        assert_eq!(check_gcd(&p, &r), xm.pow(2));
    }

    #[test]
    fn gcd_random_common_factor() {
        let mut rng = Lcg(2024);
        let mut clean = 0;
        let mut total = 0;
        for round in 0..150 {
            let nvars = 2 + round % 3;
            let a = rand_nonconst(&mut rng, nvars, 3, 4, 4);
            let b = rand_nonconst(&mut rng, nvars, 3, 4, 4);
            let g = rand_nonconst(&mut rng, nvars, 3, 3, 4);
            let ag = a.mul(&g);
            let bg = b.mul(&g);
            let got = check_gcd(&ag, &bg);
            let cof = got.div_exact(&g);
            assert!(cof.is_some(), "g divides gcd(a g, b g)");
            total += 1;
            if cof.is_some_and(|c| c.as_constant().is_some()) {
                clean += 1;
            } else {
                // then a and b must share a factor themselves
                assert!(a.gcd(&b).as_constant().is_none());
            }
            // gcd(a g, b g) = gcd(a, b) * g up to a constant
            assert_eq!(got, a.gcd(&b).mul(&g).monic());
        }
        assert!(clean * 10 >= total * 8, "clean {clean} of {total}");
    }

    #[test]
    fn gcd_random_no_common_factor() {
        let mut rng = Lcg(99);
        let mut nontrivial = 0;
        for _ in 0..200 {
            let a = rand_nonconst(&mut rng, 3, 3, 4, 3);
            let b = rand_nonconst(&mut rng, 3, 3, 4, 3);
            let g = check_gcd(&a, &b);
            if !g.is_one() {
                nontrivial += 1;
            }
        }
        assert!(nontrivial < 40, "{nontrivial}");
    }

    #[test]
    fn gcd_larger_six_vars() {
        let mut rng = Lcg(6);
        for _ in 0..5 {
            let g = rand_nonconst(&mut rng, 6, 3, 5, 9);
            let a = rand_nonconst(&mut rng, 6, 3, 5, 9);
            let b = rand_nonconst(&mut rng, 6, 3, 5, 9);
            let got = check_gcd(&a.mul(&g), &b.mul(&g));
            assert!(got.div_exact(&g).is_some());
        }
    }

    #[test]
    fn modular_and_prs_agree() {
        // Two independent algorithms on the same prepared inputs.
        let mut rng = Lcg(4242);
        for round in 0..80 {
            let nvars = 2 + round % 3;
            let g = rand_nonconst(&mut rng, nvars, 3, 3, 5);
            let a = rand_nonconst(&mut rng, nvars, 3, 4, 5)
                .mul(&g)
                .primitive_pos();
            let b = rand_nonconst(&mut rng, nvars, 3, 4, 5)
                .mul(&g)
                .primitive_pos();
            let vars: Vec<usize> = a.vars().union(&b.vars()).copied().collect();
            let Some(&x) = a.vars().intersection(&b.vars()).next() else {
                continue;
            };
            let m = modular_gcd(&a, &b, &vars);
            let p = prs_gcd(&a, &b, x);
            assert!(m.is_some() && p.is_some());
            assert_eq!(m, p, "round {round}");
            let mut rev = vars.clone();
            rev.reverse();
            assert_eq!(
                modular_gcd(&a, &b, &rev),
                p,
                "reversed order, round {round}"
            );
        }
    }

    #[test]
    fn gcd_large_coefficients() {
        // Coefficients beyond 2^31 need several primes and Chinese remaindering.
        let big = |s: &str| Poly::constant(BigRational::from_integer(s.parse().expect("int")));
        let g = x(0)
            .mul(&big("1000000000039"))
            .add(&x(1).mul(&x(2)).mul(&big("-98765432123456789")))
            .add(&big("7000000000000000000000001"));
        let a = x(0).pow(2).add(&x(1).scale(&q(3))).add(&c(1));
        let b = x(1).mul(&x(2)).sub(&x(0).scale(&q(5))).add(&c(2));
        let got = check_gcd(&a.mul(&g), &b.mul(&g));
        assert_eq!(got, g.monic());
        let got = check_gcd(&a.mul(&g).pow(2), &b.mul(&g));
        assert_eq!(got, g.monic());
    }

    #[test]
    fn gcd_shared_leading_coefficients() {
        // a = (y+1)(z-2) x^2 + ..., with the gcd's leading coefficient (y+1) shared.
        let (xx, y, z) = (x(0), x(1), x(2));
        let g = y.add(&c(1)).mul(&xx).add(&z.mul(&y)).add(&c(3));
        let a = z.sub(&c(2)).mul(&xx).add(&y.pow(2)).add(&c(1));
        let b = z.sub(&c(2)).mul(&y.add(&c(1))).mul(&xx).add(&z);
        let got = check_gcd(&a.mul(&g), &b.mul(&g));
        assert_eq!(got, g.monic());
        // content in the last variable on both sides: (z^2 + 1) g a and (z^2 + 1) g b
        let cz = z.pow(2).add(&c(1));
        let got = check_gcd(&a.mul(&g).mul(&cz), &b.mul(&g).mul(&cz));
        assert_eq!(got, g.mul(&cz).monic());
        // repeated factors
        let got = check_gcd(&a.mul(&g.pow(3)), &b.mul(&g.pow(2)));
        assert_eq!(got, g.pow(2).monic());
    }

    #[test]
    fn modular_division_paths_agree() {
        // Packed and unpacked trial division over F_p on random products and perturbations.
        let f = Zp(PROBE_PRIME);
        let mut rng = Lcg(77);
        let order = [0usize, 1, 2];
        for _ in 0..100 {
            let d = rand_nonconst(&mut rng, 3, 3, 3, 5).primitive_pos();
            let qt = rand_nonconst(&mut rng, 3, 3, 4, 5);
            let prod = qt.mul(&d).primitive_pos();
            let other = prod.add(&rand_poly(&mut rng, 3, 2, 1, 3)).primitive_pos();
            let (Some(ld), Some(lp), Some(lo)) = (
                to_local(&d, &order),
                to_local(&prod, &order),
                to_local(&other, &order),
            ) else {
                continue;
            };
            let (md, mp, mo) = (
                reduce_local(f, &ld),
                reduce_local(f, &lp),
                reduce_local(f, &lo),
            );
            let bound = |a: &MP| -> Vec<u32> {
                a.degrees()
                    .iter()
                    .zip(md.degrees())
                    .map(|(x, y)| x.saturating_sub(y))
                    .collect()
            };
            assert!(mp.divisible_by(f, &md));
            assert!(mp.divisible_by_unpacked(f, &md, &bound(&mp)));
            let want = other.div_exact(&d).is_some();
            let deg_ok = mo.degrees().iter().zip(md.degrees()).all(|(x, y)| *x >= y);
            assert_eq!(mo.divisible_by(f, &md), want);
            if deg_ok {
                assert_eq!(mo.divisible_by_unpacked(f, &md, &bound(&mo)), want);
            }
        }
        // exponents too wide to pack into 64 bits: (x^(2^22) y^(2^22) z + 1)(x - y)
        let big = 1u32 << 22;
        let g = Poly::from_terms([
            (Monomial::from_pairs([(0, big), (1, big), (2, big)]), q(1)),
            (Monomial::one(), q(1)),
        ]);
        let h = x(0).sub(&x(1));
        let l = |p: &Poly| reduce_local(f, &to_local(p, &order).expect("integer"));
        assert!(l(&g.mul(&h)).divisible_by(f, &l(&h)));
        assert!(l(&g.mul(&h)).divisible_by(f, &l(&g)));
        assert!(!l(&g.mul(&h).add(&x(2))).divisible_by(f, &l(&g)));
    }

    #[test]
    fn modular_univariate() {
        let f = Zp(PROBE_PRIME);
        let to = |v: &[i64]| -> Vec<u64> {
            v.iter()
                .map(|&t| t.rem_euclid(PROBE_PRIME as i64) as u64)
                .collect()
        };
        // (x+1)(x+2) and (x+1)(x+3): gcd x + 1
        assert_eq!(u_gcd(f, to(&[2, 3, 1]), to(&[3, 4, 1])), to(&[1, 1]));
        assert_eq!(u_gcd(f, to(&[1, 1]), to(&[2, 1])), to(&[1]));
        assert_eq!(u_gcd(f, vec![], vec![]), Vec::<u64>::new());
        let (qq, r) = u_divmod(f, &to(&[-1, 0, 1]), &to(&[1, 1]));
        assert_eq!((qq, r), (to(&[-1, 1]), vec![]));
        assert!(is_prime_u32(PROBE_PRIME) && !is_prime_u32(PROBE_PRIME - 2));
        let ps: Vec<u64> = primes().take(3).collect();
        assert_eq!(ps, vec![2147483647, 2147483629, 2147483587]);
    }
}
