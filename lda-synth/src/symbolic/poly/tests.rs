//! Tests of the polynomials: the monomial order, the arithmetic and printing, and the gcd (its
//! contract on hand-made and random examples); the modular and the PRS gcd, and packed and
//! unpacked trial division over F_p, checked against each other.

use super::gcd::prs_gcd;
use super::modular::{modular_gcd, reduce_local, to_local, MP};
use super::probe::PROBE_PRIME;
use super::zp::{is_prime_u32, primes, u_divmod, u_gcd, Zp};
use super::*;
use lda_test_support::rng::Lcg;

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

/// Random polynomial: `nterms` terms in variables `0..nvars`, each exponent ≤ `maxdeg`
/// and total degree ≤ `maxdeg`, coefficients in [-r, r] \ {0}.
/// A nonzero integer in [-r, r] (0 becomes 1).
fn int_coef(rng: &mut Lcg, r: i64) -> i64 {
    let v = rng.below(2 * r as usize + 1) as i64 - r;
    if v == 0 {
        1
    } else {
        v
    }
}

fn rand_poly(rng: &mut Lcg, nvars: usize, maxdeg: u32, nterms: usize, r: i64) -> Poly {
    let mut terms = Vec::new();
    for _ in 0..nterms {
        let mut left = maxdeg;
        let mut pairs = Vec::new();
        for v in 0..nvars {
            let e = rng.below(left as usize + 1) as u32;
            let e = if rng.below(2) == 0 { e } else { 0 };
            left -= e;
            pairs.push((v, e));
        }
        terms.push((Monomial::from_pairs(pairs), q(int_coef(rng, r))));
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
