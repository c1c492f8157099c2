//! Brown's dense modular gcd of integer polynomials: their images in F_p\[x_1, …, x_k\] as
//! sparse polynomials, the gcd there by evaluating the last variable, recursing and
//! Newton-interpolating (every result checked by trial division), and the images modulo
//! several primes combined by Chinese remaindering until the reconstruction divides both
//! arguments over Q.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use num_bigint::BigInt;
use num_integer::Integer;
use num_rational::BigRational;
use num_traits::{One, Zero};

use super::zp::{primes, u_divmod, u_eval, u_gcd, u_mul, u_trim, Zp};
use super::{Monomial, Poly};

/// A sparse polynomial over F_p in `k` variables: terms sorted by exponent vector, lexicographic
/// descending (variable 0 most significant), nonzero coefficients; exponents stored flat.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct MP {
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
    pub(super) fn degrees(&self) -> Vec<u32> {
        let mut d = vec![0; self.k];
        for i in 0..self.len() {
            for (j, &x) in self.exps(i).iter().enumerate() {
                d[j] = d[j].max(x);
            }
        }
        d
    }
    /// Whether `d` divides `self` exactly.
    pub(super) fn divisible_by(&self, f: Zp, d: &MP) -> bool {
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
    pub(super) fn divisible_by_unpacked(&self, f: Zp, d: &MP, bound: &[u32]) -> bool {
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
pub(super) fn mix(a: u64, b: u64) -> u64 {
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
pub(super) type IntLocal = Vec<(Vec<u32>, BigInt)>;

/// `p` (integer coefficients) with variable `order[i]` as local variable `i`, sorted descending.
pub(super) fn to_local(p: &Poly, order: &[usize]) -> Option<IntLocal> {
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

pub(super) fn reduce_local(f: Zp, p: &IntLocal) -> MP {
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
pub(super) fn modular_gcd(a: &Poly, b: &Poly, order: &[usize]) -> Option<Poly> {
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
