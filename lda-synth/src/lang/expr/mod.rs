//! Arithmetic expressions used in model files, such as matrix entries
//! `-(k_vg + h)/H` or nonlinear terms `-M_cfm0*sign(a_m_dot)/J`.
//!
//! Grammar (whitespace is allowed between any two tokens):
//!
//! ```text
//! expr    = product { ("+" | "-") product } ;     left-associative
//! product = unary { ("*" | "/") unary } ;         left-associative
//! unary   = ("-" | "+") unary | power ;
//! power   = primary [ "^" unary ] ;               right-associative
//! primary = number | name | call | "(" expr ")" ;
//! call    = func "(" [ expr { "," expr } ] ")" ;
//! number  = digits [ "." [ digits ] ] [ exponent ] | "." digits [ exponent ] ;
//! exponent = ("e" | "E") [ "+" | "-" ] digits ;
//! name    = [A-Za-z_] [A-Za-z0-9_]* ;
//! ```
//!
//! `^` binds tighter than unary minus, so `-x^2` is `-(x^2)` and `2^-3` is
//! `2^(-3)`. A name followed by `(` is a function call, any other name is a
//! variable. The functions are `sin cos tan exp ln sqrt abs sign` (one
//! argument), `min max` (two or more arguments) and `sat` (`sat(x)` clamps to
//! `[-1, 1]`, `sat(x, a)` clamps to `[-|a|, |a|]`). Parse errors carry a
//! 1-based column counted in characters, not bytes. To keep recursion within
//! the stack, more than 128 nested parentheses, unary signs, exponents and
//! function calls, or expression trees deeper than 1000 (e.g. a sum of more
//! than 1000 terms) are rejected.
//!
//! [`Expr`] implements [`fmt::Display`](std::fmt::Display) in the same language with minimal
//! parentheses; re-parsing the output gives an expression that evaluates to
//! bit-identical results.
//!
//! This file holds the types; `lex` and `parse` read the text, `eval` evaluates, `display`
//! prints, `query` answers questions about a tree (its names, degree, extent, whether it is
//! zero), `build` makes trees from others and `serial` reads and writes them as serde strings.

mod build;
mod display;
mod eval;
mod lex;
mod parse;
mod query;
mod serial;
#[cfg(test)]
mod tests;

pub use build::{linear_combination, signed_sum};
pub use lex::name_column;

/// The deepest expression tree accepted by [`Expr::parse`] (long chains such
/// as `a + b + c + ...` are deep trees); this bounds the recursion of
/// evaluating, printing and dropping. Model files hold named expressions to it
/// with the named expressions they use written out.
pub const MAX_DEPTH: usize = 1000;

/// The largest [`Expr::degree`] a model expression may have: closed forms multiply entries,
/// and polynomials of unbounded degree would exhaust time and memory.
pub const MAX_DEGREE: u64 = 1024;

/// Binary operators.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BinOp {
    /// Addition `a + b`.
    Add,
    /// Subtraction `a - b`.
    Sub,
    /// Multiplication `a*b`.
    Mul,
    /// Division `a/b`.
    Div,
    /// Power `a^b` (right-associative).
    Pow,
}

/// Built-in functions.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Func {
    /// Sine (radians).
    Sin,
    /// Cosine (radians).
    Cos,
    /// Tangent (radians).
    Tan,
    /// Exponential `e^x`.
    Exp,
    /// Natural logarithm (NaN for negative arguments).
    Ln,
    /// Square root (NaN for negative arguments).
    Sqrt,
    /// Absolute value.
    Abs,
    /// Sign: -1, 0 or 1 (`sign(0) = 0`).
    Sign,
    /// Minimum of two or more arguments.
    Min,
    /// Maximum of two or more arguments.
    Max,
    /// Saturation: `sat(x)` clamps to `[-1, 1]`, `sat(x, a)` to `[-|a|, |a|]`.
    Sat,
}

impl Func {
    /// Every built-in function.
    pub const ALL: [Func; 11] = [
        Func::Sin,
        Func::Cos,
        Func::Tan,
        Func::Exp,
        Func::Ln,
        Func::Sqrt,
        Func::Abs,
        Func::Sign,
        Func::Min,
        Func::Max,
        Func::Sat,
    ];

    /// The name used in expressions, e.g. `"sin"`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Func::Sin => "sin",
            Func::Cos => "cos",
            Func::Tan => "tan",
            Func::Exp => "exp",
            Func::Ln => "ln",
            Func::Sqrt => "sqrt",
            Func::Abs => "abs",
            Func::Sign => "sign",
            Func::Min => "min",
            Func::Max => "max",
            Func::Sat => "sat",
        }
    }

    /// The function with exactly this name, if any.
    #[must_use]
    pub fn from_name(s: &str) -> Option<Func> {
        Func::ALL.into_iter().find(|f| f.name() == s)
    }
}

/// Expression tree.
#[derive(Debug, Clone, PartialEq)]
pub enum Expr {
    /// A number literal.
    Num(f64),
    /// A variable name.
    Name(String),
    /// Unary minus.
    Neg(Box<Expr>),
    /// A binary operation.
    Bin(BinOp, Box<Expr>, Box<Expr>),
    /// A call of a built-in function (with a valid number of arguments when parsed).
    Call(Func, Vec<Expr>),
}

/// A parse error at a 1-based character column.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("column {column}: {message}")]
pub struct ParseError {
    /// 1-based column, counted in characters (one past the end for errors at the end).
    pub column: usize,
    /// What went wrong.
    pub message: String,
}

impl ParseError {
    fn new(column: usize, message: impl Into<String>) -> Self {
        ParseError {
            column,
            message: message.into(),
        }
    }
}

/// An evaluation error.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EvalError {
    /// The lookup gave no value for this name.
    #[error("unknown name `{0}`")]
    UnknownName(String),
}
