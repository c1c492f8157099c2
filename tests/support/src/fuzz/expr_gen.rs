//! Expressions for `Expr::parse`: well-formed ones from the grammar of `lda_synth::lang::expr`
//! (every operator and function, random names and spacing), and mutations that make one of
//! them invalid at a known column.

use crate::fuzz::case::{Case, Expect};
use crate::fuzz::grammar::{expression, Choices, Tokens, Vocab};

/// Names that the generated expressions use; some are function names or `e`, which are
/// variables where no `(` follows.
const NAMES: [&str; 8] = ["x", "y_2", "H", "_k", "sin", "e", "E1", "a_g_dot"];

/// A well-formed expression and the names it uses (as the generator chose them).
pub fn valid(c: &mut Choices, depth: usize) -> (String, Tokens) {
    let names: Vec<String> = NAMES.iter().map(|s| s.to_string()).collect();
    let vocab = Vocab {
        names: &names,
        positive: &[],
        full: true,
    };
    let tokens = expression(c, &vocab, depth);
    (tokens.render(c), tokens)
}

/// A mutation of the valid expression `src` (tokens `t`) that the parser must refuse, with the
/// column and a fragment of the message.
pub fn invalid(c: &mut Choices, src: &str, t: &Tokens) -> Case {
    let len = src.chars().count();
    let (text, column, mark): (String, usize, &str) = match c.below(12) {
        0 => (format!("({src}"), len + 2, "unclosed `(`"),
        1 => (format!("{src})"), len + 1, "without a matching `(`"),
        2 => (format!("{src} +"), len + 3, "found end"),
        3 => (format!("*{src}"), 1, "found `*`"),
        4 => (format!("zz_fn({src})"), 1, "unknown function `zz_fn`"),
        5 => (format!("sin({src}, 1)"), 1, "takes 1 argument"),
        6 => (format!("{src}, 1"), len + 1, "expected an operator"),
        7 => (format!("{src} * * 1"), len + 4, "found `*`"),
        8 => {
            let bad = *c.pick(&["$", "Ω", "#", ";", "[", "'"]);
            return between(c, t, bad, "unexpected");
        }
        9 => {
            let bad = *c.pick(&["1e999", "9E+400"]);
            return between(c, t, bad, "out of range");
        }
        10 => {
            let bad = *c.pick(&["1.2.3", "2x", "1e", "3.e"]);
            return between(c, t, bad, "malformed");
        }
        _ => (" \t ".repeat(c.below(3)), 1, "empty expression"),
    };
    let col = format!("column {column}:");
    Case::text(
        format!("expr {mark}: {text:?}"),
        text,
        Expect::invalid(&[&col, mark]),
    )
}

/// The tokens of `t` with `bad` (a lexical error) put, with spaces, between two of them: the
/// lexer reads the whole text before parsing, so the error is at `bad`'s column.
fn between(c: &mut Choices, t: &Tokens, bad: &str, mark: &str) -> Case {
    let at = c.below(t.tokens.len() + 1);
    let (head, tail) = t.tokens.split_at(at);
    let head = Tokens {
        tokens: head.to_vec(),
        names: Default::default(),
    }
    .render(c);
    let tail = Tokens {
        tokens: tail.to_vec(),
        names: Default::default(),
    }
    .render(c);
    let text = format!("{head} {bad} {tail}");
    let col = format!("column {}:", head.chars().count() + 2);
    Case::text(
        format!("expr {mark}: {bad:?} inserted in {text:?}"),
        text,
        Expect::invalid(&[&col, mark]),
    )
}

/// Nesting or trees deeper than the parser accepts, around `src`.
pub fn too_deep(c: &mut Choices, src: &str) -> Case {
    let n = c.range(129, 5000);
    let (text, mark) = match c.below(4) {
        0 => (
            format!("{}{src}{}", "(".repeat(n), ")".repeat(n)),
            "nested too deeply",
        ),
        1 => (format!("{}{src}", "-".repeat(n)), "nested too deeply"),
        2 => (format!("{src}{}", "^2".repeat(n)), "nested too deeply"),
        _ => (format!("{src}{}", "+1".repeat(n + 1000)), "too deep"),
    };
    Case::text(format!("expr {mark}: {n}"), text, Expect::invalid(&[mark]))
}

/// Text from pieces of the language and characters outside it: validity unknown.
pub fn soup(c: &mut Choices) -> Case {
    let pieces = [
        "(", ")", ",", "+", "-", "*", "/", "^", " ", "1", "2.5", ".5", "1e-3", "1e", "0", "x",
        "sin", "min", "sat", "foo", "Ω", "·", "$", "1.2.3", "\u{a0}", "e", "E+", "\t", "..", "9",
    ];
    let text: String = (0..c.range(0, 40)).map(|_| *c.pick(&pieces)).collect();
    Case::text(format!("expr soup: {text:?}"), text, Expect::Unknown)
}
