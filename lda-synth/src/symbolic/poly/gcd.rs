//! The gcd over Q ([`Poly::gcd`], [`Poly::lcm`]), as the module documentation describes:
//! contents and monomial factors split off, variables of one argument only eliminated through
//! coefficients, the degree bounds of the probe, then Brown's modular gcd, and the
//! subresultant polynomial remainder sequence as the fallback that needs no luck.
//!
//! Internal functions return `None` only if an exact division unexpectedly fails, which cannot
//! happen (every division performed is exact by construction).

use std::cmp::Reverse;
use std::collections::BTreeSet;

use super::modular::modular_gcd;
use super::probe::Probe;
use super::Poly;

impl Poly {
    /// Greatest common divisor, monic (leading coefficient 1 in [`Monomial`](super::Monomial) order);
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
}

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
pub(super) fn prs_gcd(a: &Poly, b: &Poly, x: usize) -> Option<Poly> {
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
