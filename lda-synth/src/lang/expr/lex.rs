//! The tokenizer of the expression language: numbers, names, operators and parentheses, each
//! with its 1-based character column; [`name_column`] finds a name in a source by it.

use super::ParseError;

#[derive(Debug, Clone, PartialEq)]
pub(super) enum Tok {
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
    pub(super) fn describe(&self) -> String {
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
pub(super) struct Token {
    pub(super) tok: Tok,
    /// 1-based character column of the token's first character.
    pub(super) col: usize,
}

pub(super) struct Lexer {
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
    pub(super) fn new(src: &str) -> Self {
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
    pub(super) fn next_token(&mut self) -> Result<Token, ParseError> {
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
