//! Expressions as Rust tokens, operation for operation as [`Expr::eval`] evaluates them.
//!
//! Every `Bin` becomes one parenthesised IEEE operation in the same operand order, `^` the
//! kernel's `powr`, and every function the kernel's (`lda_kernel::math`, which is libm); Rust
//! neither reassociates nor
//! contracts floating-point arithmetic, so the emitted code computes the same bits as the
//! generic runtime. Subtrees of numbers and parameters only are evaluated here, by
//! [`Expr::eval`] itself, and emitted as literals: the same values the runtime computes.

use super::error::EmitError;
use crate::lang::expr::{BinOp, Expr, Func};
use indexmap::IndexMap;
use proc_macro2::{Ident, Span, TokenStream};
use quote::{format_ident, quote};
use std::collections::BTreeSet;

/// Turns expressions into tokens, given the parameter values.
///
/// Calls of libm functions are bound once per scope (`let __sin1 = kernel::math::sin(q3);`) and
/// reused: the compiler cannot merge calls of a function in another crate, and the same
/// call on the same value gives the same bits. The `let`s wait in `pending` until the caller
/// places them before the statement that needs them ([`Emitter::flush`]).
pub(crate) struct Emitter<'a> {
    pub params: &'a IndexMap<String, f64>,
    memo: std::cell::RefCell<Memo>,
}

#[derive(Default)]
struct Memo {
    calls: Vec<(String, Ident)>,
    pending: TokenStream,
    hoist: Option<Hoist>,
    /// Arguments (as printed) of which this scope needs both sin and cos: one `sincos`.
    paired: BTreeSet<String>,
}

/// Subexpressions that do not depend on the observer's state, lifted out of the
/// right-hand side into the inputs computed once per time (the same operations, done once
/// instead of at every RK4 stage that shares the time).
struct Hoist {
    prefix: String,
    state: BTreeSet<String>,
    items: Vec<(String, Ident, Expr)>,
}

/// A Rust identifier for a model name (raw where it is a keyword).
pub(crate) fn ident(name: &str) -> Result<Ident, EmitError> {
    if name.starts_with("__") {
        return Err(EmitError::ReservedPrefix(name.to_string()));
    }
    if matches!(name, "self" | "Self" | "super" | "crate" | "_") {
        return Err(EmitError::NotAnIdentifier(name.to_string()));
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
    pub fn new(params: &'a IndexMap<String, f64>) -> Self {
        Emitter {
            params,
            memo: Default::default(),
        }
    }

    /// Start a new scope: no call is bound yet (hoisting stays as it is).
    pub fn reset(&self) {
        let mut m = self.memo.borrow_mut();
        m.calls.clear();
        m.pending = TokenStream::new();
        m.paired.clear();
    }

    /// Start a new scope that will emit `exprs`: where they take both sin and cos of one
    /// argument, the two come from one `sincos` (the same bits, one argument reduction).
    pub fn reset_for<'e>(&self, exprs: impl IntoIterator<Item = &'e Expr>) {
        self.reset();
        let (mut sin, mut cos) = (BTreeSet::new(), BTreeSet::new());
        for e in exprs {
            trig_args(e, &mut sin, &mut cos);
        }
        self.memo.borrow_mut().paired = sin.intersection(&cos).cloned().collect();
    }

    /// From now on, lift subexpressions free of the `state` names into fields `__{prefix}N`.
    pub fn begin_hoist(&self, prefix: &str, state: BTreeSet<String>) {
        self.memo.borrow_mut().hoist = Some(Hoist {
            prefix: prefix.to_string(),
            state,
            items: Vec::new(),
        });
    }

    /// Stop lifting; the fields lifted, with their expressions.
    pub fn end_hoist(&self) -> Vec<(Ident, Expr)> {
        let h = self.memo.borrow_mut().hoist.take();
        h.map(|h| h.items.into_iter().map(|(_, i, e)| (i, e)).collect())
            .unwrap_or_default()
    }

    /// The field of `e` if it is lifted: not trivial, and free of the state.
    fn lifted(&self, e: &Expr) -> Option<TokenStream> {
        if matches!(e, Expr::Num(_) | Expr::Name(_)) {
            return None;
        }
        let mut m = self.memo.borrow_mut();
        let h = m.hoist.as_mut()?;
        let mut free = true;
        e.for_each_name(&mut |n| free &= !h.state.contains(n));
        if !free {
            return None;
        }
        let key = e.to_string();
        if let Some((_, id, _)) = h.items.iter().find(|(k, _, _)| *k == key) {
            return Some(quote!(#id));
        }
        let id = format_ident!("__{}{}", h.prefix, h.items.len() + 1);
        h.items.push((key, id.clone(), e.clone()));
        Some(quote!(#id))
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

    /// sin or cos of `x` from one `let (__sinN, __cosN) = kernel::math::sincos(x);` per scope.
    fn sincos(&self, x: &TokenStream, sin: bool) -> TokenStream {
        let (ks, kc) = (format!("sin {x}"), format!("cos {x}"));
        let mut m = self.memo.borrow_mut();
        let find = |m: &Memo, k: &str| m.calls.iter().find(|(c, _)| c == k).map(|(_, i)| i.clone());
        if let (Some(s), Some(c)) = (find(&m, &ks), find(&m, &kc)) {
            return if sin { quote!(#s) } else { quote!(#c) };
        }
        let n = m.calls.len() + 1;
        let (s, c) = (format_ident!("__sin{}", n), format_ident!("__cos{}", n));
        m.pending
            .extend(quote!(let (#s, #c): (Real, Real) = kernel::math::sincos(#x);));
        m.calls.push((ks, s.clone()));
        m.calls.push((kc, c.clone()));
        if sin {
            quote!(#s)
        } else {
            quote!(#c)
        }
    }

    /// The value of `e` if it uses numbers and parameters only.
    pub fn constant(&self, e: &Expr) -> Option<f64> {
        let mut only = true;
        e.for_each_name(&mut |n| only &= self.params.contains_key(n));
        only.then(|| e.eval(&|n| self.params.get(n).copied()).unwrap_or(f64::NAN))
    }

    /// Tokens of `e`; every name not a parameter must be bound by the caller.
    pub fn expr(&self, e: &Expr) -> Result<TokenStream, EmitError> {
        if let Some(v) = self.constant(e) {
            return Ok(literal(v));
        }
        if let Some(field) = self.lifted(e) {
            return Ok(field);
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
                    BinOp::Pow => quote!(kernel::math::powr(#l, #r)),
                }
            }
            Expr::Call(f, args) => self.call(*f, args)?,
        })
    }

    fn call(&self, f: Func, args: &[Expr]) -> Result<TokenStream, EmitError> {
        let a: Vec<TokenStream> = args
            .iter()
            .map(|x| self.expr(x))
            .collect::<Result<_, _>>()?;
        let x = a.first().cloned().unwrap_or_else(|| quote!(Real::NAN));
        let libm = |name: &str| {
            let n = Ident::new(name, Span::call_site());
            self.bound(name, quote!(kernel::math::#n(#x)))
        };
        let paired = args
            .first()
            .is_some_and(|e| self.memo.borrow().paired.contains(&e.to_string()));
        Ok(match f {
            Func::Sin | Func::Cos if paired => self.sincos(&x, f == Func::Sin),
            Func::Sin => libm("sin"),
            Func::Cos => libm("cos"),
            Func::Tan => libm("tan"),
            Func::Exp => libm("exp"),
            Func::Ln => libm("ln"),
            Func::Sqrt => libm("sqrt"),
            Func::Abs => quote!(#x.abs()),
            Func::Sign => quote!(kernel::math::sign(#x)),
            Func::Sat => {
                let limit = a.get(1).cloned().unwrap_or_else(|| literal(1.0));
                quote!(kernel::math::sat(#x, #limit))
            }
            Func::Min | Func::Max => {
                let pick = if f == Func::Min {
                    quote!(kernel::math::min2)
                } else {
                    quote!(kernel::math::max2)
                };
                let mut it = a.into_iter();
                let first = it.next().unwrap_or_else(|| quote!(Real::NAN));
                it.fold(first, |acc, b| quote!(#pick(#acc, #b)))
            }
        })
    }

    /// `Σ e_j · w_j` over the entries that are not literal zeros, as the runtime's left fold;
    /// `None` when every entry is zero. Entries ±1 multiply exactly and are left out.
    pub fn dot(&self, row: &[Expr], w: &[TokenStream]) -> Result<Option<TokenStream>, EmitError> {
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

impl Emitter<'_> {
    /// `Σ e_j · w_j` over input names `w` (not the state), as one expression, so that it can
    /// be lifted whole; the same operations as [`Emitter::dot`].
    pub fn dot_inputs(&self, row: &[Expr], w: &[String]) -> Result<Option<TokenStream>, EmitError> {
        let mut terms: Vec<Expr> = Vec::new();
        for (e, w) in row.iter().zip(w) {
            let name = Expr::Name(w.clone());
            match self.constant(e) {
                Some(0.0) => {}
                Some(1.0) => terms.push(name),
                Some(-1.0) => terms.push(Expr::Neg(Box::new(name))),
                _ => terms.push(Expr::Bin(BinOp::Mul, Box::new(e.clone()), Box::new(name))),
            }
        }
        terms
            .into_iter()
            .reduce(|a, b| Expr::Bin(BinOp::Add, Box::new(a), Box::new(b)))
            .map(|e| self.expr(&e))
            .transpose()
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

/// The arguments (as printed) of the sin and cos calls in `e`.
fn trig_args(e: &Expr, sin: &mut BTreeSet<String>, cos: &mut BTreeSet<String>) {
    match e {
        Expr::Num(_) | Expr::Name(_) => {}
        Expr::Neg(a) => trig_args(a, sin, cos),
        Expr::Bin(_, a, b) => {
            trig_args(a, sin, cos);
            trig_args(b, sin, cos);
        }
        Expr::Call(f, args) => {
            match (f, args.first()) {
                (Func::Sin, Some(a)) => {
                    sin.insert(a.to_string());
                }
                (Func::Cos, Some(a)) => {
                    cos.insert(a.to_string());
                }
                _ => {}
            }
            args.iter().for_each(|a| trig_args(a, sin, cos));
        }
    }
}
