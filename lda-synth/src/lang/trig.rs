//! Sines and cosines of sums and doubles by the angle-addition formulas, for evaluation.
//!
//! A model writes what the physics says: eq. 26 of the paper takes sin q₂, sin(q₂ + q₃),
//! sin 2q₂, sin 2(q₂ + q₃) and sin(2q₂ + q₃), five evaluations of `sin`. The same values are
//! polynomials in sin q₂, cos q₂, sin q₃, cos q₃:
//! $$\sin(a \pm b) = \sin a \cos b \pm \cos a \sin b,\qquad
//!   \cos(a \pm b) = \cos a \cos b \mp \sin a \sin b,\qquad
//!   \sin 2a = 2 \sin a \cos a,\qquad \cos 2a = \cos^2 a - \sin^2 a,$$
//! two evaluations of `sincos`. [`expand`] rewrites an expression so where that lowers the
//! number of distinct arguments of `sin` and `cos`; the values agree with the written ones to
//! a few units in the last place. The generic runtime and generated code both evaluate
//! [`expand`]ed expressions, so they still agree with each other bit for bit; designs and
//! their JSON keep the expressions as the model writes them.

use crate::lang::expr::{BinOp, Expr, Func};

/// Arguments with more leaves than this are not expanded (the expansion doubles per sum).
const MAX_LEAVES: usize = 4;

/// `e` with the sines and cosines of sums, differences, negations and doubles expanded,
/// where that leaves fewer distinct arguments of `sin` and `cos` than `e` has; `e` itself
/// otherwise.
pub fn expand(e: &Expr) -> Expr {
    let before = arguments(e);
    if before.len() < 2 {
        return e.clone();
    }
    let rewritten = rewrite(e);
    if arguments(&rewritten).len() < before.len() {
        rewritten
    } else {
        e.clone()
    }
}

/// The distinct arguments of the `sin` and `cos` calls in `e` (few: a linear search).
fn arguments(e: &Expr) -> Vec<Expr> {
    let mut out = Vec::new();
    collect(e, &mut out);
    out
}

fn collect(e: &Expr, out: &mut Vec<Expr>) {
    match e {
        Expr::Num(_) | Expr::Name(_) => {}
        Expr::Neg(a) => collect(a, out),
        Expr::Bin(_, a, b) => {
            collect(a, out);
            collect(b, out);
        }
        Expr::Call(f, args) => {
            if let (Func::Sin | Func::Cos, Some(a)) = (f, args.first()) {
                if !out.contains(a) {
                    out.push(a.clone());
                }
            }
            args.iter().for_each(|a| collect(a, out));
        }
    }
}

/// Every `sin`/`cos` call of `e` expanded, the other nodes kept.
fn rewrite(e: &Expr) -> Expr {
    match e {
        Expr::Num(_) | Expr::Name(_) => e.clone(),
        Expr::Neg(a) => Expr::Neg(Box::new(rewrite(a))),
        Expr::Bin(op, a, b) => Expr::Bin(*op, Box::new(rewrite(a)), Box::new(rewrite(b))),
        Expr::Call(f @ (Func::Sin | Func::Cos), args) if args.len() == 1 => {
            let a = rewrite(&args[0]);
            if leaves(&a) <= MAX_LEAVES {
                angle(*f == Func::Sin, &a)
            } else {
                Expr::Call(*f, vec![a])
            }
        }
        Expr::Call(f, args) => Expr::Call(*f, args.iter().map(rewrite).collect()),
    }
}

/// The number of names and numbers of `e`.
fn leaves(e: &Expr) -> usize {
    match e {
        Expr::Num(_) | Expr::Name(_) => 1,
        Expr::Neg(a) => leaves(a),
        Expr::Bin(_, a, b) => leaves(a) + leaves(b),
        Expr::Call(_, args) => args.iter().map(leaves).sum(),
    }
}

fn bin(op: BinOp, a: Expr, b: Expr) -> Expr {
    Expr::Bin(op, Box::new(a), Box::new(b))
}

/// The integer 2 as a literal factor.
fn is_two(e: &Expr) -> bool {
    matches!(e, Expr::Num(v) if *v == 2.0)
}

/// sin a (or cos a) by the angle-addition formulas down to the arguments that are no sum,
/// difference, negation or double.
fn angle(sin: bool, a: &Expr) -> Expr {
    let (s, c) = (|x: &Expr| angle(true, x), |x: &Expr| angle(false, x));
    match a {
        Expr::Bin(op @ (BinOp::Add | BinOp::Sub), x, y) => {
            let (first, second) = if sin {
                (bin(BinOp::Mul, s(x), c(y)), bin(BinOp::Mul, c(x), s(y)))
            } else {
                (bin(BinOp::Mul, c(x), c(y)), bin(BinOp::Mul, s(x), s(y)))
            };
            // sin(x ± y) = sx cy ± cx sy; cos(x ± y) = cx cy ∓ sx sy.
            let plus = (*op == BinOp::Add) == sin;
            bin(if plus { BinOp::Add } else { BinOp::Sub }, first, second)
        }
        Expr::Neg(x) if sin => Expr::Neg(Box::new(s(x))),
        Expr::Neg(x) => c(x),
        Expr::Bin(BinOp::Mul, k, x) | Expr::Bin(BinOp::Mul, x, k) if is_two(k) => {
            let (sx, cx) = (s(x), c(x));
            if sin {
                bin(BinOp::Mul, bin(BinOp::Mul, Expr::Num(2.0), sx), cx)
            } else {
                bin(
                    BinOp::Sub,
                    bin(BinOp::Mul, cx.clone(), cx),
                    bin(BinOp::Mul, sx.clone(), sx),
                )
            }
        }
        _ => Expr::Call(if sin { Func::Sin } else { Func::Cos }, vec![a.clone()]),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(s: &str) -> Expr {
        Expr::parse(s).unwrap_or_else(|e| panic!("{s}: {e}"))
    }

    fn eval(e: &Expr, a: f64, b: f64) -> f64 {
        e.eval(&|n| match n {
            "a" => Some(a),
            "b" => Some(b),
            _ => None,
        })
        .unwrap_or(f64::NAN)
    }

    #[test]
    fn eq_26_needs_two_arguments_and_keeps_its_values() {
        let src = "3*sin(a) + 2*sin(a + b) - sin(2*a) + 0.5*sin(2*(a + b)) - sin(2*a + b) + cos(a - b) + cos(-a)";
        let e = parse(src);
        let x = expand(&e);
        assert_eq!(arguments(&e).len(), 7);
        assert_eq!(arguments(&x), vec![parse("a"), parse("b")]);
        let mut worst = 0.0f64;
        for i in 0..200 {
            let (a, b) = (0.37 * i as f64 - 31.0, 1.9 - 0.23 * i as f64);
            let (want, got) = (eval(&e, a, b), eval(&x, a, b));
            worst = worst.max((want - got).abs());
        }
        // Terms of size ≤ 3: a few units of 1e-16 each.
        assert!(worst < 1e-13, "{worst:e}");
    }

    #[test]
    fn it_pays_or_it_stays() {
        // One compound argument alone: two sincos instead of one sin would not pay.
        for src in [
            "sin(a + b)",
            "sin(a)*cos(a)",
            "cos(2*a) + b",
            "sin(a*b + b)",
        ] {
            let e = parse(src);
            assert_eq!(expand(&e), e, "{src}");
        }
        // Long sums are left as calls, whatever they would save.
        let long = parse("sin(a + b + a + b + a) + sin(a) + cos(b)");
        assert_eq!(expand(&long), long);
    }
}
