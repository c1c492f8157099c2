//! Symbolic derivatives against values computed another way.
//!
//! Finite differences are central with step h = 1e-6·max(1, |v|). A sample counts only where
//! the difference has converged (steps h and 2h agree to within TOL/10, which excludes
//! singularities and domain edges within the step) and then must match the symbolic derivative
//! to within TOL = 1e-6 · max(1, |f|, |f'|).

use lda_synth::lang::diff::{partial, simplify, time_derivative};
use lda_synth::lang::expr::{BinOp, Expr, Func};
use lda_synth::symbolic::poly::{Monomial, Poly};
use lda_synth::symbolic::ratfun::RatFun;
use lda_test_support::rng::Lcg;
use num_bigint::BigInt;
use num_rational::BigRational;

const TOL: f64 = 1e-6;

const XYZ: [&str; 3] = ["x", "y", "z"];
const SMOOTH: [Func; 6] = [
    Func::Sin,
    Func::Cos,
    Func::Tan,
    Func::Exp,
    Func::Ln,
    Func::Sqrt,
];
const ALL: [Func; 11] = Func::ALL;
const OPS: [BinOp; 5] = [BinOp::Add, BinOp::Sub, BinOp::Mul, BinOp::Div, BinOp::Pow];

fn name(n: &str) -> Expr {
    Expr::Name(n.to_string())
}

fn parse(s: &str) -> Expr {
    Expr::parse(s).unwrap_or_else(|e| panic!("{s}: {e}"))
}

/// A random expression over x, y, z with functions from `funcs`; numbers include 0, ±1 so
/// that the simplification rules fire.
fn gen(rng: &mut Lcg, depth: u32, funcs: &[Func]) -> Expr {
    if depth == 0 || rng.below(4) == 0 {
        return match rng.below(3) {
            0 => Expr::Num(rng.pick(&[0.0, 1.0, -1.0, 2.0, 0.5, 3.0, -2.5])),
            _ => name(XYZ[rng.below(3)]),
        };
    }
    match rng.below(5) {
        0 => Expr::Neg(Box::new(gen(rng, depth - 1, funcs))),
        1 => {
            let f = rng.pick(funcs);
            let n = match f {
                Func::Min | Func::Max => 2 + rng.below(2),
                Func::Sat => 1 + rng.below(2),
                _ => 1,
            };
            Expr::Call(f, (0..n).map(|_| gen(rng, depth - 1, funcs)).collect())
        }
        _ => {
            let op = rng.pick(&OPS);
            let a = gen(rng, depth - 1, funcs);
            let b = gen(rng, depth - 1, funcs);
            Expr::Bin(op, Box::new(a), Box::new(b))
        }
    }
}

fn lookup<'a>(env: &'a [(&'a str, f64)]) -> impl Fn(&str) -> Option<f64> + 'a {
    move |n| env.iter().find(|p| p.0 == n).map(|p| p.1)
}

fn ev(e: &Expr, env: &[(&str, f64)]) -> f64 {
    e.eval(&lookup(env)).expect("all names known")
}

fn at(env: &[(&'static str, f64)], var: &str, v: f64) -> Vec<(&'static str, f64)> {
    env.iter()
        .map(|&(n, x)| (n, if n == var { v } else { x }))
        .collect()
}

fn same(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

/// Printing and re-parsing gives the same value, bit for bit.
fn assert_round_trip(e: &Expr, env: &[(&str, f64)]) {
    let back = parse(&e.to_string());
    assert!(same(ev(e, env), ev(&back, env)), "{e}");
}

/// Central difference of `e` in `var`, `None` where it has not converged.
fn finite_difference(e: &Expr, var: &str, env: &[(&'static str, f64)]) -> Option<(f64, f64)> {
    let v = lookup(env)(var)?;
    let h = 1e-6 * v.abs().max(1.0);
    let fd = |h: f64| (ev(e, &at(env, var, v + h)) - ev(e, &at(env, var, v - h))) / (2.0 * h);
    let (d1, d2) = (fd(h), fd(2.0 * h));
    let f = ev(e, env);
    let scale = f.abs().max(d1.abs()).max(1.0);
    let ok = f.is_finite() && d1.is_finite() && d2.is_finite();
    (ok && (d1 - d2).abs() <= 0.1 * TOL * scale).then_some((d1, f))
}

/// Whether the symbolic derivative matches the finite difference (`None`: sample skipped).
fn check_fd(e: &Expr, var: &str, env: &[(&'static str, f64)]) -> Option<bool> {
    let d = partial(e, var).unwrap_or_else(|| panic!("no derivative of {e}"));
    assert_round_trip(&d, env);
    let dv = ev(&d, env);
    let (fd, f) = finite_difference(e, var, env)?;
    dv.is_finite().then_some(())?;
    let tol = TOL * f.abs().max(dv.abs()).max(fd.abs()).max(1.0);
    let ok = (dv - fd).abs() <= tol;
    assert!(ok, "d/d{var} {e} = {d}: {dv} vs fd {fd} at {env:?}");
    Some(ok)
}

fn random_env(rng: &mut Lcg, lo: f64, hi: f64) -> Vec<(&'static str, f64)> {
    XYZ.iter().map(|&n| (n, rng.f64_in(lo, hi))).collect()
}

#[test]
fn random_smooth_expressions_match_finite_differences() {
    let mut rng = Lcg(2024);
    let (mut checked, total) = (0, 3000);
    for _ in 0..total {
        let e = gen(&mut rng, 4, &SMOOTH);
        let env = random_env(&mut rng, -2.0, 2.0);
        let var = XYZ[rng.below(3)];
        checked += usize::from(check_fd(&e, var, &env).is_some());
    }
    assert!(
        checked > total / 3,
        "only {checked} of {total} samples checked"
    );
}

#[test]
fn hand_derivations() {
    let mut rng = Lcg(7);
    let d = partial(&parse("sin(x)^2"), "x").expect("smooth");
    for _ in 0..50 {
        let x = rng.f64_in(-4.0, 4.0);
        let want = 2.0 * x.sin() * x.cos();
        assert!((ev(&d, &[("x", x)]) - want).abs() <= 1e-12);
    }
    let inv = partial(&parse("1/x"), "x").expect("smooth");
    assert_eq!(inv.to_string(), "-1/x^2");
    let d = partial(&parse("2*l2*(m3*l3s + m_g*l3)*cos(q3)"), "q3").expect("smooth");
    assert_eq!(d.to_string(), "-2*l2*(m3*l3s + m_g*l3)*sin(q3)");
    let d = partial(&parse("x^n + 2^x"), "x").expect("smooth");
    assert_eq!(d.to_string(), "n*x^(n - 1) + 2^x*ln(2)");
    let d = partial(&parse("(x + 1)^-2"), "x").expect("smooth");
    assert_eq!(d.to_string(), "-2*(x + 1)^-3");
}

const SERVO_PARAMETERS: [&str; 6] = ["l2", "m3", "l3s", "m_g", "l3", "J_n2"];

fn servo_env(rng: &mut Lcg) -> Vec<(&'static str, f64)> {
    let mut env: Vec<_> = SERVO_PARAMETERS
        .iter()
        .map(|&n| (n, rng.f64_in(0.1, 2.0)))
        .collect();
    env.push(("q3", rng.f64_in(-3.0, 3.0)));
    env.push(("q3_dot", rng.f64_in(-2.0, 2.0)));
    env.push(("q3_ddot", rng.f64_in(-2.0, 2.0)));
    env
}

fn servo_rate(n: &str) -> Option<Expr> {
    match n {
        "q3" => Some(name("q3_dot")),
        "q3_dot" => Some(name("q3_ddot")),
        _ => None,
    }
}

#[test]
fn servo_time_derivatives() {
    let h = parse("-2*l2*(m3*l3s + m_g*l3)*q3_dot*sin(q3)");
    let dh = time_derivative(&h, &servo_rate).expect("smooth");
    let want_h = parse("-2*l2*(m3*l3s+m_g*l3)*(q3_ddot*sin(q3) + q3_dot^2*cos(q3))");
    let big_h = parse("J_n2 + 2*l2*(m3*l3s + m_g*l3)*cos(q3)");
    let d_big_h = time_derivative(&big_h, &servo_rate).expect("smooth");
    let want_big_h = parse("-2*l2*(m3*l3s + m_g*l3)*sin(q3)*q3_dot");
    assert_eq!(d_big_h.to_string(), want_big_h.to_string());
    let mut rng = Lcg(99);
    for _ in 0..100 {
        let env = servo_env(&mut rng);
        for (got, want) in [(&dh, &want_h), (&d_big_h, &want_big_h)] {
            let (g, w) = (ev(got, &env), ev(want, &env));
            assert!(
                (g - w).abs() <= 1e-12 * w.abs().max(1.0),
                "{got}: {g} vs {w}"
            );
            assert_round_trip(got, &env);
        }
    }
    // Constants only: the time derivative is zero.
    let c = time_derivative(&parse("J_n2*l2"), &servo_rate);
    assert_eq!(c, Some(Expr::Num(0.0)));
}

/// The value of `e` if every subexpression is finite (where simplification must be exact).
fn defined_value(e: &Expr, env: &[(&str, f64)]) -> Option<f64> {
    let ok = match e {
        Expr::Num(_) | Expr::Name(_) => true,
        Expr::Neg(a) => defined_value(a, env).is_some(),
        Expr::Bin(_, a, b) => defined_value(a, env).is_some() && defined_value(b, env).is_some(),
        Expr::Call(_, args) => args.iter().all(|a| defined_value(a, env).is_some()),
    };
    let v = ev(e, env);
    (ok && v.is_finite()).then_some(v)
}

#[test]
fn simplify_preserves_values() {
    let mut rng = Lcg(31);
    let mut defined = 0;
    for _ in 0..3000 {
        let e = gen(&mut rng, 5, &ALL);
        let s = simplify(&e);
        let env = random_env(&mut rng, -3.0, 3.0);
        assert_round_trip(&s, &env);
        if let Some(v) = defined_value(&e, &env) {
            defined += 1;
            assert_eq!(ev(&s, &env), v, "{e} -> {s}");
        }
    }
    assert!(defined > 1000, "{defined}");
}

#[test]
fn simplify_rules() {
    let cases = [
        ("0*x + 1*y - 0", "y"),
        ("x*0 + y*1", "y"),
        ("--x", "x"),
        ("-(-x)", "x"),
        ("x^1 + y^0", "x + 1"),
        ("0/x + x/1", "x"),
        ("-0", "0"),
        ("2*3 + x", "6 + x"),
        ("x + -y", "x - y"),
        ("x - -y", "x + y"),
        ("x*-y", "-x*y"),
        ("-(2*x)", "-2*x"),
        ("-(x - y)", "y - x"),
        ("ln(2) + 1/3", "ln(2) + 1/3"),
        ("cos(0)*x", "x"),
    ];
    for (src, want) in cases {
        assert_eq!(simplify(&parse(src)).to_string(), want, "{src}");
    }
}

/// Expected derivative at (x, y, z) and the distance to the nearest kink.
type Rule = fn(f64, f64, f64) -> (f64, f64);

fn ind(c: bool) -> f64 {
    f64::from(u8::from(c))
}

fn gap3(a: f64, b: f64, c: f64) -> f64 {
    (a - b).abs().min((a - c).abs()).min((b - c).abs())
}

#[test]
fn nonsmooth_functions_almost_everywhere() {
    let rules: [(&str, &str, Rule); 10] = [
        ("sign(x^2 - 1)", "x", |x, _, _| (0.0, (x * x - 1.0).abs())),
        ("abs(x^2 - 1)", "x", |x, _, _| {
            let u = x * x - 1.0;
            (u.signum() * 2.0 * x, u.abs())
        }),
        ("min(x, y^2, z)", "x", |x, y, z| {
            (ind(x < y * y && x < z), gap3(x, y * y, z))
        }),
        ("min(x, y^2, z)", "y", |x, y, z| {
            (ind(y * y < x && y * y < z) * 2.0 * y, gap3(x, y * y, z))
        }),
        ("max(x, y^2, z)", "z", |x, y, z| {
            (ind(z > x && z > y * y), gap3(x, y * y, z))
        }),
        ("max(x*y, 1)", "y", |x, y, _| {
            (ind(x * y > 1.0) * x, (x * y - 1.0).abs())
        }),
        ("sat(x*y)", "x", |x, y, _| {
            (ind((x * y).abs() < 1.0) * y, ((x * y).abs() - 1.0).abs())
        }),
        ("sat(x*y, z)", "x", |x, y, z| {
            let gap = ((x * y).abs() - z.abs()).abs().min(z.abs());
            (ind((x * y).abs() < z.abs()) * y, gap)
        }),
        ("sat(x*y, z)", "z", |x, y, z| {
            let out = ind((x * y).abs() > z.abs()) * (x * y).signum() * z.signum();
            (out, ((x * y).abs() - z.abs()).abs().min(z.abs()))
        }),
        ("sat(x, z^2)", "z", |x, _, z| {
            let dz = 2.0 * z * (ind(x > z * z) - ind(x < -z * z));
            (dz, (x.abs() - z * z).abs())
        }),
    ];
    let mut rng = Lcg(5);
    for (src, var, rule) in rules {
        let e = parse(src);
        let d = partial(&e, var).expect("well-formed");
        let mut checked = 0;
        for _ in 0..200 {
            let env = random_env(&mut rng, -2.0, 2.0);
            let (want, gap) = rule(env[0].1, env[1].1, env[2].1);
            if gap < 1e-3 {
                continue;
            }
            assert!(
                (ev(&d, &env) - want).abs() <= 1e-12,
                "{src}: {d} at {env:?}"
            );
            checked += usize::from(check_fd(&e, var, &env).is_some());
        }
        assert!(checked > 150, "{src}: {checked}");
    }
}

#[test]
fn malformed_calls_have_no_derivative() {
    let x = || vec![name("x")];
    assert_eq!(partial(&Expr::Call(Func::Sin, vec![]), "x"), None);
    assert_eq!(partial(&Expr::Call(Func::Min, x()), "x"), None);
    let three = vec![name("x"), name("y"), name("z")];
    assert_eq!(partial(&Expr::Call(Func::Sat, three), "x"), None);
    let bad = Expr::Bin(
        BinOp::Add,
        Box::new(name("x")),
        Box::new(Expr::Call(Func::Exp, vec![])),
    );
    assert_eq!(time_derivative(&bad, &|_| Some(Expr::Num(1.0))), None);
}

// ---- polynomials and rational functions ----

fn q(n: i64) -> BigRational {
    BigRational::from_integer(BigInt::from(n))
}

fn rand_poly(rng: &mut Lcg, nterms: usize) -> Poly {
    Poly::from_terms((0..nterms).map(|_| {
        let m = Monomial::from_pairs((0..3).map(|v| (v, rng.below(3) as u32)));
        (m, q(rng.below(7) as i64 - 3))
    }))
}

fn rand_ratfun(rng: &mut Lcg) -> RatFun {
    loop {
        let (n, d) = (rand_poly(rng, 3), rand_poly(rng, 2));
        if let Some(f) = RatFun::new(n, d) {
            return f;
        }
    }
}

#[test]
fn poly_and_ratfun_exact_derivatives() {
    let (x, y) = (Poly::var(0), Poly::var(1));
    // d/dx (x^2 y + 3x) = 2xy + 3
    let p = x.pow(2).mul(&y).add(&x.scale(&q(3)));
    assert_eq!(
        p.derivative(0),
        x.mul(&y).scale(&q(2)).add(&Poly::constant(q(3)))
    );
    assert_eq!(p.derivative(1), x.pow(2));
    // d/dx (1/x) = -1/x^2
    let inv = RatFun::new(Poly::one(), x.clone()).expect("x ≠ 0");
    let want = RatFun::new(Poly::constant(q(-1)), x.pow(2)).expect("x ≠ 0");
    assert_eq!(inv.derivative(0), want);
    let mut rng = Lcg(17);
    for _ in 0..100 {
        let (f, g) = (rand_ratfun(&mut rng), rand_ratfun(&mut rng));
        for v in 0..3 {
            let (df, dg) = (f.derivative(v), g.derivative(v));
            let product = f.mul(&g).derivative(v);
            assert!(product.equals(&df.mul(&g).add(&f.mul(&dg))));
            if let Some(quotient) = f.div(&g) {
                let rule = df.mul(&g).sub(&f.mul(&dg)).div(&g.mul(&g));
                assert!(rule.is_some_and(|r| quotient.derivative(v).equals(&r)));
            }
        }
    }
}

#[test]
fn poly_and_ratfun_match_finite_differences() {
    let mut rng = Lcg(23);
    let mut checked = 0;
    for _ in 0..300 {
        let f = rand_ratfun(&mut rng);
        let p: Vec<f64> = (0..3).map(|_| rng.f64_in(-2.0, 2.0)).collect();
        let v = rng.below(3);
        let h = 1e-6;
        let shifted = |s: f64| {
            let mut p = p.clone();
            p[v] += s;
            f.eval(&p)
        };
        let fd = |h: f64| (shifted(h) - shifted(-h)) / (2.0 * h);
        let (d1, d2) = (fd(h), fd(2.0 * h));
        let scale = f.eval(&p).abs().max(d1.abs()).max(1.0);
        if !(d1.is_finite() && (d1 - d2).abs() <= 0.1 * TOL * scale) {
            continue;
        }
        let d = f.derivative(v).eval(&p);
        assert!((d - d1).abs() <= TOL * scale, "{d} vs {d1}");
        let dn = f.num().derivative(v).eval(&p);
        let nfd = (f.num().eval(&{
            let mut q = p.clone();
            q[v] += h;
            q
        }) - f.num().eval(&{
            let mut q = p.clone();
            q[v] -= h;
            q
        })) / (2.0 * h);
        assert!((dn - nfd).abs() <= TOL * nfd.abs().max(1.0));
        checked += 1;
    }
    assert!(checked > 200, "{checked}");
}
