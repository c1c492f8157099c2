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

use super::error::EmitError;
use super::expr::{free_names, ident, literal, sum, Emitter};
use crate::design::feedback::FeedbackDesign;
use crate::design::identify::Source;
use crate::design::nuisance::NuisanceKind;
use crate::design::{Design, ObserverDesign};
use crate::lang::expr::Expr;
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
    /// The drift-free law's nuisance signals (none for the divide law): each one's state
    /// names `ns{i}_{j}`, its sensitivity rows (x*, then z) and δr.
    nuis: Vec<NuisCode>,
}

/// One nuisance signal's code.
pub(crate) struct NuisCode {
    names: Vec<String>,
    rows: Vec<Expr>,
    dr: Expr,
    start: Option<usize>,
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
        (correction, drift_free): (bool, bool),
    ) -> Self {
        let (k, p) = (od.order, design.outputs.len());
        let (px, py) = od.correction.terms(correction, k, p);
        let nuis = (0..od.nuisance.signals.len())
            .filter(|_| drift_free)
            .filter_map(|i| {
                let names: Vec<String> = (1..=k + 1).map(|j| format!("ns{i}_{j}")).collect();
                let (rows, dr) = od.nuisance_rows(correction, i, &names, p)?;
                let start = match od.nuisance.signals[i].kind {
                    NuisanceKind::Initial { row } => Some(row),
                    NuisanceKind::Bias { .. } => None,
                };
                Some(NuisCode {
                    names,
                    rows,
                    dr,
                    start,
                })
            })
            .collect();
        ObserverCode {
            design,
            od,
            fb,
            em,
            px,
            py,
            nuis,
        }
    }

    /// Whether the drift-free law runs.
    pub fn drift_free(&self) -> bool {
        !self.nuis.is_empty()
    }

    /// The number of nuisance signals.
    pub fn nuisances(&self) -> usize {
        self.nuis.len()
    }

    /// Where the sensitivities start in the state: after x*, z and the regressor filter.
    fn nuis_at(&self) -> usize {
        self.k() + self.fb.polynomial().len()
    }

    fn k(&self) -> usize {
        self.od.order
    }

    /// Length of the state: x*, z, the regressor filter, and k + 1 per nuisance signal.
    pub fn len(&self) -> usize {
        self.nuis_at() + self.nuis.len() * (self.k() + 1)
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
            || self.nuis.iter().any(|n| n.names.iter().any(|m| m == name))
    }

    /// `let ns{i}_{j}: Real = state[…];` for every nuisance state.
    fn unpack_nuis(&self, state: &TokenStream) -> TokenStream {
        let mut out = TokenStream::new();
        for (i, n) in self.nuis.iter().enumerate() {
            for (j, name) in n.names.iter().enumerate() {
                let (x, q) = (
                    format_ident!("{}", name),
                    ix(self.nuis_at() + i * (self.k() + 1) + j),
                );
                out.extend(quote!(let #x: Real = #state[#q];));
            }
        }
        out
    }

    /// Every expression of the nuisance rows and δr.
    fn nuis_exprs(&self) -> impl Iterator<Item = &Expr> {
        self.nuis.iter().flat_map(|n| n.rows.iter().chain([&n.dr]))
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
    fn residual(&self, y: &[TokenStream]) -> Result<TokenStream, EmitError> {
        Ok(match self.em.dot(&self.od.n, y)? {
            Some(ny) => quote!((#ny - xs1)),
            None => quote!((-xs1)),
        })
    }

    /// The right-hand side rows, writing `__out` from `__s` and the unpacked names.
    fn rate_body(&self) -> Result<TokenStream, EmitError> {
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
        let end = ix(self.nuis_at());
        body.extend(quote! {
            __out[#kk] = __r;
            kernel::law::filter_rate(&[#(#c),*], &__s[#q..#end], #psi, &mut __out[#q..#end]);
        });
        for (i, n) in self.nuis.iter().enumerate() {
            for (j, e) in n.rows.iter().enumerate() {
                let v = em.expr(e)?;
                let at = ix(self.nuis_at() + i * (k + 1) + j);
                body.extend(em.flush());
                body.extend(quote!(__out[#at] = #v;));
            }
        }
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
    pub fn rate(&self) -> Result<(TokenStream, Needs), EmitError> {
        let od = self.od;
        self.em.reset_for(
            self.matrix_rows()
                .flatten()
                .chain(&od.n)
                .chain(&od.bstar)
                .chain([&od.identification.regressor])
                .chain(self.nuis_exprs()),
        );
        let mut state: BTreeSet<String> = (1..=self.k()).map(|i| format!("xs{i}")).collect();
        state.extend(self.nuis.iter().flat_map(|n| n.names.iter().cloned()));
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
        for e in self.nuis_exprs() {
            free_names(e, self.em.params, &mut names);
        }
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
        let mut unpack = self.unpack(&names, quote!(__s));
        unpack.extend(self.unpack_nuis(&quote!(__s)));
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
    pub fn estimate(&self) -> Result<(TokenStream, BTreeSet<String>), EmitError> {
        let od = self.od;
        let law = &od.identification;
        let drs: Vec<&Expr> = self.nuis.iter().map(|n| &n.dr).collect();
        let mut exprs = vec![&od.fv, &law.regressor, &law.excitation];
        exprs.extend(drs.iter().copied());
        let used = self.used(&exprs, &[(od.n.as_slice(), self.design.outputs.as_slice())]);
        self.em.reset_for(od.n.iter().chain(exprs.iter().copied()));
        let mut unpack = self.unpack(&used, quote!(__s));
        unpack.extend(self.unpack_nuis(&quote!(__s)));
        let r = self.residual(&Self::names(&self.design.outputs))?;
        let (fv, psi, exc) = (
            self.em.expr(&od.fv)?,
            self.em.expr(&law.regressor)?,
            self.em.expr(&law.excitation)?,
        );
        let integral = law.from == Source::Integral;
        let t0 = literal(self.fb.gains.first().copied().unwrap_or(f64::NAN));
        let signals = self
            .nuis
            .iter()
            .map(|n| {
                let dr = self.em.expr(&n.dr)?;
                let z = format_ident!("{}", n.names[self.k()]);
                Ok(quote!(kernel::law::additive(#integral, #t0, __fv, #dr, #z)))
            })
            .collect::<Result<Vec<_>, EmitError>>()?;
        let pending = self.em.flush();
        let update = if self.drift_free() {
            quote! {
                let __ns = [#(#signals),*];
                let (size, excited) = self.est.update(t, additive, __psi_f, &__ns, __exc);
            }
        } else {
            quote!(let (size, excited) = self.est.update(t, additive, __psi_f, __exc);)
        };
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
                    #update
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
    pub fn start(&self) -> Result<(TokenStream, BTreeSet<String>), EmitError> {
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
        let mut est = quote!(kernel::Estimator::new(#eps, #hold));
        if self.drift_free() {
            let (m, tau, psi) = (
                ix(self.nuis.len()),
                literal(law.tracking_s),
                literal(law.psi_ref),
            );
            est = quote!(kernel::DriftFree::new(#est, #m, #tau, #psi));
        }
        let units: Vec<TokenStream> = self
            .nuis
            .iter()
            .enumerate()
            .filter_map(|(i, n)| {
                let at = ix(self.nuis_at() + i * (self.k() + 1) + n.start?);
                Some(quote!(s[#at] = 1.0;))
            })
            .collect();
        Ok((
            quote! {
                fn start(win: &Window, x0: &[Real], s: &mut [Real]) -> Core {
                    let Inputs { #(#fields,)* .. } = <Frame as kernel::Frame<Real>>::sample(win, 0);
                    #rows
                    #(#xs)*
                    #pending
                    s[#q] = #psi;
                    #(#units)*
                    Core { est: #est }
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
