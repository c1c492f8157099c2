//! The grammar side of the fuzzer: a choice sequence that generators draw from, and the
//! expression grammar of `models/README.md` as tokens.
//!
//! Generators take their decisions from a `Vec<u32>` that proptest generates and shrinks
//! (Hypothesis' idea): 0 is always the simplest decision and an exhausted sequence gives 0,
//! so shrinking the sequence (shorter, smaller numbers) shrinks the generated input too.

use std::collections::BTreeSet;

/// Decisions for a generator, read one at a time.
pub struct Choices<'a> {
    data: &'a [u32],
    pos: usize,
}

impl<'a> Choices<'a> {
    /// Decisions from `data` (zeros once it is used up).
    pub fn new(data: &'a [u32]) -> Self {
        Choices { data, pos: 0 }
    }

    /// A number in `0..n` (0 for `n == 0`).
    pub fn below(&mut self, n: usize) -> usize {
        let raw = self.data.get(self.pos).copied().unwrap_or(0);
        self.pos += 1;
        if n == 0 {
            0
        } else {
            raw as usize % n
        }
    }

    /// A number in `lo..=hi`.
    pub fn range(&mut self, lo: usize, hi: usize) -> usize {
        lo + self.below(hi.saturating_sub(lo) + 1)
    }

    /// True with about `percent` % probability; false for the simplest (zero) decision.
    pub fn chance(&mut self, percent: usize) -> bool {
        self.below(100) >= 100 - percent.min(100)
    }

    /// One of `items` (which must not be empty).
    pub fn pick<'b, T>(&mut self, items: &'b [T]) -> &'b T {
        &items[self.below(items.len())]
    }

    /// A float in `[lo, hi]` on a grid of 1000 steps.
    pub fn float(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.below(1001) as f64 / 1000.0
    }
}

/// What an expression may contain.
pub struct Vocab<'a> {
    /// Names it may use.
    pub names: &'a [String],
    /// Names of quantities known to be > 0 (divisors, logarithms); may be empty.
    pub positive: &'a [String],
    /// Every operator and function with any arguments (the parser's target), or only forms
    /// that stay finite on finite values (model entries, which are evaluated).
    pub full: bool,
}

/// An expression as tokens, with the names it uses.
#[derive(Debug, Clone, Default)]
pub struct Tokens {
    /// The tokens in order.
    pub tokens: Vec<String>,
    /// The variable names among them.
    pub names: BTreeSet<String>,
}

impl Tokens {
    fn push(&mut self, t: impl Into<String>) {
        self.tokens.push(t.into());
    }

    fn append(&mut self, other: Tokens) {
        self.tokens.extend(other.tokens);
        self.names.extend(other.names);
    }

    /// The text, with a space between two tokens where `c` says so.
    pub fn render(&self, c: &mut Choices) -> String {
        let mut text = String::new();
        for (i, t) in self.tokens.iter().enumerate() {
            if i > 0 && c.chance(40) {
                text.push_str(if c.chance(10) { "\t " } else { " " });
            }
            text.push_str(t);
        }
        text
    }
}

/// Functions of one argument.
const UNARY: [&str; 8] = ["sin", "cos", "tan", "exp", "ln", "sqrt", "abs", "sign"];

/// A well-formed expression of at most `depth` levels.
pub fn expression(c: &mut Choices, v: &Vocab, depth: usize) -> Tokens {
    if depth == 0 || c.below(3) == 0 {
        return leaf(c, v);
    }
    let d = depth - 1;
    let mut t = Tokens::default();
    match c.below(6) {
        0 => {
            t.push("-");
            t.append(expression(c, v, d));
        }
        1 | 2 => {
            t.append(expression(c, v, d));
            binary_tail(c, v, d, &mut t);
        }
        3 => {
            t.push("(");
            t.append(expression(c, v, d));
            t.push(")");
        }
        4 => t.append(call(c, v, d)),
        _ => {
            t.push("+");
            t.append(expression(c, v, d));
        }
    }
    t
}

/// An operator and its right operand; finite vocabularies divide by positive quantities only
/// and raise to small integer powers only.
fn binary_tail(c: &mut Choices, v: &Vocab, d: usize, t: &mut Tokens) {
    let op = *c.pick(&["+", "-", "*", "/", "^"]);
    t.push(op);
    let rhs = match (op, v.full) {
        ("/", false) => positive(c, v),
        ("^", false) => {
            let mut k = Tokens::default();
            k.push(*c.pick(&["2", "3", "1", "0"]));
            k
        }
        _ => expression(c, v, d),
    };
    t.append(rhs);
}

/// A call of a built-in function with the right number of arguments.
fn call(c: &mut Choices, v: &Vocab, d: usize) -> Tokens {
    let (name, args) = match c.below(4) {
        0 => (*c.pick(&UNARY), 1),
        1 => (*c.pick(&["min", "max"]), c.range(2, 4)),
        2 => ("sat", c.range(1, 2)),
        _ => (*c.pick(&["sin", "cos", "abs"]), 1),
    };
    let mut t = Tokens::default();
    t.push(name);
    t.push("(");
    let finite_only = !v.full && matches!(name, "exp" | "ln" | "sqrt" | "tan");
    for i in 0..args {
        if i > 0 {
            t.push(",");
        }
        t.append(argument(c, v, d, name, finite_only));
    }
    t.push(")");
    t
}

/// An argument that keeps `exp`, `ln`, `sqrt` and `tan` finite where that is asked for.
fn argument(c: &mut Choices, v: &Vocab, d: usize, func: &str, finite_only: bool) -> Tokens {
    if !finite_only {
        return expression(c, v, d);
    }
    match func {
        "ln" | "sqrt" => positive(c, v),
        // |tan| and exp stay finite on arguments in [-1, 1].
        _ => {
            let mut t = Tokens::default();
            t.push("sat");
            t.push("(");
            t.append(expression(c, v, d));
            t.push(")");
            t
        }
    }
}

/// A number or a name.
fn leaf(c: &mut Choices, v: &Vocab) -> Tokens {
    let mut t = Tokens::default();
    if !v.names.is_empty() && c.chance(50) {
        let name = c.pick(v.names).clone();
        t.names.insert(name.clone());
        t.push(name);
    } else {
        t.push(number(c));
    }
    t
}

/// A quantity > 0: a positive name or a positive number.
fn positive(c: &mut Choices, v: &Vocab) -> Tokens {
    let mut t = Tokens::default();
    if !v.positive.is_empty() && c.chance(50) {
        let name = c.pick(v.positive).clone();
        t.names.insert(name.clone());
        t.push(name);
    } else {
        t.push(format!("{}", c.range(1, 9)));
    }
    t
}

/// A number literal in one of the forms of the grammar, finite and ≥ 0 (a sign is unary).
pub fn number(c: &mut Choices) -> String {
    let int = c.range(0, 99);
    let frac = c.range(0, 999);
    let exp = c.range(0, 12) as i64 - 6;
    match c.below(7) {
        0 => int.to_string(),
        1 => format!("{int}.{frac}"),
        2 => format!("{int}."),
        3 => format!(".{frac}"),
        4 => format!("{int}e{exp}"),
        5 => format!("{int}.{frac}E+{}", exp.abs()),
        _ => format!("{:03}", int),
    }
}

/// An identifier: `[A-Za-z_][A-Za-z0-9_]*`, made unique by `index`.
pub fn identifier(c: &mut Choices, prefix: &str, index: usize) -> String {
    let suffix = *c.pick(&["", "_dot", "_", "A", "_9z", "__"]);
    format!("{prefix}{index}{suffix}")
}

/// Free text for descriptions and notes: ASCII, JSON escapes and non-ASCII characters.
pub fn prose(c: &mut Choices) -> String {
    let words = [
        "speed",
        "Ω",
        "N·m",
        "\"quoted\"",
        "back\\slash",
        "tab\there",
        "ünïcödé",
        "∫r dt",
        "😀",
        "\u{0}",
        "line\nbreak",
        "",
    ];
    (0..c.range(0, 4))
        .map(|_| *c.pick(&words))
        .collect::<Vec<_>>()
        .join(" ")
}
