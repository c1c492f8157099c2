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
use proc_macro2::TokenStream;
use quote::{format_ident, quote};

/// An index literal without suffix.
pub(crate) fn ix(i: usize) -> proc_macro2::Literal {
    proc_macro2::Literal::usize_unsuffixed(i)
}
use std::collections::BTreeSet;

/// Where the observer's base names come from in one function.
type Sources = IndexMap<String, TokenStream>;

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

    /// `let` bindings of the used base names from `src`, then of the derived ones needed.
    fn bind(&self, used: &BTreeSet<String>, src: &Sources) -> Result<TokenStream, String> {
        let mut need = used.clone();
        for (name, e) in self.derived.iter().rev() {
            if need.contains(name) && !src.contains_key(name) {
                free_names(e, self.em.params, &mut need);
            }
        }
        let mut out = TokenStream::new();
        let mut bound = BTreeSet::new();
        for (name, s) in src {
            if need.contains(name) {
                let i = ident(name)?;
                out.extend(quote!(let #i: Real = #s;));
                bound.insert(name.clone());
            }
        }
        for (name, e) in self.derived {
            if need.contains(name) && !bound.contains(name) {
                let i = ident(name)?;
                let v = self.em.expr(e)?;
                out.extend(self.em.flush());
                out.extend(quote!(let #i: Real = #v;));
                bound.insert(name.clone());
            }
        }
        if let Some(missing) = need.iter().find(|n| !bound.contains(*n)) {
            return Err(format!(
                "observer {}: uses `{missing}`, which the observer does not have",
                self.od.fault
            ));
        }
        Ok(out)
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
        let u = self.names(&self.design.inputs);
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
        body.extend(quote!(let r: Real = #r; let z: Real = __s[#kk];));
        for i in 0..k {
            let shift = (i + 1 < k).then(|| xs[i + 1].clone());
            let b = (em.constant(&p.bstar[i]) != Some(0.0))
                .then(|| em.expr(&p.bstar[i]))
                .transpose()?;
            let parts: Vec<TokenStream> = [em.dot(&p.gstar[i], &u)?, b, em.dot(&p.mstar[i], &y)?]
                .into_iter()
                .flatten()
                .collect();
            let d = sum([shift, sum(parts)].into_iter().flatten().collect());
            let corr = sum([em.dot(&p.px[i], &xs)?, em.dot(&p.py[i], &y)?]
                .into_iter()
                .flatten()
                .collect());
            let d = sum([d, corr].into_iter().flatten().collect());
            let (kp, ki) = (fb.feedback[i][0], fb.feedback[i][1]);
            let mut terms: Vec<TokenStream> = d.into_iter().collect();
            if kp != 0.0 {
                let g = literal(kp);
                terms.push(quote!((#g * r)));
            }
            if ki != 0.0 {
                let g = literal(ki);
                terms.push(quote!((#g * z)));
            }
            let v = sum(terms).unwrap_or_else(|| literal(0.0));
            let i = ix(i);
            body.extend(em.flush());
            body.extend(quote!(__out[#i] = #v;));
        }
        body.extend(quote!(__out[#kk] = r;));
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

    /// Base names bound from a window sample `j` (`at`) or by interpolation (`None`).
    fn sources(&self, at: Option<TokenStream>) -> Sources {
        let mut src = Sources::new();
        let d = self.design;
        for (c, n) in d.outputs.iter().enumerate() {
            let c = ix(c);
            let v = match &at {
                Some(j) => quote!(win.y(#c, #j)),
                None => quote!(win.y_at(p, &__x, #c, tau)),
            };
            src.insert(n.clone(), v);
        }
        for (c, n) in d.signals.iter().enumerate() {
            let c = ix(c);
            let v = match &at {
                Some(j) => quote!(win.rho(#c, #j)),
                None => quote!(win.rho_at(p, &__x, #c, tau)),
            };
            src.insert(n.clone(), v);
        }
        for (c, n) in d.inputs.iter().enumerate() {
            let c = ix(c);
            let j = at.clone().unwrap_or_else(|| quote!(i));
            src.insert(n.clone(), quote!(win.u(#c, #j)));
        }
        for i in 0..self.k() {
            let q = ix(i);
            src.insert(format!("xs{}", i + 1), quote!(__s[#q]));
        }
        src
    }

    /// `fn advance`: RK4 over window interval `i`.
    pub fn advance(&self) -> Result<TokenStream, String> {
        // Bindings first (their calls are bound first), then the body.
        self.em.reset();
        let (_, used) = self.rate_body()?;
        self.em.reset();
        let mut used = used;
        used.insert("xs1".into());
        let binds = self.bind(&used, &self.sources(None))?;
        let (body, _) = self.rate_body()?;
        let work = ix(5 * self.len());
        Ok(quote! {
            /// Integrate window interval `i` (RK4, `SUBSTEPS` steps), y and ρ by their pieces,
            /// u held from sample `i`.
            pub fn advance(&mut self, win: &Window, p: &Pieces, i: usize) {
                let mut work: [Real; #work] = [0.0; #work];
                kernel::rk4(&mut self.s, &mut work, win.t(i), win.t(i + 1), SUBSTEPS, |tau: Real, __s: &[Real], __out: &mut [Real]| {
                    let __x = p.nodes(tau);
                    #binds
                    #body
                });
            }
        })
    }

    /// `fn estimate`: the estimate with the state at window sample `j`.
    pub fn estimate(&self) -> Result<TokenStream, String> {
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
        let mut src = self.sources(Some(quote!(j)));
        for i in 0..k {
            let (x, q) = (format!("xs{}", i + 1), ix(i));
            src.insert(x, quote!(self.s[#q]));
        }
        self.em.reset();
        let binds = self.bind(&used, &src)?;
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
        Ok(quote! {
            /// The estimate with the state at window sample `j`.
            pub fn estimate(&mut self, win: &Window, j: usize) -> Estimate {
                #binds
                #pending
                let r: Real = #r;
                let fv: Real = #fv;
                let additive = kernel::additive(#integral, #t0, fv, r, self.s[#k]);
                let psi: Real = #psi;
                let psi_f = self.s[#q];
                let exc = kernel::gate(#exc, psi, psi_f);
                let (size, excited) = self.est.update(win.t(j), additive, psi_f, exc);
                Estimate { additive, size, residual: r, unexcited: !excited }
            }
        })
    }

    /// `fn start`: x* = Φ(ρ₀)x₀, z = 0, the regressor filter at rest on ψ(0).
    pub fn start(&self) -> Result<TokenStream, String> {
        let p = &self.p;
        let k = self.k();
        let d = self.design;
        let mut src = self.sources(Some(quote!(0)));
        for (j, n) in d.states.iter().enumerate() {
            let j = ix(j);
            src.insert(n.clone(), quote!(x0[#j]));
        }
        for i in 0..k {
            src.shift_remove(&format!("xs{}", i + 1));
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
