//! Symbolic differentiation of [`Expr`] trees.
//!
//! [`partial`] applies the usual rules bottom-up, with $a' = \partial a/\partial x$:
//!
//! - sums, products and quotients: $(a \pm b)' = a' \pm b'$, $(ab)' = a'b + ab'$,
//!   $(a/b)' = a'/b - a b'/b^2$;
//! - powers: $(a^b)' = b\ a^{b-1} a'$ when $b$ does not depend on $x$, otherwise
//!   $(a^b)' = a^b\ (b' \ln a + b\ a'/a)$;
//! - $\sin' = \cos$, $\cos' = -\sin$, $\tan'(a) = 1/\cos^2 a$, $\exp' = \exp$,
//!   $\ln'(a) = 1/a$, $\sqrt{a}\ ' = 1/(2\sqrt a)$, times $a'$ (chain rule).
//!
//! The non-smooth functions are differentiated almost everywhere, away from their kinks,
//! without comparisons (the language has none) but with selectors that are exactly 0 or 1:
//!
//! - $\operatorname{sign}' = 0$ and $|a|' = \operatorname{sign}(a)\ a'$;
//! - $\min(a, b)' = a'\ (1 + s)/2 + b'\ (1 - s)/2$ with $s = \operatorname{sign}(b - a)$, so
//!   the derivative of the smaller argument (the mean of both at a tie); $\max$ likewise with
//!   $s = \operatorname{sign}(a - b)$, and more arguments fold from the left;
//! - $\operatorname{sat}(x, a)' = x'$ inside $|x| < |a|$ and
//!   $\operatorname{sign}(x)\operatorname{sign}(a)\ a'$ outside (the derivative of $\pm|a|$),
//!   selected by $s = \operatorname{sign}(|a| - |x|)$; $\operatorname{sat}(x)$ has $a = 1$.
//!
//! [`time_derivative`] is the chain rule along a trajectory:
//! $$\frac{d}{dt} e = \sum_s \frac{\partial e}{\partial s}\ \dot s .$$
//!
//! Results are built with the rules of [`simplify`], so `d/dq3` of
//! `2*l2*(m3*l3s + m_g*l3)*cos(q3)` prints as `-2*l2*(m3*l3s + m_g*l3)*sin(q3)`.

use crate::lang::expr::{BinOp, Expr, Func};

/// ∂e/∂`name`, simplified. Derivatives of the non-smooth functions hold almost everywhere
/// (see the module documentation): `sign' = 0`, `abs'(a) = sign(a)*a'`, `min`, `max` and
/// `sat` take the derivative of the active piece.
///
/// `None` only for a call with a wrong number of arguments (which [`Expr::parse`] never
/// produces); every well-formed expression has a closed derivative.
pub fn partial(e: &Expr, name: &str) -> Option<Expr> {
    Some(match e {
        Expr::Num(_) => num(0.0),
        Expr::Name(n) => num(if n == name { 1.0 } else { 0.0 }),
        Expr::Neg(a) => neg(partial(a, name)?),
        Expr::Bin(op, a, b) => bin_partial(*op, a, b, name)?,
        Expr::Call(f, args) => call_partial(*f, args, name)?,
    })
}

/// de/dt = Σ_n ∂e/∂n · rate(n) over the names in `e`, simplified; `rate(n)` is the time
/// derivative of name `n`, or `None` when `n` is constant. `None` where [`partial`] is `None`
/// for a name with a rate.
pub fn time_derivative(e: &Expr, rate: &dyn Fn(&str) -> Option<Expr>) -> Option<Expr> {
    let mut total = num(0.0);
    for n in e.names() {
        if let Some(r) = rate(&n) {
            total = add(total, mul(partial(e, &n)?, r));
        }
    }
    Some(total)
}

/// Light algebraic simplification: folds numeric constants (when the result prints no
/// longer), `0*x → 0`, `1*x → x`, `x + 0 → x`, `x - 0 → x`, `-(-x) → x`, `x^1 → x`,
/// `x^0 → 1`, `0/x → 0`, `x/1 → x`, `-0 → 0`, and moves signs outwards or onto a leading
/// number (`a*-b → -a*b`, `a + -b → a - b`).
///
/// Every rewrite is exact in floating point, up to the sign of zero, wherever the original
/// is defined (all its subexpressions finite); only undefined values such as `0*(1/0)` change.
#[must_use]
pub fn simplify(e: &Expr) -> Expr {
    match e {
        Expr::Num(v) => num(*v),
        Expr::Name(n) => Expr::Name(n.clone()),
        Expr::Neg(a) => neg(simplify(a)),
        Expr::Bin(op, a, b) => bin(*op, simplify(a), simplify(b)),
        Expr::Call(f, args) => call(*f, args.iter().map(simplify).collect()),
    }
}

fn bin_partial(op: BinOp, a: &Expr, b: &Expr, name: &str) -> Option<Expr> {
    let (da, db) = (partial(a, name)?, partial(b, name)?);
    let (a, b) = (a.clone(), b.clone());
    Some(match op {
        BinOp::Add => add(da, db),
        BinOp::Sub => sub(da, db),
        BinOp::Mul => add(mul(da, b), mul(a, db)),
        BinOp::Div if db.is_zero() => div(da, b),
        BinOp::Div => sub(div(da, b.clone()), div(mul(a, db), pow(b, num(2.0)))),
        // b is constant in `name`: the power rule, also valid for negative a.
        BinOp::Pow if db.is_zero() => mul(mul(b.clone(), pow(a, sub(b, num(1.0)))), da),
        BinOp::Pow => {
            let inner = add(
                mul(db, call(Func::Ln, vec![a.clone()])),
                div(mul(b.clone(), da), a.clone()),
            );
            mul(pow(a, b), inner)
        }
    })
}

fn call_partial(f: Func, args: &[Expr], name: &str) -> Option<Expr> {
    match (f, args) {
        (Func::Min | Func::Max, _) => extremum_partial(f, args, name),
        (Func::Sat, [x]) => Some(select(
            sign(sub(num(1.0), abs(x.clone()))),
            partial(x, name)?,
            num(0.0),
        )),
        (Func::Sat, [x, a]) => {
            let outside = mul(mul(sign(x.clone()), sign(a.clone())), partial(a, name)?);
            let inside = sign(sub(abs(a.clone()), abs(x.clone())));
            Some(select(inside, partial(x, name)?, outside))
        }
        (_, [a]) => unary_partial(f, a, partial(a, name)?),
        _ => None,
    }
}

/// The derivative of a one-argument function of `a`, given `da`.
fn unary_partial(f: Func, a: &Expr, da: Expr) -> Option<Expr> {
    let a1 = || vec![a.clone()];
    Some(match f {
        Func::Sin => mul(call(Func::Cos, a1()), da),
        Func::Cos => neg(mul(call(Func::Sin, a1()), da)),
        Func::Tan => div(da, pow(call(Func::Cos, a1()), num(2.0))),
        Func::Exp => mul(call(Func::Exp, a1()), da),
        Func::Ln => div(da, a.clone()),
        Func::Sqrt => div(da, mul(num(2.0), call(Func::Sqrt, a1()))),
        Func::Abs => mul(sign(a.clone()), da),
        Func::Sign => num(0.0),
        Func::Min | Func::Max | Func::Sat => return None,
    })
}

/// `min`/`max` of two or more arguments as `f(f(a_1, …, a_{n-1}), a_n)`.
fn extremum_partial(f: Func, args: &[Expr], name: &str) -> Option<Expr> {
    let (last, rest) = args.split_last()?;
    let (acc, dacc) = match rest {
        [] => return None,
        [a] => (a.clone(), partial(a, name)?),
        _ => (
            Expr::Call(f, rest.to_vec()),
            extremum_partial(f, rest, name)?,
        ),
    };
    let dlast = partial(last, name)?;
    if dacc == dlast {
        return Some(dacc);
    }
    // s = 1 where `acc` is the active argument, -1 where `last` is.
    let s = if f == Func::Min {
        sign(sub(last.clone(), acc))
    } else {
        sign(sub(acc, last.clone()))
    };
    Some(select(s, dacc, dlast))
}

/// `p*(1 + s)/2 + q*(1 - s)/2`: exactly `p` for `s = 1` and `q` for `s = -1`.
fn select(s: Expr, p: Expr, q: Expr) -> Expr {
    let half = |x: Expr, t: Expr| div(mul(x, t), num(2.0));
    add(half(p, add(num(1.0), s.clone())), half(q, sub(num(1.0), s)))
}

// ---------------------------------------------------------------------------
// Simplifying constructors; their operands are assumed simplified.

fn num(v: f64) -> Expr {
    // `-0` prints as `-0`; normalise it (equal values).
    Expr::Num(if v == 0.0 { 0.0 } else { v })
}

fn is_num(e: &Expr, v: f64) -> bool {
    matches!(e, Expr::Num(x) if *x == v)
}

/// The number `e` is, also as parsed (`-2` is `Neg(2)`).
fn value(e: &Expr) -> Option<f64> {
    match e {
        Expr::Num(v) => Some(*v),
        Expr::Neg(a) => value(a).map(|v| -v),
        _ => None,
    }
}

/// `e` evaluated, if it has no names and the number prints no longer (keeps `ln(2)`, `1/3`).
fn fold(e: Expr) -> Expr {
    let all_num = match &e {
        Expr::Neg(a) => value(a).is_some(),
        Expr::Bin(_, a, b) => value(a).is_some() && value(b).is_some(),
        Expr::Call(_, args) => args.iter().all(|a| value(a).is_some()),
        _ => false,
    };
    if !all_num {
        return e;
    }
    match e.eval(&|_| None) {
        Ok(v) if v.is_finite() && num(v).to_string().len() <= e.to_string().len() => num(v),
        _ => e,
    }
}

/// `-e` if `e` visibly carries a sign: a negative number, a negation, or a product or
/// quotient whose leftmost factor does.
fn negated(e: &Expr) -> Option<Expr> {
    match e {
        Expr::Num(v) if *v < 0.0 => Some(num(-v)),
        Expr::Neg(a) => Some((**a).clone()),
        Expr::Bin(op @ (BinOp::Mul | BinOp::Div), a, b) => {
            negated(a).map(|na| Expr::Bin(*op, Box::new(na), b.clone()))
        }
        _ => None,
    }
}

fn neg(e: Expr) -> Expr {
    // IEEE negation commutes exactly with *, / and (up to zero's sign) with a - b.
    match e {
        Expr::Num(v) => num(-v),
        Expr::Neg(a) => *a,
        Expr::Bin(op @ (BinOp::Mul | BinOp::Div), a, b) => bin(op, neg(*a), *b),
        Expr::Bin(BinOp::Sub, a, b) => sub(*b, *a),
        e => Expr::Neg(Box::new(e)),
    }
}

fn bin(op: BinOp, a: Expr, b: Expr) -> Expr {
    match op {
        BinOp::Add => add(a, b),
        BinOp::Sub => sub(a, b),
        BinOp::Mul => mul(a, b),
        BinOp::Div => div(a, b),
        BinOp::Pow => pow(a, b),
    }
}

fn raw(op: BinOp, a: Expr, b: Expr) -> Expr {
    fold(Expr::Bin(op, Box::new(a), Box::new(b)))
}

fn add(a: Expr, b: Expr) -> Expr {
    if a.is_zero() {
        return b;
    }
    if b.is_zero() {
        return a;
    }
    match negated(&b) {
        Some(nb) => sub(a, nb),
        None => raw(BinOp::Add, a, b),
    }
}

fn sub(a: Expr, b: Expr) -> Expr {
    if b.is_zero() {
        return a;
    }
    if a.is_zero() {
        return neg(b);
    }
    match negated(&b) {
        Some(nb) => add(a, nb),
        None => raw(BinOp::Sub, a, b),
    }
}

fn mul(a: Expr, b: Expr) -> Expr {
    if a.is_zero() || b.is_zero() {
        return num(0.0);
    }
    if is_num(&a, 1.0) {
        return b;
    }
    if is_num(&b, 1.0) {
        return a;
    }
    if is_num(&a, -1.0) {
        return neg(b);
    }
    match negated(&b) {
        Some(nb) => neg(mul(a, nb)),
        None => raw(BinOp::Mul, a, b),
    }
}

fn div(a: Expr, b: Expr) -> Expr {
    if a.is_zero() {
        return num(0.0);
    }
    if is_num(&b, 1.0) {
        return a;
    }
    match negated(&b) {
        Some(nb) => neg(div(a, nb)),
        None => raw(BinOp::Div, a, b),
    }
}

fn pow(a: Expr, b: Expr) -> Expr {
    if b.is_zero() {
        return num(1.0);
    }
    if is_num(&b, 1.0) {
        return a;
    }
    raw(BinOp::Pow, a, b)
}

fn call(f: Func, args: Vec<Expr>) -> Expr {
    fold(Expr::Call(f, args))
}

fn sign(a: Expr) -> Expr {
    call(Func::Sign, vec![a])
}

fn abs(a: Expr) -> Expr {
    call(Func::Abs, vec![a])
}
