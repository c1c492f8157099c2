//! Arithmetic modulo a prime p < 2^31 (products fit in u64): the field F_p, the primes below
//! 2^31 (deterministic Miller–Rabin), and dense univariate polynomials over F_p with their
//! division and gcd.

use num_bigint::BigInt;
use num_integer::Integer;
use num_rational::BigRational;
use num_traits::ToPrimitive;

/// The prime field F_p, p < 2^31.
#[derive(Clone, Copy, Debug)]
pub(super) struct Zp(pub(super) u64);

impl Zp {
    pub(super) fn add(self, a: u64, b: u64) -> u64 {
        let s = a + b;
        if s >= self.0 {
            s - self.0
        } else {
            s
        }
    }
    pub(super) fn sub(self, a: u64, b: u64) -> u64 {
        if a >= b {
            a - b
        } else {
            a + self.0 - b
        }
    }
    pub(super) fn mul(self, a: u64, b: u64) -> u64 {
        a * b % self.0
    }
    pub(super) fn pow(self, mut b: u64, mut e: u64) -> u64 {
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
    pub(super) fn inv(self, a: u64) -> u64 {
        self.pow(a, self.0 - 2)
    }
    /// An integer reduced into [0, p).
    pub(super) fn int(self, n: &BigInt) -> u64 {
        let r = n % self.0;
        match r.to_i64() {
            Some(v) if v < 0 => (v + self.0 as i64) as u64,
            Some(v) => v as u64,
            None => 0,
        }
    }
    /// A rational reduced modulo p, `None` if p divides its denominator.
    pub(super) fn rat(self, c: &BigRational) -> Option<u64> {
        let d = self.int(c.denom());
        if d == 0 {
            None
        } else {
            Some(self.mul(self.int(c.numer()), self.inv(d)))
        }
    }
}

/// Deterministic Miller–Rabin for n < 2^32 (bases 2, 7, 61).
pub(super) fn is_prime_u32(n: u64) -> bool {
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
pub(super) fn primes() -> impl Iterator<Item = u64> {
    (1u64 << 20..1u64 << 31).rev().filter(|&n| is_prime_u32(n))
}

/// Dense univariate polynomials over F_p: coefficient of x^i at index i, no trailing zeros.
pub(super) fn u_trim(v: &mut Vec<u64>) {
    while v.last() == Some(&0) {
        v.pop();
    }
}

pub(super) fn u_eval(f: Zp, u: &[u64], x: u64) -> u64 {
    u.iter().rev().fold(0, |acc, &c| f.add(f.mul(acc, x), c))
}

pub(super) fn u_mul(f: Zp, a: &[u64], b: &[u64]) -> Vec<u64> {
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
pub(super) fn u_divmod(f: Zp, a: &[u64], b: &[u64]) -> (Vec<u64>, Vec<u64>) {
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
pub(super) fn u_gcd(f: Zp, mut a: Vec<u64>, mut b: Vec<u64>) -> Vec<u64> {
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
