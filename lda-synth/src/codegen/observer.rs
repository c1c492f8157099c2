//! One observer as straight-line code: its rate, its estimate and its start.
//!
//! The rows follow the generic runtime's `rate` term for term (lda-runtime `observer.rs`):
//! $$\dot x^*_i = \big(x^*_{i+1} + ((G^*u)_i + B^*_i + (M^*y)_i)\big) + ((P_x x^*)_i + (P_y y)_i)
//!   + k_{p,i} r + k_{i,i} z,\qquad \dot z = r,$$
//!
//! then the lag-matched regressor filter $\psi_f = \psi/P(s)$ in controllable form. Entries
//! that are literal zeros emit nothing.

use super::expr::{free_names, ident, literal, sum, Emitter};
use crate::design::{Design, ObserverDesign};
use crate::expr::Expr;
use indexmap::IndexMap;
use proc_macro2::{Ident, TokenStream};
use quote::{format_ident, quote};

/// An index literal without suffix.
pub(crate) fn ix(i: usize) -> proc_macro2::Literal {
    proc_macro2::Literal::usize_unsuffixed(i)
}
use std::collections::BTreeSet;

/// Where the observer's base names come from in one function.
pub(crate) type Sources = IndexMap<String, TokenStream>;

/// State-free subexpressions lifted into the shared inputs: field and expression.
pub(crate) type Lifted = Vec<(Ident, Expr)>;

/// An observer's expressions, parsed.
pub(crate) struct Parsed {
    n: Vec<Expr>,
    phi: Vec<Vec<Expr>>,
    mstar: Vec<Vec<Expr>>,
    gstar: Vec<Vec<Expr>>,
    bstar: Vec<Expr>,
    px: Vec<Vec<Expr>>,
    py: Vec<Vec<Expr>>,
    fv: Expr,
    regressor: Expr,
    excitation: Expr,
}

fn parse(fault: &str, s: &str) -> Result<Expr, String> {
    Expr::parse(s).map_err(|e| format!("observer {fault}: `{s}` does not parse: {}", e.message))
}

fn parse_rows(fault: &str, rows: &[Vec<String>]) -> Result<Vec<Vec<Expr>>, String> {
    rows.iter()
        .map(|r| r.iter().map(|s| parse(fault, s)).collect())
        .collect()
}

impl Parsed {
    pub fn of(od: &ObserverDesign, design: &Design, correction: bool) -> Result<Parsed, String> {
        let f = od.fault.as_str();
        let zeros = |k: usize, m: usize| vec![vec![Expr::Num(0.0); m]; k];
        let (px, py) = if correction && !od.correction.px.is_empty() {
            (
                parse_rows(f, &od.correction.px)?,
                parse_rows(f, &od.correction.py)?,
            )
        } else {
            (
                zeros(od.order, od.order),
                zeros(od.order, design.outputs.len()),
            )
        };
        let law = &od.identification;
        Ok(Parsed {
            n: od.N.iter().map(|s| parse(f, s)).collect::<Result<_, _>>()?,
            phi: parse_rows(f, &od.Phi)?,
            mstar: parse_rows(f, &od.Mstar)?,
            gstar: parse_rows(f, &od.Gstar)?,
            bstar: od
                .Bstar
                .iter()
                .map(|s| parse(f, s))
                .collect::<Result<_, _>>()?,
            px,
            py,
            fv: parse(f, &od.fv)?,
            regressor: parse(f, &law.regressor)?,
            excitation: parse(f, &law.excitation)?,
        })
    }
}

/// The code of one observer: the items of its module.
pub(crate) struct ObserverCode<'a> {
    pub design: &'a Design,
    pub od: &'a ObserverDesign,
    pub p: Parsed,
    pub em: &'a Emitter<'a>,
    /// Named expressions and rates the observer may use, in order (those without
    /// unmeasured states, as the runtime's).
    pub derived: &'a [(String, Expr)],
}

impl ObserverCode<'_> {
    fn k(&self) -> usize {
        self.od.order
    }

    fn feedback(&self) -> &crate::design::FeedbackDesign {
        // Checked by the caller.
        self.od
            .feedback
            .as_ref()
            .expect("feedback checked by generate_model")
    }

    /// Coefficients of P(s), constant term first.
    fn poly(&self) -> Vec<f64> {
        let fb = self.feedback();
        if fb.scheme == "integral" {
            std::iter::once(1.0)
                .chain(fb.T.iter().rev().copied())
                .collect()
        } else {
            vec![1.0, 1.0 / fb.T.first().copied().unwrap_or(f64::NAN)]
        }
    }

    /// Length of the state: x*, z, and the regressor filter.
    pub fn len(&self) -> usize {
        self.k() + self.poly().len()
    }

    fn names(&self, names: &[String]) -> Vec<TokenStream> {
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

    fn bind(&self, used: &BTreeSet<String>, src: &Sources) -> Result<TokenStream, String> {
        bind(self.em, self.derived, used, src)
            .map(|(t, _)| t)
            .map_err(|n| {
                format!(
                    "observer {}: uses `{n}`, which the observer does not have",
                    self.od.fault
                )
            })
    }

    fn used(&self, exprs: &[&Expr]) -> BTreeSet<String> {
        let mut s = BTreeSet::new();
        for e in exprs {
            free_names(e, self.em.params, &mut s);
        }
        s
    }

    /// r = N y − x*₁ over `y`.
    fn residual(&self, y: &[TokenStream]) -> Result<TokenStream, String> {
        Ok(match self.em.dot(&self.p.n, y)? {
            Some(ny) => quote!((#ny - xs1)),
            None => quote!((-xs1)),
        })
    }

    /// The right-hand side, writing `__out` from `__s` and the bound names.
    fn rate_body(&self) -> Result<(TokenStream, BTreeSet<String>), String> {
        let (k, em, p) = (self.k(), self.em, &self.p);
        let y = self.names(&self.design.outputs);
        let xs = self.xs();
        let fb = self.feedback();
        let mut body = TokenStream::new();
        let mut used: Vec<&Expr> = vec![&p.regressor];
        used.extend(p.n.iter());
        for i in 0..k {
            used.extend(p.gstar[i].iter());
            used.push(&p.bstar[i]);
            used.extend(p.mstar[i].iter());
            used.extend(p.px[i].iter());
            used.extend(p.py[i].iter());
        }
        let mut names = self.used(&used);
        // Output names the dot products read (entries may be constants).
        for (row, w) in [(&p.n, &self.design.outputs)] {
            for (e, name) in row.iter().zip(w) {
                if em.constant(e) != Some(0.0) {
                    names.insert(name.clone());
                }
            }
        }
        for blocks in [
            (&p.mstar, &self.design.outputs),
            (&p.py, &self.design.outputs),
            (&p.gstar, &self.design.inputs),
        ] {
            for row in blocks.0 {
                for (e, name) in row.iter().zip(blocks.1) {
                    if em.constant(e) != Some(0.0) {
                        names.insert(name.clone());
                    }
                }
            }
        }
        for i in 1..=k {
            names.insert(format!("xs{i}"));
        }
        let r = self.residual(&y)?;
        let kk = ix(k);
        body.extend(em.flush());
        body.extend(quote!(let __r: Real = #r; let __z: Real = __s[#kk];));
        for i in 0..k {
            let shift = (i + 1 < k).then(|| xs[i + 1].clone());
            let b = (em.constant(&p.bstar[i]) != Some(0.0))
                .then(|| em.expr(&p.bstar[i]))
                .transpose()?;
            let (ins, outs) = (&self.design.inputs, &self.design.outputs);
            let parts: Vec<TokenStream> = [
                em.dot_inputs(&p.gstar[i], ins)?,
                b,
                em.dot_inputs(&p.mstar[i], outs)?,
            ]
            .into_iter()
            .flatten()
            .collect();
            let d = sum([shift, sum(parts)].into_iter().flatten().collect());
            let corr = sum([em.dot(&p.px[i], &xs)?, em.dot_inputs(&p.py[i], outs)?]
                .into_iter()
                .flatten()
                .collect());
            let d = sum([d, corr].into_iter().flatten().collect());
            let (kp, ki) = (fb.feedback[i][0], fb.feedback[i][1]);
            let mut terms: Vec<TokenStream> = d.into_iter().collect();
            if kp != 0.0 {
                let g = literal(kp);
                terms.push(quote!((#g * __r)));
            }
            if ki != 0.0 {
                let g = literal(ki);
                terms.push(quote!((#g * __z)));
            }
            let v = sum(terms).unwrap_or_else(|| literal(0.0));
            let i = ix(i);
            body.extend(em.flush());
            body.extend(quote!(__out[#i] = #v;));
        }
        body.extend(quote!(__out[#kk] = __r;));
        body.extend(self.filter_rows()?);
        Ok((body, names))
    }

    /// ψ_f = ψ/P(s): q' = shift, q_m' = (ψ − Σ c_j q_j)/c_m.
    fn filter_rows(&self) -> Result<TokenStream, String> {
        let k = self.k();
        let c = self.poly();
        let m = c.len() - 1;
        let mut out = TokenStream::new();
        for j in 0..m - 1 {
            let (to, from) = (ix(k + 1 + j), ix(k + 2 + j));
            out.extend(quote!(__out[#to] = __s[#from];));
        }
        let lower: Vec<TokenStream> = (0..m)
            .map(|j| {
                let q = ix(k + 1 + j);
                if c[j] == 1.0 {
                    quote!(__s[#q])
                } else {
                    let cj = literal(c[j]);
                    quote!((#cj * __s[#q]))
                }
            })
            .collect();
        let lower = sum(lower).unwrap_or_else(|| literal(0.0));
        let psi = self.em.expr(&self.p.regressor)?;
        let cm = literal(c[m]);
        let last = ix(k + m);
        out.extend(self.em.flush());
        out.extend(quote!(__out[#last] = ((#psi - #lower) / #cm);));
        Ok(out)
    }

    /// `let Inputs { a, b, .. } = *x;` and the observer states from `state`.
    fn unpack(&self, used: &BTreeSet<String>, state: TokenStream) -> TokenStream {
        let xs: Vec<String> = (1..=self.k()).map(|i| format!("xs{i}")).collect();
        let fields: Vec<TokenStream> = used
            .iter()
            .filter(|n| !xs.contains(n))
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
        for (i, name) in xs.iter().enumerate() {
            if used.contains(name) {
                let (id, q) = (format_ident!("{}", name), ix(i));
                out.extend(quote!(let #id: Real = #state[#q];));
            }
        }
        out
    }

    /// `fn rate`, the names it takes from the shared inputs, and the state-free
    /// subexpressions it lifts into them.
    pub fn rate(&self) -> Result<(TokenStream, BTreeSet<String>, Lifted), String> {
        self.em.reset();
        let state: BTreeSet<String> = (1..=self.k()).map(|i| format!("xs{i}")).collect();
        self.em.begin_hoist(&format!("{}_", self.od.fault), state);
        let body = self.rate_body();
        let lifted = self.em.end_hoist();
        let (body, mut used) = body?;
        used.insert("xs1".into());
        used.extend(lifted.iter().map(|(i, _)| i.to_string()));
        // Only what the body still reads after lifting.
        let mut idents = BTreeSet::new();
        idents_of(&body, &mut idents);
        used.retain(|n| idents.contains(n.trim_start_matches("r#")));
        let unpack = self.unpack(&used, quote!(__s));
        let doc = format!(
            " The right-hand side of the observer of fault `{}` (x*, z, ψ_f) from the inputs `x` at one time.",
            self.od.fault
        );
        Ok((
            quote! {
                #[doc = #doc]
                pub fn rate(x: &Inputs, __s: &[Real], __out: &mut [Real]) {
                    #unpack
                    #body
                }
            },
            used,
            lifted,
        ))
    }

    /// `fn estimate`: the estimate with the current state and the inputs of its sample.
    pub fn estimate(&self) -> Result<(TokenStream, BTreeSet<String>), String> {
        let p = &self.p;
        let k = self.k();
        let y = self.names(&self.design.outputs);
        let mut used = self.used(&[&p.fv, &p.regressor, &p.excitation]);
        used.extend(self.used(&p.n.iter().collect::<Vec<_>>()));
        used.insert("xs1".into());
        for (e, name) in p.n.iter().zip(&self.design.outputs) {
            if self.em.constant(e) != Some(0.0) {
                used.insert(name.clone());
            }
        }
        self.em.reset();
        let unpack = self.unpack(&used, quote!(self.s));
        let r = self.residual(&y)?;
        let (fv, psi, exc) = (
            self.em.expr(&p.fv)?,
            self.em.expr(&p.regressor)?,
            self.em.expr(&p.excitation)?,
        );
        let pending = self.em.flush();
        let fb = self.feedback();
        let integral = fb.scheme == "integral";
        let t0 = literal(fb.T.first().copied().unwrap_or(f64::NAN));
        let (q, k) = (ix(k + 1), ix(k));
        Ok((
            quote! {
                /// The estimate with the current state and the inputs `x` of its sample at `t`.
                pub fn estimate(&mut self, x: &Inputs, t: Real) -> Estimate {
                    #unpack
                    #pending
                    let __r: Real = #r;
                    let __fv: Real = #fv;
                    let additive = kernel::additive(#integral, #t0, __fv, __r, self.s[#k]);
                    let __psi: Real = #psi;
                    let __psi_f = self.s[#q];
                    let __exc = kernel::gate(#exc, __psi, __psi_f);
                    let (size, excited) = self.est.update(t, additive, __psi_f, __exc);
                    Estimate { additive, size, residual: __r, unexcited: !excited }
                }
            },
            used,
        ))
    }

    /// `fn start`: x* = Φ(ρ₀)x₀, z = 0, the regressor filter at rest on ψ(0).
    pub fn start(&self) -> Result<TokenStream, String> {
        let p = &self.p;
        let k = self.k();
        let d = self.design;
        let mut src = input_sources(d, true);
        for (j, n) in d.states.iter().enumerate() {
            let j = ix(j);
            src.insert(n.clone(), quote!(x0[#j]));
        }
        let x0: Vec<TokenStream> = (0..d.states.len())
            .map(|j| {
                let j = ix(j);
                quote!(x0[#j])
            })
            .collect();
        let phi_used: Vec<&Expr> = p.phi.iter().flatten().collect();
        self.em.reset();
        let binds = self.bind(&self.used(&phi_used), &src)?;
        let mut rows = TokenStream::new();
        for (i, row) in p.phi.iter().enumerate() {
            let v = self.em.dot(row, &x0)?.unwrap_or_else(|| literal(0.0));
            let i = ix(i);
            rows.extend(self.em.flush());
            rows.extend(quote!(s[#i] = #v;));
        }
        // ψ(0) with x* known.
        let mut src2 = src.clone();
        for i in 0..k {
            let q = ix(i);
            src2.insert(format!("xs{}", i + 1), quote!(s[#q]));
        }
        self.em.reset();
        let binds2 = self.bind(&self.used(&[&p.regressor]), &src2)?;
        let psi = self.em.expr(&p.regressor)?;
        let pending = self.em.flush();
        let (len, q) = (ix(self.len()), ix(k + 1));
        let law = &self.od.identification;
        let (eps, hold) = (literal(law.min_excitation), literal(law.hold_s));
        Ok(quote! {
            /// Start on the window's first sample with the state estimate `x0`.
            pub fn start(win: &Window, x0: &[Real; NX]) -> Core {
                let j = 0;
                let mut s: [Real; #len] = [0.0; #len];
                {
                    #binds
                    #rows
                }
                {
                    #binds2
                    #pending
                    s[#q] = #psi;
                }
                Core { s, est: kernel::Estimator::new(#eps, #hold) }
            }
        })
    }
}

/// `let` bindings of the `used` names: those in `src` from their sources, then the derived
/// ones needed, in order; returns them and the names bound, or the name nothing binds.
pub(crate) fn bind(
    em: &Emitter,
    derived: &[(String, Expr)],
    used: &BTreeSet<String>,
    src: &Sources,
) -> Result<(TokenStream, Vec<String>), String> {
    let mut need = used.clone();
    for (name, e) in derived.iter().rev() {
        if need.contains(name) && !src.contains_key(name) {
            free_names(e, em.params, &mut need);
        }
    }
    let mut out = TokenStream::new();
    let mut bound = Vec::new();
    for (name, s) in src {
        if need.contains(name) {
            let i = ident(name)?;
            out.extend(quote!(let #i: Real = #s;));
            bound.push(name.clone());
        }
    }
    for (name, e) in derived {
        if need.contains(name) && !bound.contains(name) {
            let i = ident(name)?;
            let v = em.expr(e)?;
            out.extend(em.flush());
            out.extend(quote!(let #i: Real = #v;));
            bound.push(name.clone());
        }
    }
    match need.iter().find(|n| !bound.contains(*n)) {
        Some(missing) => Err(missing.clone()),
        None => Ok((out, bound)),
    }
}

/// Where the shared inputs come from: window sample `j`, or the interpolation at τ with u
/// held from sample `i`.
pub(crate) fn input_sources(d: &Design, at_sample: bool) -> Sources {
    let mut src = Sources::new();
    for (c, n) in d.outputs.iter().enumerate() {
        let c = ix(c);
        let v = if at_sample {
            quote!(win.y(#c, j))
        } else {
            quote!(win.y_at(p, &__x, #c, tau))
        };
        src.insert(n.clone(), v);
    }
    for (c, n) in d.signals.iter().enumerate() {
        let c = ix(c);
        let v = if at_sample {
            quote!(win.rho(#c, j))
        } else {
            quote!(win.rho_at(p, &__x, #c, tau))
        };
        src.insert(n.clone(), v);
    }
    for (c, n) in d.inputs.iter().enumerate() {
        let c = ix(c);
        let j = if at_sample { quote!(j) } else { quote!(i) };
        src.insert(n.clone(), quote!(win.u(#c, #j)));
    }
    src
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
