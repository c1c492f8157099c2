//! Expressions tidied for display: the shorter of two printed forms, products with their
//! repeated factors collected into powers.

use lda_synth::lang::expr::{BinOp, Expr};
use lda_synth::symbolic::Atoms;
use lda_synth::Model;

/// `e` in its shorter printed form: lightly simplified ([`lda_synth::lang::diff::simplify`]) or
/// as the canonical rational function of the model's atoms (which collects `x*y*x` into
/// `x^2*y`).
pub(super) fn simplest(model: &Model, e: &Expr) -> Expr {
    let light = collect_powers(&lda_synth::lang::diff::simplify(e));
    let mut atoms = Atoms::new(model.declared_names());
    match atoms.ratfun(e).map(|r| atoms.expr(&r)) {
        Some(c) if c.to_string().len() < light.to_string().len() => c,
        _ => light,
    }
}

/// `e` with the repeated factors of each product collected into powers, for printing:
/// `q3_dot*cos(q3)*q3_dot` → `q3_dot^2*cos(q3)` (the chain rule writes such products).
fn collect_powers(e: &Expr) -> Expr {
    fn factors(e: &Expr, out: &mut Vec<Expr>) {
        match e {
            Expr::Bin(BinOp::Mul, a, b) => {
                factors(a, out);
                factors(b, out);
            }
            other => out.push(collect_powers(other)),
        }
    }
    match e {
        Expr::Bin(BinOp::Mul, ..) => {
            let mut all = Vec::new();
            factors(e, &mut all);
            let mut groups: Vec<(Expr, u32)> = Vec::new();
            for f in all {
                // Numbers stay as they are (2*2 is no power worth printing).
                match groups.iter_mut().find(|(x, _)| *x == f) {
                    Some(g) if !matches!(f, Expr::Num(_)) => g.1 += 1,
                    _ => groups.push((f, 1)),
                }
            }
            groups
                .into_iter()
                .map(|(x, k)| match k {
                    1 => x,
                    k => Expr::Bin(BinOp::Pow, Box::new(x), Box::new(Expr::Num(f64::from(k)))),
                })
                .reduce(|a, b| Expr::Bin(BinOp::Mul, Box::new(a), Box::new(b)))
                .unwrap_or(Expr::Num(1.0))
        }
        Expr::Bin(op, a, b) => Expr::Bin(
            *op,
            Box::new(collect_powers(a)),
            Box::new(collect_powers(b)),
        ),
        Expr::Neg(a) => Expr::Neg(Box::new(collect_powers(a))),
        Expr::Call(f, args) => Expr::Call(*f, args.iter().map(collect_powers).collect()),
        other => other.clone(),
    }
}
