//! The recursive-descent parser of the expression language (the grammar is in the module
//! documentation), bounded in nesting and tree depth so that it never exhausts the stack.

use super::lex::{Lexer, Tok, Token};
use super::{BinOp, Expr, Func, ParseError, MAX_DEPTH};

/// The deepest nesting of parentheses, unary signs, exponents and function
/// arguments accepted by [`Expr::parse`]; this bounds the parser's recursion.
pub(super) const MAX_NESTING: usize = 128;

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
}

impl Func {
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
