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
//!
//! The types and their arithmetic are here; the other files of the module are `expr.rs`
//! (polynomials as expressions), `gcd.rs` (the gcd over Q), `probe.rs` (its degree bounds),
//! `modular.rs` (Brown's modular gcd), `zp.rs` (arithmetic modulo a prime) and `tests.rs`.

mod expr;
mod gcd;
mod modular;
mod probe;
#[cfg(test)]
mod tests;
mod zp;

pub(crate) use expr::{integer, name_atom, product, term_factors};

use std::cmp::Ordering;
use std::cmp::Reverse;
use std::collections::{BTreeMap, BTreeSet, BinaryHeap};

use num_bigint::BigInt;
use num_integer::Integer;
use num_rational::BigRational;
use num_traits::{One, Signed, ToPrimitive, Zero};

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
