//! Expressions as Rust tokens, operation for operation as [`Expr::eval`] evaluates them.
//!
//! Every `Bin` becomes one parenthesised IEEE operation in the same operand order, `^` the
//! kernel's `powr`, and every function the kernel's or libm's; Rust neither reassociates nor
//! contracts floating-point arithmetic, so the emitted code computes the same bits as the
//! generic runtime. Subtrees of numbers and parameters only are evaluated here, by
//! [`Expr::eval`] itself, and emitted as literals: the same values the runtime computes.

use crate::codegen::Float;
use crate::expr::{BinOp, Expr, Func};
use indexmap::IndexMap;
use proc_macro2::{Ident, Span, TokenStream};
use quote::{format_ident, quote};
use std::collections::BTreeSet;

/// Turns expressions into tokens, given the parameter values.
///
/// Calls of libm functions are bound once per scope (`let __sin1 = ::libm::sin(q3);`) and
/// reused: the compiler cannot merge calls of a function in another crate, and the same
/// call on the same value gives the same bits. The `let`s wait in `pending` until the caller
/// places them before the statement that needs them ([`Emitter::flush`]).
pub(crate) struct Emitter<'a> {
    pub params: &'a IndexMap<String, f64>,
    pub float: Float,
    memo: std::cell::RefCell<Memo>,
}

#[derive(Default)]
struct Memo {
    calls: Vec<(String, Ident)>,
    pending: TokenStream,
}

/// A Rust identifier for a model name (raw where it is a keyword).
pub(crate) fn ident(name: &str) -> Result<Ident, String> {
    if name.starts_with("__") {
        return Err(format!(
            "the name `{name}` starts with `__`, which the generated code reserves"
        ));
    }
    if matches!(name, "self" | "Self" | "super" | "crate" | "_") {
        return Err(format!("the name `{name}` cannot be a Rust identifier"));
    }
    Ok(match syn::parse_str::<Ident>(name) {
        Ok(i) => i,
        Err(_) => Ident::new_raw(name, Span::call_site()),
    })
}

/// A float literal (negative values as a negation, non-finite ones as constants).
pub(crate) fn literal(v: f64) -> TokenStream {
    if v.is_nan() {
        quote!(Real::NAN)
    } else if v.is_infinite() {
        if v > 0.0 {
            quote!(Real::INFINITY)
        } else {
            quote!((-Real::INFINITY))
        }
    } else if v.is_sign_negative() {
        let l = proc_macro2::Literal::f64_unsuffixed(-v);
        quote!((-#l))
    } else {
        let l = proc_macro2::Literal::f64_unsuffixed(v);
        quote!(#l)
    }
}

impl<'a> Emitter<'a> {
    /// An emitter with these parameter values.
    pub fn new(params: &'a IndexMap<String, f64>, float: Float) -> Self {
        Emitter {
            params,
            float,
            memo: Default::default(),
        }
    }

    /// Start a new scope: no call is bound yet.
    pub fn reset(&self) {
        *self.memo.borrow_mut() = Memo::default();
    }

    /// The `let`s of the calls emitted since the last flush.
    pub fn flush(&self) -> TokenStream {
        std::mem::take(&mut self.memo.borrow_mut().pending)
    }

    /// `call` bound once in this scope.
    fn bound(&self, prefix: &str, call: TokenStream) -> TokenStream {
        let key = call.to_string();
        let mut m = self.memo.borrow_mut();
        if let Some((_, id)) = m.calls.iter().find(|(k, _)| *k == key) {
            return quote!(#id);
        }
        let id = format_ident!("__{}{}", prefix, m.calls.len() + 1);
        m.pending.extend(quote!(let #id: Real = #call;));
        m.calls.push((key, id.clone()));
        quote!(#id)
    }

    /// The value of `e` if it uses numbers and parameters only.
    pub fn constant(&self, e: &Expr) -> Option<f64> {
        let mut only = true;
        e.for_each_name(&mut |n| only &= self.params.contains_key(n));
        only.then(|| e.eval(&|n| self.params.get(n).copied()).unwrap_or(f64::NAN))
    }

    /// Tokens of `e`; every name not a parameter must be bound by the caller.
    pub fn expr(&self, e: &Expr) -> Result<TokenStream, String> {
        if let Some(v) = self.constant(e) {
            return Ok(literal(v));
        }
        Ok(match e {
            Expr::Num(v) => literal(*v),
            Expr::Name(n) => {
                let i = ident(n)?;
                quote!(#i)
            }
            Expr::Neg(a) => {
                let a = self.expr(a)?;
                quote!((-#a))
            }
            Expr::Bin(op, l, r) => {
                let (l, r) = (self.expr(l)?, self.expr(r)?);
                match op {
                    BinOp::Add => quote!((#l + #r)),
                    BinOp::Sub => quote!((#l - #r)),
                    BinOp::Mul => quote!((#l * #r)),
                    BinOp::Div => quote!((#l / #r)),
                    BinOp::Pow => quote!(kernel::powr(#l, #r)),
                }
            }
            Expr::Call(f, args) => self.call(*f, args)?,
        })
    }

    fn call(&self, f: Func, args: &[Expr]) -> Result<TokenStream, String> {
        let a: Vec<TokenStream> = args
            .iter()
            .map(|x| self.expr(x))
            .collect::<Result<_, _>>()?;
        let x = a.first().cloned().unwrap_or_else(|| quote!(Real::NAN));
        let libm = |f64_name: &str, f32_name: &str| {
            let n = Ident::new(
                if self.float == Float::F64 {
                    f64_name
                } else {
                    f32_name
                },
                Span::call_site(),
            );
            self.bound(f64_name, quote!(::libm::#n(#x)))
        };
        Ok(match f {
            Func::Sin => libm("sin", "sinf"),
            Func::Cos => libm("cos", "cosf"),
            Func::Tan => libm("tan", "tanf"),
            Func::Exp => libm("exp", "expf"),
            Func::Ln => libm("log", "logf"),
            Func::Sqrt => libm("sqrt", "sqrtf"),
            Func::Abs => quote!(#x.abs()),
            Func::Sign => quote!(kernel::sign(#x)),
            Func::Sat => {
                let limit = a.get(1).cloned().unwrap_or_else(|| literal(1.0));
                quote!(kernel::sat(#x, #limit))
            }
            Func::Min | Func::Max => {
                let pick = if f == Func::Min {
                    quote!(kernel::min2)
                } else {
                    quote!(kernel::max2)
                };
                let mut it = a.into_iter();
                let first = it.next().unwrap_or_else(|| quote!(Real::NAN));
                it.fold(first, |acc, b| quote!(#pick(#acc, #b)))
            }
        })
    }

    /// `Σ e_j · w_j` over the entries that are not literal zeros, as the runtime's left fold;
    /// `None` when every entry is zero. Entries ±1 multiply exactly and are left out.
    pub fn dot(&self, row: &[Expr], w: &[TokenStream]) -> Result<Option<TokenStream>, String> {
        let mut terms = Vec::new();
        for (e, w) in row.iter().zip(w) {
            match self.constant(e) {
                Some(0.0) => {}
                Some(1.0) => terms.push(w.clone()),
                Some(-1.0) => terms.push(quote!((-#w))),
                _ => {
                    let e = self.expr(e)?;
                    terms.push(quote!((#e * #w)));
                }
            }
        }
        Ok(sum(terms))
    }
}

/// Left fold of `+`, as the runtime adds; `None` for no terms.
pub(crate) fn sum(terms: Vec<TokenStream>) -> Option<TokenStream> {
    terms.into_iter().reduce(|a, b| quote!((#a + #b)))
}

/// The names `e` uses that are not parameters.
pub(crate) fn free_names(e: &Expr, params: &IndexMap<String, f64>, out: &mut BTreeSet<String>) {
    e.for_each_name(&mut |n| {
        if !params.contains_key(n) {
            out.insert(n.to_string());
        }
    });
}
