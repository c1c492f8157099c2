//! Evaluation of expressions: the operators in IEEE arithmetic, the built-in functions by
//! `lda_kernel::math`.

use super::{BinOp, EvalError, Expr, Func};
use lda_kernel::math;

impl BinOp {
    fn apply(self, a: f64, b: f64) -> f64 {
        match self {
            BinOp::Add => a + b,
            BinOp::Sub => a - b,
            BinOp::Mul => a * b,
            BinOp::Div => a / b,
            BinOp::Pow => math::powr(a, b),
        }
    }
}

impl Func {
    /// Applies the function. The caller guarantees a valid number of
    /// arguments; missing arguments give NaN rather than a panic. `min` and
    /// `max` return NaN if any argument is NaN.
    #[must_use]
    pub fn apply(self, args: &[f64]) -> f64 {
        let x = args.first().copied().unwrap_or(f64::NAN);
        match self {
            Func::Sin => math::sin(x),
            Func::Cos => math::cos(x),
            Func::Tan => math::tan(x),
            Func::Exp => math::exp(x),
            Func::Ln => math::ln(x),
            Func::Sqrt => math::sqrt(x),
            Func::Abs => x.abs(),
            Func::Sign => math::sign(x),
            Func::Min => extremum(args, f64::min),
            Func::Max => extremum(args, f64::max),
            Func::Sat => math::sat(x, args.get(1).copied().unwrap_or(1.0)),
        }
    }
}

/// Folds `args` with `pick`, giving NaN for no arguments or any NaN argument.
fn extremum(args: &[f64], pick: fn(f64, f64) -> f64) -> f64 {
    if args.iter().any(|a| a.is_nan()) {
        return f64::NAN;
    }
    args.iter().copied().reduce(pick).unwrap_or(f64::NAN)
}

impl Expr {
    /// Evaluates with values supplied by `lookup` (`None` = unknown name ->
    /// `Err`). Arithmetic follows IEEE rules: `1/0` is infinite, `ln(-1)` NaN.
    ///
    /// # Errors
    ///
    /// [`EvalError::UnknownName`] for the first name `lookup` does not know.
    pub fn eval(&self, lookup: &dyn Fn(&str) -> Option<f64>) -> Result<f64, EvalError> {
        Ok(match self {
            Expr::Num(v) => *v,
            Expr::Name(n) => lookup(n).ok_or_else(|| EvalError::UnknownName(n.clone()))?,
            Expr::Neg(e) => -e.eval(lookup)?,
            Expr::Bin(op, l, r) => op.apply(l.eval(lookup)?, r.eval(lookup)?),
            Expr::Call(func, args) => {
                let values = args
                    .iter()
                    .map(|a| a.eval(lookup))
                    .collect::<Result<Vec<_>, _>>()?;
                func.apply(&values)
            }
        })
    }
}
