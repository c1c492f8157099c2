//! One observer as straight-line code: its start, its right-hand side and its estimate, the
//! `lda_kernel::Observers` implementation of its `Core`.
//!
//! The rows follow the generic runtime's right-hand side term for term (lda-runtime
//! `observer.rs`):
//! $$\dot x^{\ast}_i = \big(x^{\ast}_{i+1} + ((G^{\ast}u)_i + B^{\ast}_i + (M^{\ast}y)_i)\big) + ((P_x x^{\ast})_i + (P_y y)_i)
//!   \mathbin{+} k_{p,i} r + k_{i,i} z,\qquad \dot z = r,$$
//!
//! then the lag-matched regressor filter $\psi_f = \psi/P(s)$ of the kernel. Entries that are
//! literal zeros emit nothing.

use super::expr::{free_names, ident, literal, sum, Emitter};
use crate::design::{Design, ObserverDesign};
use crate::expr::Expr;
use crate::feedback::FeedbackDesign;
use crate::identify::Source;
use proc_macro2::{Ident, TokenStream};
use quote::{format_ident, quote};
use std::collections::BTreeSet;

/// An index literal without suffix.
pub(crate) fn ix(i: usize) -> proc_macro2::Literal {
    proc_macro2::Literal::usize_unsuffixed(i)
}

/// State-free subexpressions lifted into the shared inputs: field and expression.
pub(crate) type Lifted = Vec<(Ident, Expr)>;

/// The code of one observer.
pub(crate) struct ObserverCode<'a> {
    pub design: &'a Design,
    pub od: &'a ObserverDesign,
    pub fb: &'a FeedbackDesign,
    pub em: &'a Emitter<'a>,
    px: Vec<Vec<Expr>>,
    py: Vec<Vec<Expr>>,
}

/// What an observer's code reads from the shared inputs, and the subexpressions it lifts
/// into them.
pub(crate) struct Needs {
    pub names: BTreeSet<String>,
    pub lifted: Lifted,
}

impl<'a> ObserverCode<'a> {
    pub fn new(
        design: &'a Design,
        od: &'a ObserverDesign,
        fb: &'a FeedbackDesign,
        em: &'a Emitter<'a>,
        correction: bool,
    ) -> Self {
        let (px, py) = od
            .correction
            .terms(correction, od.order, design.outputs.len());
        ObserverCode {
            design,
            od,
            fb,
            em,
            px,
            py,
        }
    }

    fn k(&self) -> usize {
        self.od.order
    }

    /// Length of the state: x*, z, and the regressor filter.
    pub fn len(&self) -> usize {
        self.k() + self.fb.polynomial().len()
    }

    fn names(names: &[String]) -> Vec<TokenStream> {
        names
            .iter()
            .map(|n| ident(n).map(|i| quote!(#i)).unwrap_or_default())
            .collect()
    }

    fn xs(&self) -> Vec<TokenStream> {
        (1..=self.k())
            .map(|i| {
                let x = format_ident!("xs{}", i);
                quote!(#x)
            })
            .collect()
    }

    fn is_xs(&self, name: &str) -> bool {
        (1..=self.k()).any(|i| name == format!("xs{i}"))
    }

    /// The input names `exprs` use, and those that `rows` multiply by nonzero entries.
    fn used(&self, exprs: &[&Expr], rows: &[(&[Expr], &[String])]) -> BTreeSet<String> {
        let mut s = BTreeSet::new();
        for e in exprs {
            free_names(e, self.em.params, &mut s);
        }
        for (row, w) in rows {
            for (e, name) in row.iter().zip(*w) {
                free_names(e, self.em.params, &mut s);
                if self.em.constant(e) != Some(0.0) {
                    s.insert(name.clone());
                }
            }
        }
        s.retain(|n| !self.is_xs(n));
        s
    }

    /// `let Inputs { a, b, .. } = *x;` and the observer states x* from `state`.
    fn unpack(&self, used: &BTreeSet<String>, state: TokenStream) -> TokenStream {
        let fields: Vec<TokenStream> = used
            .iter()
            .filter_map(|n| {
                // Lifted fields carry the reserved `__` prefix.
                if n.starts_with("__") {
                    Some(format_ident!("{}", n))
                } else {
                    ident(n).ok()
                }
            })
            .map(|i| quote!(#i))
            .collect();
        let mut out = quote!(let Inputs { #(#fields,)* .. } = *x;);
        for (i, x) in self.xs().iter().enumerate() {
            let q = ix(i);
            out.extend(quote!(let #x: Real = #state[#q];));
        }
        out
    }

    /// r = N y − x*₁ over `y`.
    fn residual(&self, y: &[TokenStream]) -> Result<TokenStream, String> {
        Ok(match self.em.dot(&self.od.n, y)? {
            Some(ny) => quote!((#ny - xs1)),
            None => quote!((-xs1)),
        })
    }

    /// The right-hand side rows, writing `__out` from `__s` and the unpacked names.
    fn rate_body(&self) -> Result<TokenStream, String> {
        let (k, em, od) = (self.k(), self.em, self.od);
        let (ins, outs) = (&self.design.inputs, &self.design.outputs);
        let xs = self.xs();
        let r = self.residual(&Self::names(outs))?;
        let kk = ix(k);
        let mut body = em.flush();
        body.extend(quote!(let __r: Real = #r; let __z: Real = __s[#kk];));
        for i in 0..k {
            let shift = (i + 1 < k).then(|| xs[i + 1].clone());
            let b = (em.constant(&od.bstar[i]) != Some(0.0))
                .then(|| em.expr(&od.bstar[i]))
                .transpose()?;
            let parts: Vec<TokenStream> = [
                em.dot_inputs(&od.gstar[i], ins)?,
                b,
                em.dot_inputs(&od.mstar[i], outs)?,
            ]
            .into_iter()
            .flatten()
            .collect();
            let d = sum([shift, sum(parts)].into_iter().flatten().collect());
            let corr = sum(
                [em.dot(&self.px[i], &xs)?, em.dot_inputs(&self.py[i], outs)?]
                    .into_iter()
                    .flatten()
                    .collect(),
            );
            let mut terms: Vec<TokenStream> = sum([d, corr].into_iter().flatten().collect())
                .into_iter()
                .collect();
            let fb = &self.fb.feedback;
            if fb.kp[i] != 0.0 {
                let g = literal(fb.kp[i]);
                terms.push(quote!((#g * __r)));
            }
            if fb.ki[i] != 0.0 {
                let g = literal(fb.ki[i]);
                terms.push(quote!((#g * __z)));
            }
            let v = sum(terms).unwrap_or_else(|| literal(0.0));
            let i = ix(i);
            body.extend(em.flush());
            body.extend(quote!(__out[#i] = #v;));
        }
        let psi = em.expr(&od.identification.regressor)?;
        let c: Vec<TokenStream> = self.fb.polynomial().into_iter().map(literal).collect();
        let q = ix(k + 1);
        body.extend(em.flush());
        body.extend(quote! {
            __out[#kk] = __r;
            kernel::law::filter_rate(&[#(#c),*], &__s[#q..], #psi, &mut __out[#q..]);
        });
        Ok(body)
    }

    /// The rows of G*, M*, P_x and P_y: what the right-hand side multiplies.
    fn matrix_rows(&self) -> impl Iterator<Item = &Vec<Expr>> {
        let od = self.od;
        od.gstar
            .iter()
            .chain(&od.mstar)
            .chain(&self.px)
            .chain(&self.py)
    }

    /// `fn rate`, with the subexpressions free of the state lifted into the shared inputs.
    pub fn rate(&self) -> Result<(TokenStream, Needs), String> {
        let od = self.od;
        self.em.reset_for(
            self.matrix_rows()
                .flatten()
                .chain(&od.n)
                .chain(&od.bstar)
                .chain([&od.identification.regressor]),
        );
        let state: BTreeSet<String> = (1..=self.k()).map(|i| format!("xs{i}")).collect();
        self.em.begin_hoist(&format!("{}_", self.od.fault), state);
        let body = self.rate_body();
        let lifted = self.em.end_hoist();
        let body = body?;
        // Every name the rows could read; only those the body still reads after lifting stay.
        let mut names = BTreeSet::new();
        for e in self.matrix_rows().flatten().chain(&od.n).chain(&od.bstar) {
            free_names(e, self.em.params, &mut names);
        }
        free_names(&od.identification.regressor, self.em.params, &mut names);
        names.extend(
            self.design
                .outputs
                .iter()
                .chain(&self.design.inputs)
                .cloned(),
        );
        names.extend(lifted.iter().map(|(i, _)| i.to_string()));
        let mut idents = BTreeSet::new();
        idents_of(&body, &mut idents);
        names.retain(|n| !self.is_xs(n) && idents.contains(n.trim_start_matches("r#")));
        let unpack = self.unpack(&names, quote!(__s));
        Ok((
            quote! {
                fn rate(x: &Inputs, __s: &[Real], __out: &mut [Real]) {
                    #unpack
                    #body
                }
            },
            Needs { names, lifted },
        ))
    }

    /// `fn estimate`: the estimate with the state `__s` and the inputs of its sample.
    pub fn estimate(&self) -> Result<(TokenStream, BTreeSet<String>), String> {
        let od = self.od;
        let law = &od.identification;
        let used = self.used(
            &[&od.fv, &law.regressor, &law.excitation],
            &[(od.n.as_slice(), self.design.outputs.as_slice())],
        );
        self.em
            .reset_for(od.n.iter().chain([&od.fv, &law.regressor, &law.excitation]));
        let unpack = self.unpack(&used, quote!(__s));
        let r = self.residual(&Self::names(&self.design.outputs))?;
        let (fv, psi, exc) = (
            self.em.expr(&od.fv)?,
            self.em.expr(&law.regressor)?,
            self.em.expr(&law.excitation)?,
        );
        let pending = self.em.flush();
        let integral = law.from == Source::Integral;
        let t0 = literal(self.fb.gains.first().copied().unwrap_or(f64::NAN));
        let (q, k) = (ix(self.k() + 1), ix(self.k()));
        Ok((
            quote! {
                fn estimate(&mut self, x: &Inputs, __s: &[Real], t: Real, out: &mut [Estimate]) {
                    #unpack
                    #pending
                    let __r: Real = #r;
                    let __fv: Real = #fv;
                    let additive = kernel::law::additive(#integral, #t0, __fv, __r, __s[#k]);
                    let __psi: Real = #psi;
                    let __psi_f = __s[#q];
                    let __exc = kernel::law::gate(#exc, __psi, __psi_f);
                    let (size, excited) = self.est.update(t, additive, __psi_f, __exc);
                    if let Some(o) = out.first_mut() {
                        *o = Estimate { additive, size, residual: __r, excited, alarm: false };
                    }
                }
            },
            used,
        ))
    }

    /// `fn start`: x* = Φ(ρ₀)x₀, z = 0, the regressor filter at rest on ψ(0), from the
    /// inputs at the window's first sample.
    pub fn start(&self) -> Result<(TokenStream, BTreeSet<String>), String> {
        let od = self.od;
        let law = &od.identification;
        let phi: Vec<&Expr> = od.phi.iter().flatten().collect();
        let mut used = self.used(&phi, &[]);
        used.extend(self.used(&[&law.regressor], &[]));
        let fields: Vec<Ident> = used.iter().map(|n| ident(n)).collect::<Result<_, _>>()?;
        let x0: Vec<TokenStream> = (0..self.design.states.len())
            .map(|j| {
                let j = ix(j);
                quote!(x0[#j])
            })
            .collect();
        self.em.reset_for(od.phi.iter().flatten());
        let mut rows = TokenStream::new();
        for (i, row) in od.phi.iter().enumerate() {
            let v = self.em.dot(row, &x0)?.unwrap_or_else(|| literal(0.0));
            let i = ix(i);
            rows.extend(self.em.flush());
            rows.extend(quote!(s[#i] = #v;));
        }
        let xs: Vec<TokenStream> = self
            .xs()
            .iter()
            .enumerate()
            .map(|(i, x)| {
                let q = ix(i);
                quote!(let #x: Real = s[#q];)
            })
            .collect();
        self.em.reset();
        let psi = self.em.expr(&law.regressor)?;
        let pending = self.em.flush();
        let q = ix(self.k() + 1);
        let (eps, hold) = (literal(law.min_excitation), literal(law.hold_s));
        Ok((
            quote! {
                fn start(win: &Window, x0: &[Real], s: &mut [Real]) -> Core {
                    let Inputs { #(#fields,)* .. } = <Frame as kernel::Frame<Real>>::sample(win, 0);
                    #rows
                    #(#xs)*
                    #pending
                    s[#q] = #psi;
                    Core { est: kernel::Estimator::new(#eps, #hold) }
                }
            },
            used,
        ))
    }
}

/// Every identifier in `t`.
fn idents_of(t: &TokenStream, out: &mut BTreeSet<String>) {
    for tt in t.clone() {
        match tt {
            proc_macro2::TokenTree::Ident(i) => {
                out.insert(i.to_string().trim_start_matches("r#").to_string());
            }
            proc_macro2::TokenTree::Group(g) => idents_of(&g.stream(), out),
            _ => {}
        }
    }
}
