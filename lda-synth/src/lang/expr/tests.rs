//! Unit tests of the expression language: parsing and its errors, evaluation, printing and
//! reading back, queries and substitution, with property tests on random trees and inputs.

use super::parse::MAX_NESTING;
use super::*;
use proptest::prelude::*;
use std::collections::{BTreeMap, BTreeSet};

/// Evaluates `src` with the given variable values; panics on errors (tests only).
fn ev(src: &str, vars: &[(&str, f64)]) -> f64 {
    let expr = Expr::parse(src).unwrap_or_else(|e| panic!("{src:?}: {e}"));
    let lookup = |n: &str| vars.iter().find(|(k, _)| *k == n).map(|&(_, v)| v);
    expr.eval(&lookup)
        .unwrap_or_else(|e| panic!("{src:?}: {e}"))
}

fn ev0(src: &str) -> f64 {
    ev(src, &[])
}

fn err(src: &str) -> (usize, String) {
    match Expr::parse(src) {
        Ok(e) => panic!("{src:?} parsed as {e:?}"),
        Err(e) => (e.column, e.message),
    }
}

fn assert_err(src: &str, column: usize, fragment: &str) {
    let (col, msg) = err(src);
    assert_eq!(col, column, "{src:?}: {msg}");
    assert!(
        msg.contains(fragment),
        "{src:?}: {msg:?} lacks {fragment:?}"
    );
}

fn show(src: &str) -> String {
    Expr::parse(src)
        .unwrap_or_else(|e| panic!("{e}"))
        .to_string()
}

fn same(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

#[test]
fn precedence_and_associativity() {
    assert_eq!(ev0("2^3^2"), 512.0);
    assert_eq!(ev0("(2^3)^2"), 64.0);
    assert_eq!(ev0("-2^2"), -4.0);
    assert_eq!(ev0("(-2)^2"), 4.0);
    assert_eq!(ev0("2^-1"), 0.5);
    assert_eq!(ev0("2^-3"), 0.125);
    assert_eq!(ev0("-2^-2"), -0.25);
    assert_eq!(ev0("2^-1^2"), 0.5); // 2^(-(1^2))
    assert_eq!(ev0("1-2-3"), -4.0);
    assert_eq!(ev0("8/4/2"), 1.0);
    assert_eq!(ev0("10/4*2"), 5.0);
    assert_eq!(ev0("2*3+4*5"), 26.0);
    assert_eq!(ev0("2+3*4^2"), 50.0);
    assert_eq!(ev0("(2+3)*4"), 20.0);
    assert_eq!(ev0("-(3)"), -3.0);
    assert_eq!(ev0("--3"), 3.0);
    assert_eq!(ev0("+4"), 4.0);
    assert_eq!(ev0("2*-3"), -6.0);
    assert_eq!(ev0("2 - -3"), 5.0);
    assert_eq!(ev0("-2*3"), -6.0);
    assert_eq!(ev0(" 1 +\t2\n"), 3.0);
}

#[test]
fn numbers() {
    assert_eq!(ev0("1"), 1.0);
    assert_eq!(ev0("2.5"), 2.5);
    assert_eq!(ev0(".5"), 0.5);
    assert_eq!(ev0("1e-3"), 0.001);
    assert_eq!(ev0("2.5E+4"), 25000.0);
    assert_eq!(ev0("3e2"), 300.0);
    assert_eq!(ev0(".5 + 1e-3"), 0.5 + 0.001);
    assert_eq!(ev0("1e-400"), 0.0);
}

#[test]
fn functions() {
    assert_eq!(ev0("sin(0)"), 0.0);
    // libm (shared with generated code), against the platform's to 1 ulp.
    let near = |a: f64, b: f64| (a - b).abs() <= 2.3e-16 * b.abs();
    assert!(near(ev0("sin(1)"), 1f64.sin()));
    assert_eq!(ev0("cos(0)"), 1.0);
    assert!(near(ev0("cos(2)"), 2f64.cos()));
    assert!(near(ev0("tan(0.5)"), 0.5f64.tan()));
    assert_eq!(ev0("exp(0)"), 1.0);
    assert!(near(ev0("exp(1)"), std::f64::consts::E));
    assert_eq!(ev0("ln(1)"), 0.0);
    assert!(near(ev0("ln(10)"), std::f64::consts::LN_10));
    // Integer powers are exact products; others go through pow.
    assert_eq!(ev0("3^2"), 9.0);
    assert_eq!(ev0("1.1^3"), 1.1 * (1.1 * 1.1));
    assert_eq!(ev0("2^-2"), 0.25);
    assert!(near(ev0("2^0.5"), std::f64::consts::SQRT_2));
    assert_eq!(ev0("sqrt(16)"), 4.0);
    assert_eq!(ev0("abs(-3)"), 3.0);
    assert_eq!(ev0("abs(3)"), 3.0);
    assert_eq!(ev0("sign(-2)"), -1.0);
    assert_eq!(ev0("sign(0)"), 0.0);
    assert_eq!(ev0("sign(0.1)"), 1.0);
    assert_eq!(ev0("sat(2)"), 1.0);
    assert_eq!(ev0("sat(-7)"), -1.0);
    assert_eq!(ev0("sat(-0.5)"), -0.5);
    assert_eq!(ev0("sat(5, 2)"), 2.0);
    assert_eq!(ev0("sat(-5, 2)"), -2.0);
    assert_eq!(ev0("sat(5, -2)"), 2.0);
    assert_eq!(ev0("sat(1.5, 2)"), 1.5);
    assert_eq!(ev0("min(3, 1, 2)"), 1.0);
    assert_eq!(ev0("max(3, 1, 2)"), 3.0);
    assert_eq!(ev0("min(4, -1)"), -1.0);
    assert_eq!(ev0("max(-4, -1)"), -1.0);
    assert_eq!(ev0("sin (0) + 1"), 1.0);
}

#[test]
fn ieee_semantics() {
    assert!(ev0("ln(-1)").is_nan());
    assert!(ev0("sqrt(-1)").is_nan());
    assert_eq!(ev0("1/0"), f64::INFINITY);
    assert_eq!(ev0("-1/0"), f64::NEG_INFINITY);
    assert!(ev0("0/0").is_nan());
    assert!(ev0("min(0/0, 1)").is_nan());
    assert!(ev0("sat(0/0)").is_nan());
}

#[test]
fn func_api() {
    for f in Func::ALL {
        assert_eq!(Func::from_name(f.name()), Some(f));
    }
    assert_eq!(Func::from_name("sqrt"), Some(Func::Sqrt));
    assert_eq!(Func::from_name("ln"), Some(Func::Ln));
    assert_eq!(Func::from_name("Sin"), None);
    assert_eq!(Func::from_name("log"), None);
    assert_eq!(Func::Sat.name(), "sat");
    // Misuse must not panic.
    assert!(Func::Sin.apply(&[]).is_nan());
    assert!(Func::Min.apply(&[]).is_nan());
    assert!(Func::Sat.apply(&[1.0, f64::NAN]).is_nan());
    assert_eq!(Func::Sat.apply(&[3.0, f64::INFINITY]), 3.0);
    assert_eq!(Func::Max.apply(&[1.0, 5.0, 2.0, 4.0]), 5.0);
}

#[test]
fn physics_formulas() {
    let points = [(0.3, 1.5, 2.0), (-1.25, 0.01, 7.5), (40.0, -3.0, 0.2)];
    for (k_vg, h, big_h) in points {
        let vars = [("k_vg", k_vg), ("h", h), ("H", big_h)];
        assert_eq!(ev("-(k_vg + h)/H", &vars), -(k_vg + h) / big_h);
    }
    let rigid = "J_n2 + m3*l3s^2 + 2*l2*(m3*l3s + mg*l3)*cos(q3)";
    for (s, q3) in [(0.0, 0.0), (1.0, 0.7), (2.0, -2.5_f64)] {
        let (j_n2, m3, l3s, l2, mg, l3) = (0.5 + s, 1.25, 0.3 - s, 0.45, 2.0 * s, 0.1);
        let vars = [
            ("J_n2", j_n2),
            ("m3", m3),
            ("l3s", l3s),
            ("l2", l2),
            ("mg", mg),
            ("l3", l3),
            ("q3", q3),
        ];
        let expected = j_n2 + m3 * l3s.powf(2.0) + 2.0 * l2 * (m3 * l3s + mg * l3) * q3.cos();
        assert_eq!(ev(rigid, &vars), expected);
    }
    for a in [-0.2, 0.0, 3.0] {
        let vars = [("M_cfm0", 0.8), ("a_m_dot", a), ("J", 0.05)];
        let s = if a > 0.0 {
            1.0
        } else if a < 0.0 {
            -1.0
        } else {
            0.0
        };
        assert_eq!(ev("-M_cfm0*sign(a_m_dot)/J", &vars), -0.8 * s / 0.05);
    }
}

#[test]
fn unknown_name_is_an_eval_error() {
    let e = Expr::parse("a + b").unwrap();
    let lookup = |n: &str| (n == "a").then_some(1.0);
    let error = e.eval(&lookup).unwrap_err();
    assert_eq!(error, EvalError::UnknownName("b".to_string()));
    assert_eq!(error.to_string(), "unknown name `b`");
}

#[test]
fn names_and_visits() {
    let e = Expr::parse("a*sin(b) + a").unwrap();
    let expected = BTreeSet::from(["a", "b"].map(String::from));
    assert_eq!(e.names(), expected);
    let mut seen = Vec::new();
    e.for_each_name(&mut |n| seen.push(n.to_string()));
    assert_eq!(seen, ["a", "b", "a"]);
    // A function name used without `(` is a variable.
    let e = Expr::parse("sin + cos(x)").unwrap();
    let expected = BTreeSet::from(["sin", "x"].map(String::from));
    assert_eq!(e.names(), expected);
    assert!(Expr::parse("2*min(1, 3)").unwrap().names().is_empty());
}

#[test]
fn is_zero() {
    assert!(Expr::Num(0.0).is_zero());
    assert!(Expr::parse("0").unwrap().is_zero());
    assert!(Expr::parse("0.0e5").unwrap().is_zero());
    assert!(!Expr::parse("-0").unwrap().is_zero());
    assert!(!Expr::parse("0*x").unwrap().is_zero());
    assert!(!Expr::parse("1e-300").unwrap().is_zero());
    assert!(!Expr::Name("0".to_string()).is_zero());
}

#[test]
fn extent_writes_names_out() {
    let e = Expr::parse("a + sin(b)*2").unwrap();
    assert_eq!(e.extent(&|_| None), (4, 6));
    // `b` standing for a tree of depth 4 and 7 nodes: sin(b) is 5 deep, the sum 7.
    let named = |n: &str| (n == "b").then_some((4, 7));
    assert_eq!(e.extent(&named), (7, 12));
    // The parser's depth: the deepest tree it accepts is MAX_DEPTH deep.
    let src = vec!["x"; MAX_DEPTH].join(" + ");
    assert_eq!(Expr::parse(&src).unwrap().extent(&|_| None).0, MAX_DEPTH);
    assert!(Expr::parse(&(src + " + x")).is_err());
    // Sizes saturate.
    assert_eq!(
        Expr::parse("a*a")
            .unwrap()
            .extent(&|_| Some((1, usize::MAX)))
            .1,
        usize::MAX
    );
}

#[test]
fn identically_zero() {
    let zero = |src: &str| Expr::parse(src).unwrap().is_identically_zero(&|n| n == "Z");
    for src in [
        "0",
        "-0",
        "0*x",
        "x*0.0",
        "0/x",
        "x - x",
        "sign(a_g_dot)/H - sign(a_g_dot)/H",
        "x + -x",
        "-x + x",
        "(0)^2",
        "sin(0) + sqrt(x - x)",
        "sat(x, 0)",
        "max(0, -0)",
        "Z",
        "2*Z",
        "Z - Z*3",
    ] {
        assert!(zero(src), "{src} is identically zero");
    }
    for src in [
        "1e-300",
        "x",
        "x - y",
        "0^0",
        "0^-1",
        "cos(0)",
        "exp(0)",
        "max(x, 0)",
        "1 - Z",
        "x - x + 1",
        "Y",
    ] {
        assert!(!zero(src), "{src} is not identically zero");
    }
    // Sound, not complete: products are not expanded.
    assert!(!zero("x*y - y*x"));
}

#[test]
fn substitute() {
    let e = Expr::parse("h*2 + k").unwrap();
    let sum = Expr::parse("a+b").unwrap();
    let s = e.substitute(&|n| (n == "h").then(|| sum.clone()));
    assert_eq!(s.to_string(), "(a + b)*2 + k");
    assert_eq!(
        ev(&s.to_string(), &[("a", 1.0), ("b", 2.5), ("k", 0.0)]),
        7.0
    );
    let lookup = |n: &str| {
        [("a", 1.0), ("b", 2.5), ("k", 0.5)]
            .iter()
            .find(|p| p.0 == n)
            .map(|p| p.1)
    };
    assert_eq!(s.eval(&lookup), Ok((1.0 + 2.5) * 2.0 + 0.5));
    let neg = e.substitute(&|n| (n == "k").then(|| Expr::Num(-3.0)));
    assert_eq!(neg.to_string(), "h*2 + -3");
}

#[test]
fn display() {
    assert_eq!(show("a^b^c"), "a^b^c");
    assert_eq!(show("(a^b)^c"), "(a^b)^c");
    assert_eq!(show("-x^2"), "-x^2");
    assert_eq!(show("-(x^2)"), "-x^2");
    assert_eq!(show("(-x)^2"), "(-x)^2");
    assert_eq!(show("a - (b - c)"), "a - (b - c)");
    assert_eq!(show("a - b - c"), "a - b - c");
    assert_eq!(show("a + (b + c)"), "a + (b + c)");
    assert_eq!(show("(a*b)/c"), "a*b/c");
    assert_eq!(show("a/(b*c)"), "a/(b*c)");
    assert_eq!(show("(a + b)*(c - d)"), "(a + b)*(c - d)");
    assert_eq!(show("2^-3"), "2^-3");
    assert_eq!(show("2^(-3)"), "2^-3");
    assert_eq!(show("2^-x^2"), "2^-x^2");
    assert_eq!(show("a^(b*c)"), "a^(b*c)");
    assert_eq!(show("(a*b)^c"), "(a*b)^c");
    assert_eq!(show("x - -2"), "x - -2");
    assert_eq!(show("x - (-2)"), "x - -2");
    assert_eq!(show("x*-y"), "x*-y");
    assert_eq!(show("x/(-y)"), "x/-y");
    assert_eq!(show("--x"), "--x");
    assert_eq!(show("-(-x)"), "--x");
    assert_eq!(show("+x"), "x");
    assert_eq!(show("-(a*b)"), "-(a*b)");
    assert_eq!(show("-a*b"), "-a*b");
    assert_eq!(show("-(k_vg + h)/H"), "-(k_vg + h)/H");
    assert_eq!(show("min( a,b ,c)"), "min(a, b, c)");
    assert_eq!(show("2^(1/2)"), "2^(1/2)");
    assert_eq!(show("1.50"), "1.5");
    let num = |v: f64| Expr::Num(v).to_string();
    assert_eq!(num(1.0), "1");
    assert_eq!(num(0.1), "0.1");
    assert_eq!(num(1e-20), "1e-20");
    assert_eq!(num(-2.0), "-2");
    assert_eq!(num(f64::INFINITY), "(1/0)");
    let x = || Box::new(Expr::Name("x".to_string()));
    let bin = |op, l, r: f64| Expr::Bin(op, l, Box::new(Expr::Num(r))).to_string();
    assert_eq!(bin(BinOp::Sub, x(), -2.0), "x - -2");
    assert_eq!(bin(BinOp::Pow, x(), -0.0), "x^-0");
    let neg_base = Expr::Bin(BinOp::Pow, Box::new(Expr::Num(-2.0)), x());
    assert_eq!(neg_base.to_string(), "(-2)^x");
    assert_eq!(Expr::Neg(Box::new(Expr::Num(-2.0))).to_string(), "--2");
}

#[test]
fn error_empty() {
    assert_err("", 1, "empty expression");
    assert_err("   ", 1, "empty expression");
}

#[test]
fn error_unexpected_character() {
    assert_err("2 $ 3", 3, "unexpected character `$`");
    assert_err("a·b", 2, "unexpected character `·`");
    assert_err("x + Ω", 5, "unexpected character `Ω`");
    assert_err("x.y", 2, "unexpected character `.`");
    // Columns count characters: two 2-byte no-break spaces come first.
    assert_err("\u{a0}\u{a0}2 $ 3", 5, "unexpected character `$`");
    assert_err("\u{2009}Ω + $", 2, "unexpected character `Ω`");
}

#[test]
fn error_parentheses() {
    assert_err("(1 + 2", 7, "unclosed `(` opened at column 1");
    assert_err("2*(1 + (2)", 11, "unclosed `(` opened at column 3");
    assert_err("sin(x", 6, "unclosed `(` opened at column 4");
    assert_err("\u{a0}(x", 4, "unclosed `(` opened at column 2");
    assert_err("1 + 2)", 6, "unexpected `)`");
    assert_err("(1 + 2))", 8, "unexpected `)`");
    assert_err(")", 1, "expected a number, name or `(`, found `)`");
    assert_err("()", 2, "expected a number, name or `(`");
    assert_err("(1 2)", 4, "expected an operator or `)`");
    assert_err("min(1 2)", 7, "expected an operator, `,` or `)`");
}

#[test]
fn error_trailing_and_missing_operands() {
    assert_err("2 3", 3, "expected an operator");
    assert_err("x y", 3, "expected an operator, found name `y`");
    assert_err("1, 2", 2, "expected an operator, found `,`");
    assert_err(
        "2 +",
        4,
        "expected a number, name or `(`, found end of input",
    );
    assert_err("2 * (", 6, "expected a number, name or `(`");
    assert_err("2 * * 3", 5, "expected a number, name or `(`, found `*`");
    assert_err("min(1,)", 7, "expected a number, name or `(`");
    assert_err("-", 2, "expected a number, name or `(`");
    assert_err("2^", 3, "expected a number, name or `(`");
}

#[test]
fn error_functions() {
    let (col, msg) = err("foo(1)");
    assert_eq!(col, 1);
    assert_eq!(
        msg,
        "unknown function `foo`; known: sin, cos, tan, exp, ln, sqrt, abs, sign, min, max, sat"
    );
    assert_err("x + foo(1)", 5, "unknown function `foo`");
    assert_err("Sin(1)", 1, "unknown function `Sin`");
    assert_err(
        "min(1)",
        1,
        "function `min` takes 2 or more arguments, got 1",
    );
    assert_err("2*max(1)", 3, "`max` takes 2 or more arguments");
    assert_err("sin(1, 2)", 1, "function `sin` takes 1 argument, got 2");
    assert_err("sin()", 1, "takes 1 argument, got 0");
    assert_err(
        "sat(1, 2, 3)",
        1,
        "function `sat` takes 1 or 2 arguments, got 3",
    );
}

#[test]
fn error_numbers() {
    assert_err("1e", 1, "malformed number `1e`");
    assert_err("1.2.3", 1, "malformed number `1.2.3`");
    assert_err("x + 1.2.3", 5, "malformed number `1.2.3`");
    assert_err("x*1e+", 3, "malformed number `1e+`");
    assert_err("2x", 1, "malformed number `2x`");
    assert_err("1e999", 1, "number `1e999` is out of range");
}

#[test]
fn error_nesting_limit() {
    let deep =
        |open: &str, n: usize, close: &str| format!("{}x{}", open.repeat(n), close.repeat(n));
    // Each `(` or `-` adds one level; the unary at column k is at level k.
    assert_err(
        &deep("(", 100_000, ""),
        MAX_NESTING + 1,
        "nested too deeply",
    );
    assert_err(
        &deep("-", 100_000, ""),
        MAX_NESTING + 1,
        "nested too deeply",
    );
    assert_err(
        &deep("sin(", 100_000, ""),
        4 * MAX_NESTING + 1,
        "nested too deeply",
    );
    assert_err(
        &format!("2{}", "^2".repeat(100_000)),
        2 * MAX_NESTING + 1,
        "nested too deeply",
    );
    assert_err(
        &deep("(", MAX_NESTING, ")"),
        MAX_NESTING + 1,
        "nested too deeply",
    );
    assert_eq!(ev(&deep("(", MAX_NESTING - 1, ")"), &[("x", 2.0)]), 2.0);
    assert_eq!(ev(&deep("-", MAX_NESTING - 1, ""), &[("x", 2.0)]), -2.0);
    // Tree depth: n terms give a tree of depth n.
    let sum = |n: usize| format!("1{}", "+1".repeat(n - 1));
    assert_eq!(ev0(&sum(MAX_DEPTH)), 1000.0);
    assert_err(&sum(MAX_DEPTH + 1), 2 * MAX_DEPTH, "too deep");
    assert!(err(&sum(100_000)).1.contains("too deep"));
}

#[test]
fn printing_stays_within_the_limits() {
    let near_limit = [
        format!("{}x", "-".repeat(MAX_NESTING - 1)),
        format!("2{}", "^-2".repeat(MAX_NESTING / 2 - 1)),
        format!(
            "{}x{}",
            "x - (".repeat(MAX_NESTING - 1),
            ")".repeat(MAX_NESTING - 1)
        ),
        format!(
            "{}x{}",
            "(-".repeat(MAX_NESTING / 2 - 1),
            ")".repeat(MAX_NESTING / 2 - 1)
        ),
        format!("1{}", "+1".repeat(MAX_DEPTH - 1)),
    ];
    for src in &near_limit {
        let e = Expr::parse(src).unwrap_or_else(|err| panic!("{err}"));
        assert_eq!(Expr::parse(&e.to_string()).as_ref(), Ok(&e));
    }
}

#[test]
fn name_column_matches_whole_names() {
    assert_eq!(name_column("H_h + hx + h", "h"), Some(12));
    assert_eq!(name_column("h", "h"), Some(1));
    assert_eq!(name_column("H_h + 2*hx", "h"), None);
    assert_eq!(name_column("1e5 + e", "e"), Some(7));
    assert_eq!(name_column("x + h*h", "h"), Some(5));
    assert_eq!(name_column("Ω·h", "h"), Some(3));
    assert_eq!(name_column("1.2.3 $ k", "k"), Some(9));
    assert_eq!(name_column("sin(h)", "sin"), Some(1));
    assert_eq!(name_column("", "h"), None);
}

#[test]
fn parse_error_display() {
    let e = Expr::parse("2 $ 3").unwrap_err();
    assert_eq!(e.to_string(), "column 3: unexpected character `$`");
}

// ---- property tests ----

const NAMES: [&str; 5] = ["a", "b", "x_1", "H", "sin"];

fn arb_num() -> impl Strategy<Value = f64> {
    use proptest::num::f64 as f;
    prop_oneof![
        (-5i32..=5).prop_map(f64::from),
        f::POSITIVE | f::NEGATIVE | f::NORMAL | f::SUBNORMAL | f::ZERO,
        prop::sample::select(vec![
            1e-300,
            -1e300,
            5e-324,
            -0.0,
            0.1,
            1e-20,
            2.5e16,
            f64::MAX,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
        ]),
    ]
}

fn arb_expr() -> impl Strategy<Value = Expr> {
    let leaf = prop_oneof![
        arb_num().prop_map(Expr::Num),
        prop::sample::select(NAMES.to_vec()).prop_map(|n| Expr::Name(n.to_string())),
    ];
    let binops = vec![BinOp::Add, BinOp::Sub, BinOp::Mul, BinOp::Div, BinOp::Pow];
    let unary_funcs = Func::ALL[..8].to_vec();
    leaf.prop_recursive(6, 64, 4, move |inner| {
        prop_oneof![
            inner.clone().prop_map(|e| Expr::Neg(Box::new(e))),
            (
                prop::sample::select(binops.clone()),
                inner.clone(),
                inner.clone()
            )
                .prop_map(|(op, l, r)| Expr::Bin(op, Box::new(l), Box::new(r))),
            (prop::sample::select(unary_funcs.clone()), inner.clone())
                .prop_map(|(f, a)| Expr::Call(f, vec![a])),
            (
                prop::sample::select(vec![Func::Min, Func::Max]),
                prop::collection::vec(inner.clone(), 2..=4)
            )
                .prop_map(|(f, a)| Expr::Call(f, a)),
            prop::collection::vec(inner, 1..=2).prop_map(|a| Expr::Call(Func::Sat, a)),
        ]
    })
}

fn arb_env() -> impl Strategy<Value = BTreeMap<String, f64>> {
    prop::collection::vec(arb_num(), NAMES.len())
        .prop_map(|values| NAMES.map(String::from).into_iter().zip(values).collect())
}

fn token_soup() -> impl Strategy<Value = String> {
    let pieces = vec![
        "(", ")", ",", "+", "-", "*", "/", "^", " ", "1", "2.5", ".5", "1e-3", "1e", "0", "x",
        "y_2", "sin", "min", "sat", "foo", "Ω", "·", "$", "1.2.3", "\u{a0}",
    ];
    prop::collection::vec(prop::sample::select(pieces), 0..30).prop_map(|p| p.concat())
}

/// Checks the parse result of arbitrary input: a valid error column, or
/// an expression whose printed form re-parses and evaluates identically.
fn check_any_input(src: &str) -> Result<(), TestCaseError> {
    match Expr::parse(src) {
        Err(e) => {
            let len = src.chars().count();
            prop_assert!(e.column >= 1 && e.column <= len + 1, "{e} for {src:?}");
        }
        Ok(e) => {
            let again = Expr::parse(&e.to_string());
            prop_assert_eq!(again.as_ref(), Ok(&e), "printed {}", e);
            prop_assert!(e.eval(&|_: &str| Some(1.5)).is_ok());
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn print_parse_round_trip(e in arb_expr(), env in arb_env()) {
        let printed = e.to_string();
        let parsed = Expr::parse(&printed)
            .map_err(|err| TestCaseError::fail(format!("{printed:?}: {err}")))?;
        let lookup = |n: &str| env.get(n).copied();
        let (Ok(want), Ok(got)) = (e.eval(&lookup), parsed.eval(&lookup)) else {
            return Err(TestCaseError::fail("eval failed"));
        };
        prop_assert!(same(want, got), "{printed}: {want:?} vs {got:?}");
        // After one round trip the tree is a fixed point of print -> parse.
        prop_assert_eq!(Expr::parse(&parsed.to_string()), Ok(parsed));
    }

    #[test]
    fn parser_never_panics_on_text(src in "[ -~Ωé·\u{a0}\t]{0,40}") {
        check_any_input(&src)?;
    }

    #[test]
    fn parser_never_panics_on_token_soup(src in token_soup()) {
        check_any_input(&src)?;
    }

    #[test]
    fn name_column_finds_a_real_occurrence(src in token_soup()) {
        if let Some(col) = name_column(&src, "x") {
            let chars: Vec<char> = src.chars().collect();
            prop_assert_eq!(chars.get(col - 1), Some(&'x'));
        }
    }
}

#[test]
fn numbers_print_as_their_shortest_round_trip_form() {
    // The reference: `{:?}` with a trailing `.0` dropped (what the integers' fast path must
    // reproduce), over whole numbers near the path's edge, both zeros and fractions.
    let reference = |v: f64| {
        let t = format!("{v:?}");
        t.strip_suffix(".0").unwrap_or(&t).to_string()
    };
    let mut values = vec![
        0.0,
        -0.0,
        1.0,
        -1.0,
        7.0,
        1e15 - 1.0,
        -(1e15 - 1.0),
        1e15,
        1e16,
    ];
    values.extend([0.5, -2.25, 1e-20, 123456.789, 9007199254740993.0, 1e300]);
    let mut x = 0x2545_f491_4f6c_dd1du64;
    for _ in 0..2000 {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        let whole = (x % 2_000_000_000_000_000) as f64 - 1e15;
        values.push(whole);
        values.push(whole / 8.0);
    }
    for v in values {
        assert_eq!(Expr::Num(v).to_string(), reference(v), "{v:?}");
    }
}
