//! Printing of expressions in their own language with minimal parentheses, numbers in the
//! shortest form that reads back to the same bits.

use super::{BinOp, Expr};
use std::fmt;

/// Printing precedences: a higher value binds tighter.
const PREC_SUM: u8 = 1;
const PREC_PRODUCT: u8 = 2;
const PREC_NEG: u8 = 3;
const PREC_POW: u8 = 4;
const PREC_ATOM: u8 = 5;

impl BinOp {
    fn symbol(self) -> &'static str {
        match self {
            BinOp::Add => " + ",
            BinOp::Sub => " - ",
            BinOp::Mul => "*",
            BinOp::Div => "/",
            BinOp::Pow => "^",
        }
    }

    fn prec(self) -> u8 {
        match self {
            BinOp::Add | BinOp::Sub => PREC_SUM,
            BinOp::Mul | BinOp::Div => PREC_PRODUCT,
            BinOp::Pow => PREC_POW,
        }
    }

    /// Minimal precedences of the (left, right) operands that print without
    /// parentheses. A unary minus may start any right operand (`x - -2`,
    /// `a*-b`, `2^-3`), as in the grammar.
    fn operand_precs(self) -> (u8, u8) {
        match self {
            BinOp::Add | BinOp::Sub => (PREC_SUM, PREC_PRODUCT),
            BinOp::Mul | BinOp::Div => (PREC_PRODUCT, PREC_NEG),
            BinOp::Pow => (PREC_ATOM, PREC_NEG),
        }
    }
}

impl Expr {
    /// Printing precedence of this node (see the `PREC_*` constants).
    fn prec(&self) -> u8 {
        match self {
            Expr::Bin(op, ..) => op.prec(),
            Expr::Neg(_) => PREC_NEG,
            Expr::Num(v) if v.is_finite() && v.is_sign_negative() => PREC_NEG,
            _ => PREC_ATOM,
        }
    }
}

impl fmt::Display for Expr {
    /// Prints in the expression language with minimal parentheses, e.g.
    /// `-(k_vg + h)/H`, `x - -2`, `2^-3`, `(-x)^2`, `(a^b)^c`, `a^b^c`. The
    /// output is also valid Python/SymPy syntax once `^` is read as `**`.
    /// Numbers use the shortest representation that round-trips (`1`, `0.1`,
    /// `1e-20`); non-finite numbers print as `(1/0)`, `(-1/0)` and `(0/0)`.
    /// Parsing the output gives the same tree, except that negative literals
    /// come back as `Neg` of a positive literal (same value, same bits).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Expr::Num(v) => write_num(f, *v),
            Expr::Name(n) => f.write_str(n),
            Expr::Neg(e) => {
                f.write_str("-")?;
                write_operand(f, e, e.prec() < PREC_NEG)
            }
            Expr::Bin(op, l, r) => {
                let (left_min, right_min) = op.operand_precs();
                write_operand(f, l, l.prec() < left_min)?;
                f.write_str(op.symbol())?;
                write_operand(f, r, r.prec() < right_min)
            }
            Expr::Call(func, args) => {
                write!(f, "{}(", func.name())?;
                for (i, arg) in args.iter().enumerate() {
                    if i > 0 {
                        f.write_str(", ")?;
                    }
                    write!(f, "{arg}")?;
                }
                f.write_str(")")
            }
        }
    }
}

fn write_operand(f: &mut fmt::Formatter<'_>, e: &Expr, parens: bool) -> fmt::Result {
    if parens {
        write!(f, "({e})")
    } else {
        write!(f, "{e}")
    }
}

fn write_num(f: &mut fmt::Formatter<'_>, v: f64) -> fmt::Result {
    if v.is_nan() {
        return f.write_str("(0/0)");
    }
    if v.is_infinite() {
        return f.write_str(if v > 0.0 { "(1/0)" } else { "(-1/0)" });
    }
    // Whole numbers (most entries of a large model's matrices are 0) print as the integer
    // `{:?}` would give, without its allocation; -0 keeps its sign.
    if v == 0.0 && v.is_sign_positive() {
        return f.write_str("0");
    }
    if v == v.trunc() && v.abs() < 1e15 && !(v == 0.0 && v.is_sign_negative()) {
        return write!(f, "{}", v as i64);
    }
    // `{:?}` is Rust's shortest round-trip form: `1.0`, `0.1`, `1e-20`.
    let text = format!("{v:?}");
    f.write_str(text.strip_suffix(".0").unwrap_or(&text))
}
