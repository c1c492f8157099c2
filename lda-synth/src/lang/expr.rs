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
//! [`Expr`] implements [`fmt::Display`] in the same language with minimal
//! parentheses; re-parsing the output gives an expression that evaluates to
//! bit-identical results.

use lda_kernel::math;
use std::collections::BTreeSet;
use std::fmt;

/// The deepest nesting of parentheses, unary signs, exponents and function
/// arguments accepted by [`Expr::parse`]; this bounds the parser's recursion.
const MAX_NESTING: usize = 128;

/// The deepest expression tree accepted by [`Expr::parse`] (long chains such
/// as `a + b + c + ...` are deep trees); this bounds the recursion of
/// evaluating, printing and dropping. Model files hold named expressions to it
/// with the named expressions they use written out.
pub const MAX_DEPTH: usize = 1000;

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

/// Printing precedences: a higher value binds tighter.
const PREC_SUM: u8 = 1;
const PREC_PRODUCT: u8 = 2;
const PREC_NEG: u8 = 3;
const PREC_POW: u8 = 4;
const PREC_ATOM: u8 = 5;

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

    /// An error message if `n` arguments are not accepted.
    fn arity_error(self, n: usize) -> Option<String> {
        let (expected, ok) = match self {
            Func::Min | Func::Max => ("2 or more arguments", n >= 2),
            Func::Sat => ("1 or 2 arguments", n == 1 || n == 2),
            _ => ("1 argument", n == 1),
        };
        let name = self.name();
        (!ok).then(|| format!("function `{name}` takes {expected}, got {n}"))
    }
}

/// Folds `args` with `pick`, giving NaN for no arguments or any NaN argument.
fn extremum(args: &[f64], pick: fn(f64, f64) -> f64) -> f64 {
    if args.iter().any(|a| a.is_nan()) {
        return f64::NAN;
    }
    args.iter().copied().reduce(pick).unwrap_or(f64::NAN)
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

impl Expr {
    /// Parses an expression (see the module documentation for the grammar).
    ///
    /// # Errors
    ///
    /// A [`ParseError`] with the 1-based character column of the first problem.
    pub fn parse(src: &str) -> Result<Expr, ParseError> {
        let mut parser = Parser::new(src)?;
        if parser.tokens.is_empty() {
            return Err(ParseError::new(1, "empty expression"));
        }
        let (expr, _depth) = parser.sum()?;
        parser.finish()?;
        Ok(expr)
    }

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

    /// The names this expression uses directly (not function names).
    #[must_use]
    pub fn names(&self) -> BTreeSet<String> {
        let mut names = BTreeSet::new();
        self.for_each_name(&mut |n| {
            names.insert(n.to_string());
        });
        names
    }

    /// Visits each name occurrence, left to right (repeated names are visited repeatedly).
    pub fn for_each_name(&self, f: &mut dyn FnMut(&str)) {
        match self {
            Expr::Num(_) => {}
            Expr::Name(n) => f(n),
            Expr::Neg(e) => e.for_each_name(f),
            Expr::Bin(_, l, r) => {
                l.for_each_name(f);
                r.for_each_name(f);
            }
            Expr::Call(_, args) => args.iter().for_each(|a| a.for_each_name(f)),
        }
    }

    /// True for the literal number 0 only (`Num(0.0)` or `Num(-0.0)`); no
    /// simplification is done, so `-0` or `0*x` are not zero.
    #[must_use]
    pub fn is_zero(&self) -> bool {
        matches!(self, Expr::Num(v) if *v == 0.0)
    }

    /// True where this expression is 0 for every value of its names (where it is defined),
    /// the names for which `zero_name` is true counting as 0. The test is sound, not complete:
    /// it follows `0*x`, `0/x`, `x^2` of a zero, `-0`, `x - x`, `x + -x`, `sin`, `tan`, `sqrt`,
    /// `abs`, `sign` and `sat` of a zero, `min`/`max` of zeros, but does not expand products
    /// (`x*y - y*x` is not found).
    #[must_use]
    pub fn is_identically_zero(&self, zero_name: &dyn Fn(&str) -> bool) -> bool {
        let zero = |e: &Expr| e.is_identically_zero(zero_name);
        match self {
            Expr::Num(v) => *v == 0.0,
            Expr::Name(n) => zero_name(n),
            Expr::Neg(a) => zero(a),
            Expr::Bin(BinOp::Add, a, b) => {
                (zero(a) && zero(b)) || **a == Expr::Neg(b.clone()) || Expr::Neg(a.clone()) == **b
            }
            Expr::Bin(BinOp::Sub, a, b) => a == b || (zero(a) && zero(b)),
            Expr::Bin(BinOp::Mul, a, b) => zero(a) || zero(b),
            Expr::Bin(BinOp::Div, a, _) => zero(a),
            Expr::Bin(BinOp::Pow, a, b) => zero(a) && matches!(**b, Expr::Num(k) if k > 0.0),
            Expr::Call(Func::Min | Func::Max, args) => args.iter().all(zero),
            Expr::Call(Func::Sat, args) => args.iter().any(zero),
            Expr::Call(Func::Sin | Func::Tan | Func::Sqrt | Func::Abs | Func::Sign, args) => {
                args.iter().all(zero)
            }
            Expr::Call(..) => false,
        }
    }

    /// The depth and the number of nodes of this tree once names are written out:
    /// `name(n)` gives the (depth, size) of the tree that stands for `n`, `None` for a
    /// leaf (1, 1). Sizes saturate; depths are those [`Expr::parse`] counts.
    #[must_use]
    pub fn extent(&self, name: &dyn Fn(&str) -> Option<(usize, usize)>) -> (usize, usize) {
        let node = |children: &mut dyn Iterator<Item = &Expr>| {
            children.fold((1, 1), |(d, s): (usize, usize), c| {
                let (cd, cs) = c.extent(name);
                (d.max(cd + 1), s.saturating_add(cs))
            })
        };
        match self {
            Expr::Num(_) => (1, 1),
            Expr::Name(n) => name(n).unwrap_or((1, 1)),
            Expr::Neg(a) => node(&mut std::iter::once(&**a)),
            Expr::Bin(_, a, b) => node(&mut [&**a, &**b].into_iter()),
            Expr::Call(_, args) => node(&mut args.iter()),
        }
    }

    /// Replaces names by expressions (names for which `map` gives `None` stay).
    #[must_use]
    pub fn substitute(&self, map: &dyn Fn(&str) -> Option<Expr>) -> Expr {
        match self {
            Expr::Num(v) => Expr::Num(*v),
            Expr::Name(n) => map(n).unwrap_or_else(|| Expr::Name(n.clone())),
            Expr::Neg(e) => Expr::Neg(Box::new(e.substitute(map))),
            Expr::Bin(op, l, r) => Expr::Bin(
                *op,
                Box::new(l.substitute(map)),
                Box::new(r.substitute(map)),
            ),
            Expr::Call(func, args) => {
                Expr::Call(*func, args.iter().map(|a| a.substitute(map)).collect())
            }
        }
    }

    /// The integer `k` if this is the literal exponent of a power that closed forms expand
    /// as a product: an integer with |k| ≤ 64, possibly negated (`x^2`, `H^-1`).
    #[must_use]
    pub fn small_integer(&self) -> Option<i32> {
        let v = match self {
            Expr::Num(x) => *x,
            Expr::Neg(a) => match a.as_ref() {
                Expr::Num(x) => -x,
                _ => return None,
            },
            _ => return None,
        };
        (v.fract() == 0.0 && v.abs() <= 64.0).then_some(v as i32)
    }

    /// The degree of this expression as a rational function of its names and opaque
    /// subterms (function calls, powers that are not [`Expr::small_integer`]): the sum of
    /// numerator and denominator degrees, saturating. Closed forms bound it
    /// ([`MAX_DEGREE`]).
    #[must_use]
    pub fn degree(&self) -> u64 {
        match self {
            Expr::Num(_) => 0,
            Expr::Name(_) | Expr::Call(..) => 1,
            Expr::Neg(a) => a.degree(),
            Expr::Bin(BinOp::Add | BinOp::Sub, a, b) => a.degree().max(b.degree()),
            Expr::Bin(BinOp::Mul | BinOp::Div, a, b) => a.degree().saturating_add(b.degree()),
            Expr::Bin(BinOp::Pow, a, b) => match b.small_integer() {
                Some(k) => a.degree().saturating_mul(u64::from(k.unsigned_abs())),
                None => 1,
            },
        }
    }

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

/// The first 1-based column (in characters) at which the whole name `name`
/// occurs in `src`, for error messages. Only complete names match: `h` is not
/// found inside `H_h`, `hx` or the number `1e5` (for `e`). Characters that
/// are not valid in expressions are skipped.
#[must_use]
pub fn name_column(src: &str, name: &str) -> Option<usize> {
    let mut lexer = Lexer::new(src);
    loop {
        // Every call consumes at least one character unless at the end, so this terminates.
        match lexer.next_token() {
            Ok(Token { tok: Tok::End, .. }) => return None,
            Ok(Token {
                tok: Tok::Name(n),
                col,
            }) if n == name => return Some(col),
            _ => {}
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
    // `{:?}` is Rust's shortest round-trip form: `1.0`, `0.1`, `1e-20`.
    let text = format!("{v:?}");
    f.write_str(text.strip_suffix(".0").unwrap_or(&text))
}

// ---------------------------------------------------------------------------
// Tokenizer

#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Num(f64),
    Name(String),
    /// One of `+ - * / ^`.
    Op(char),
    LParen,
    RParen,
    Comma,
    End,
}

impl Tok {
    fn describe(&self) -> String {
        match self {
            Tok::Num(_) => "a number".to_string(),
            Tok::Name(n) => format!("name `{n}`"),
            Tok::Op(c) => format!("`{c}`"),
            Tok::LParen => "`(`".to_string(),
            Tok::RParen => "`)`".to_string(),
            Tok::Comma => "`,`".to_string(),
            Tok::End => "end of input".to_string(),
        }
    }
}

#[derive(Debug, Clone)]
struct Token {
    tok: Tok,
    /// 1-based character column of the token's first character.
    col: usize,
}

struct Lexer {
    chars: Vec<char>,
    pos: usize,
}

fn is_name_start(c: char) -> bool {
    c.is_ascii_alphabetic() || c == '_'
}

fn is_name_char(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_'
}

impl Lexer {
    fn new(src: &str) -> Self {
        Lexer {
            chars: src.chars().collect(),
            pos: 0,
        }
    }

    fn peek_at(&self, k: usize) -> Option<char> {
        self.chars.get(self.pos + k).copied()
    }

    fn take_while(&mut self, pred: impl Fn(char) -> bool) -> String {
        let mut text = String::new();
        while let Some(c) = self.peek_at(0).filter(|&c| pred(c)) {
            text.push(c);
            self.pos += 1;
        }
        text
    }

    /// The next token; an `Err` always consumes at least one character.
    fn next_token(&mut self) -> Result<Token, ParseError> {
        self.take_while(char::is_whitespace);
        let col = self.pos + 1;
        let Some(c) = self.peek_at(0) else {
            return Ok(Token { tok: Tok::End, col });
        };
        let starts_number =
            c.is_ascii_digit() || (c == '.' && self.peek_at(1).is_some_and(|d| d.is_ascii_digit()));
        let tok = if starts_number {
            self.number(col)?
        } else if is_name_start(c) {
            Tok::Name(self.take_while(is_name_char))
        } else {
            self.pos += 1;
            match c {
                '+' | '-' | '*' | '/' | '^' => Tok::Op(c),
                '(' => Tok::LParen,
                ')' => Tok::RParen,
                ',' => Tok::Comma,
                _ => return Err(ParseError::new(col, format!("unexpected character `{c}`"))),
            }
        };
        Ok(Token { tok, col })
    }

    /// Scans a number starting at column `col`.
    fn number(&mut self, col: usize) -> Result<Tok, ParseError> {
        let digits = |c: char| c.is_ascii_digit();
        let mut text = self.take_while(digits);
        if self.peek_at(0) == Some('.') {
            self.pos += 1;
            text.push('.');
            text += &self.take_while(digits);
        }
        let mut well_formed = true;
        if let Some(e @ ('e' | 'E')) = self.peek_at(0) {
            self.pos += 1;
            text.push(e);
            if let Some(sign @ ('+' | '-')) = self.peek_at(0) {
                self.pos += 1;
                text.push(sign);
            }
            let exponent = self.take_while(digits);
            well_formed = !exponent.is_empty();
            text += &exponent;
        }
        // A number glued to more name characters or dots, e.g. `1.2.3` or `2x`.
        let rest = self.take_while(|c| is_name_char(c) || c == '.');
        well_formed &= rest.is_empty();
        text += &rest;
        match text.parse::<f64>() {
            Ok(v) if well_formed && v.is_finite() => Ok(Tok::Num(v)),
            Ok(_) if well_formed => Err(ParseError::new(
                col,
                format!("number `{text}` is out of range"),
            )),
            _ => Err(ParseError::new(col, format!("malformed number `{text}`"))),
        }
    }
}

// ---------------------------------------------------------------------------
// Parser

/// A parsed subexpression and the depth of its tree.
type Parsed = Result<(Expr, usize), ParseError>;

/// Checks the depth of a new tree node whose operator is at column `col`.
fn tree_depth(col: usize, depth: usize) -> Result<usize, ParseError> {
    if depth > MAX_DEPTH {
        return Err(ParseError::new(
            col,
            format!("expression is too deep (more than {MAX_DEPTH} nested operations)"),
        ));
    }
    Ok(depth)
}

struct Parser {
    tokens: Vec<Token>,
    end: Token,
    pos: usize,
    /// Number of active `unary` calls (every recursion passes through `unary`).
    nesting: usize,
}

impl Parser {
    fn new(src: &str) -> Result<Self, ParseError> {
        let mut lexer = Lexer::new(src);
        let mut tokens = Vec::new();
        loop {
            let token = lexer.next_token()?;
            if token.tok == Tok::End {
                return Ok(Parser {
                    tokens,
                    end: token,
                    pos: 0,
                    nesting: 0,
                });
            }
            tokens.push(token);
        }
    }

    fn peek(&self) -> &Token {
        self.tokens.get(self.pos).unwrap_or(&self.end)
    }

    fn advance(&mut self) {
        self.pos += 1;
    }

    fn found_error<T>(&self, expected: &str) -> Result<T, ParseError> {
        let token = self.peek();
        let found = token.tok.describe();
        Err(ParseError::new(
            token.col,
            format!("{expected}, found {found}"),
        ))
    }

    /// Checks that all tokens were consumed.
    fn finish(&self) -> Result<(), ParseError> {
        match self.peek().tok {
            Tok::End => Ok(()),
            Tok::RParen => Err(ParseError::new(
                self.peek().col,
                "unexpected `)` without a matching `(`",
            )),
            _ => self.found_error("expected an operator"),
        }
    }

    /// Left-associative chain of `operand`s joined by the operators in `ops`.
    fn chain(&mut self, ops: &[(char, BinOp)], operand: fn(&mut Self) -> Parsed) -> Parsed {
        let (mut lhs, mut depth) = operand(self)?;
        loop {
            let token = self.peek();
            let col = token.col;
            let Some(op) = ops
                .iter()
                .find(|(c, _)| token.tok == Tok::Op(*c))
                .map(|&(_, op)| op)
            else {
                return Ok((lhs, depth));
            };
            self.advance();
            let (rhs, rhs_depth) = operand(self)?;
            depth = tree_depth(col, depth.max(rhs_depth) + 1)?;
            lhs = Expr::Bin(op, Box::new(lhs), Box::new(rhs));
        }
    }

    fn sum(&mut self) -> Parsed {
        self.chain(&[('+', BinOp::Add), ('-', BinOp::Sub)], Self::product)
    }

    fn product(&mut self) -> Parsed {
        self.chain(&[('*', BinOp::Mul), ('/', BinOp::Div)], Self::unary)
    }

    /// Every recursion of the parser passes through here, so this is where
    /// `nesting` is limited. An error aborts the whole parse, so `nesting`
    /// needs restoring only on success.
    fn unary(&mut self) -> Parsed {
        let col = self.peek().col;
        self.nesting += 1;
        if self.nesting > MAX_NESTING {
            return Err(ParseError::new(
                col,
                format!("expression is nested too deeply (more than {MAX_NESTING} levels)"),
            ));
        }
        let parsed = match self.peek().tok {
            Tok::Op('-') => {
                self.advance();
                let (operand, depth) = self.unary()?;
                (Expr::Neg(Box::new(operand)), tree_depth(col, depth + 1)?)
            }
            Tok::Op('+') => {
                self.advance();
                self.unary()?
            }
            _ => self.power()?,
        };
        self.nesting -= 1;
        Ok(parsed)
    }

    fn power(&mut self) -> Parsed {
        let (base, base_depth) = self.primary()?;
        let col = self.peek().col;
        if self.peek().tok != Tok::Op('^') {
            return Ok((base, base_depth));
        }
        self.advance();
        let (exponent, exp_depth) = self.unary()?;
        let depth = tree_depth(col, base_depth.max(exp_depth) + 1)?;
        Ok((
            Expr::Bin(BinOp::Pow, Box::new(base), Box::new(exponent)),
            depth,
        ))
    }

    fn primary(&mut self) -> Parsed {
        let Token { tok, col } = self.peek().clone();
        match tok {
            Tok::Num(v) => {
                self.advance();
                Ok((Expr::Num(v), 1))
            }
            Tok::Name(name) => {
                self.advance();
                if self.peek().tok == Tok::LParen {
                    self.call(&name, col)
                } else {
                    Ok((Expr::Name(name), 1))
                }
            }
            Tok::LParen => {
                self.advance();
                let inner = self.sum()?;
                self.close(col, "expected an operator or `)`")?;
                Ok(inner)
            }
            _ => self.found_error("expected a number, name or `(`"),
        }
    }

    /// Consumes the `)` matching the `(` at column `open`.
    fn close(&mut self, open: usize, expected: &str) -> Result<(), ParseError> {
        match self.peek().tok {
            Tok::RParen => {
                self.advance();
                Ok(())
            }
            Tok::End => Err(ParseError::new(
                self.end.col,
                format!("unclosed `(` opened at column {open}"),
            )),
            _ => self.found_error(expected),
        }
    }

    /// Parses the arguments of a call of `name` (at column `col`); the
    /// current token is the `(`.
    fn call(&mut self, name: &str, col: usize) -> Parsed {
        let Some(func) = Func::from_name(name) else {
            let known: Vec<&str> = Func::ALL.iter().map(|f| f.name()).collect();
            let message = format!("unknown function `{name}`; known: {}", known.join(", "));
            return Err(ParseError::new(col, message));
        };
        let open = self.peek().col;
        self.advance();
        let mut args = Vec::new();
        let mut depth = 0;
        if self.peek().tok != Tok::RParen {
            loop {
                let (arg, arg_depth) = self.sum()?;
                args.push(arg);
                depth = depth.max(arg_depth);
                if self.peek().tok != Tok::Comma {
                    break;
                }
                self.advance();
            }
        }
        self.close(open, "expected an operator, `,` or `)`")?;
        if let Some(message) = func.arity_error(args.len()) {
            return Err(ParseError::new(col, message));
        }
        let depth = tree_depth(col, depth + 1)?;
        Ok((Expr::Call(func, args), depth))
    }
}

/// The largest [`Expr::degree`] a model expression may have: closed forms multiply entries,
/// and polynomials of unbounded degree would exhaust time and memory.
pub const MAX_DEGREE: u64 = 1024;

impl serde::Serialize for Expr {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> serde::Deserialize<'de> for Expr {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Expr, D::Error> {
        let text = String::deserialize(d)?;
        Expr::parse(&text).map_err(serde::de::Error::custom)
    }
}

/// Σ coefficient · term over the nonzero coefficients (0 when there are none): unit
/// coefficients are left out and negative ones subtracted.
pub fn linear_combination(terms: impl IntoIterator<Item = (f64, Expr)>) -> Expr {
    signed_sum(terms.into_iter().filter(|(c, _)| *c != 0.0).map(|(c, e)| {
        let mag = c.abs();
        (c < 0.0, (mag != 1.0).then_some(Expr::Num(mag)), e)
    }))
}

/// Σ ± cᵢ·eᵢ as one expression: each item is (negative, coefficient or `None` for 1, term);
/// negative items are subtracted (the first is negated); 0 when there are none.
pub fn signed_sum(terms: impl IntoIterator<Item = (bool, Option<Expr>, Expr)>) -> Expr {
    let mut out: Option<Expr> = None;
    for (negative, coef, e) in terms {
        let term = match coef {
            None => e,
            Some(c) => Expr::Bin(BinOp::Mul, Box::new(c), Box::new(e)),
        };
        out = Some(match (out, negative) {
            (None, false) => term,
            (None, true) => Expr::Neg(Box::new(term)),
            (Some(acc), false) => Expr::Bin(BinOp::Add, Box::new(acc), Box::new(term)),
            (Some(acc), true) => Expr::Bin(BinOp::Sub, Box::new(acc), Box::new(term)),
        });
    }
    out.unwrap_or(Expr::Num(0.0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::collections::BTreeMap;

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
}
