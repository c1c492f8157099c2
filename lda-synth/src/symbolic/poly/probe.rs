//! The probe of the gcd: for each variable x, the images of both arguments in F_p\[x\] with the
//! other variables at fixed pseudo-random residues. The degree of the gcd of the images bounds
//! deg_x of the true gcd from above when both keep their degree: a bound 0 proves the gcd free
//! of x, and bounds equal to one argument's degrees make that argument the candidate.

use std::collections::BTreeSet;

use super::modular::mix;
use super::zp::{u_gcd, Zp};
use super::Poly;

/// The prime used by the coprimality probe.
pub(super) const PROBE_PRIME: u64 = (1 << 31) - 1;

/// Fixed pseudo-random nonzero residue for variable `v`.
fn point(v: usize) -> u64 {
    mix(v as u64, 0x5EED) % (PROBE_PRIME - 2) + 2
}

/// Images of polynomials in F_p\[x\], for each variable x, with the other variables replaced by
/// fixed pseudo-random [`point`]s: the value of every term at the full point is computed once,
/// and the image in x divides x's own factor back out.
pub(super) struct Probe {
    f: Zp,
    /// point value and its inverse for each variable (dense by index; zero where unused)
    pts: Vec<(u64, u64)>,
}

impl Probe {
    pub(super) fn new(vars: &BTreeSet<usize>) -> Self {
        let f = Zp(PROBE_PRIME);
        let mut pts = vec![(0, 0); vars.last().map_or(0, |&v| v + 1)];
        for &v in vars {
            let x = point(v);
            pts[v] = (x, f.inv(x));
        }
        Probe { f, pts }
    }

    /// Value of every term of `a` at the full point, `None` if a denominator vanishes mod p.
    pub(super) fn term_values(&self, a: &Poly) -> Option<Vec<u64>> {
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
    pub(super) fn gcd_degree_bound(
        &self,
        a: (&Poly, &[u64]),
        b: (&Poly, &[u64]),
        x: usize,
    ) -> Option<usize> {
        let ia = self.image(a.0, a.1, x);
        let ib = self.image(b.0, b.1, x);
        if ia.last() == Some(&0) || ib.last() == Some(&0) {
            return None;
        }
        u_gcd(self.f, ia, ib).len().checked_sub(1)
    }
}
