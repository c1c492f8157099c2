//! The emitted module: header, kernel, window, one type per observer and the bank.

use super::expr::{ident, Emitter};
use super::observer::{bind, input_sources, ix, Lifted, ObserverCode, Parsed};
use super::{Float, Options};
use crate::design::Design;
use crate::expr::Expr;
use crate::Model;
use proc_macro2::{Ident, Span, TokenStream};
use quote::{format_ident, quote};

/// Items the generated module defines itself, which observer types must not shadow.
const RESERVED: [&str; 6] = ["Bank", "Window", "Pieces", "Estimate", "Real", "Core"];

/// `d1` → `D1`, `motor_friction` → `MotorFriction`.
fn camel(name: &str) -> String {
    name.split('_')
        .filter(|p| !p.is_empty())
        .map(|p| {
            let mut c = p.chars();
            c.next()
                .map(|f| f.to_uppercase().chain(c).collect::<String>())
                .unwrap_or_default()
        })
        .collect()
}

/// The tokens of a template file of this directory.
fn template(src: &str, what: &str) -> Result<TokenStream, String> {
    src.parse()
        .map_err(|e| format!("internal error: the {what} template does not parse: {e}"))
}

/// Named expressions and rates the observers may use: as in the runtime, those that do not
/// need an unmeasured state.
fn derived(d: &Design) -> Result<Vec<(String, Expr)>, String> {
    let unmeasured: Vec<&String> = d.states.iter().filter(|s| !d.outputs.contains(s)).collect();
    let mut out = Vec::new();
    for (name, src) in d.expressions.iter().chain(&d.rates) {
        let e = Expr::parse(src).map_err(|e| {
            format!(
                "expression `{name}` = `{src}` does not parse: {}",
                e.message
            )
        })?;
        if !e.names().iter().any(|n| unmeasured.contains(&n)) {
            out.push((name.clone(), e));
        }
    }
    Ok(out)
}

fn is_xs(name: &str) -> bool {
    name.strip_prefix("xs")
        .is_some_and(|n| !n.is_empty() && n.chars().all(|c| c.is_ascii_digit()))
}

/// `Inputs`: every value the observers take from the samples at one time (outputs,
/// signals, inputs, and the named expressions and rates of them), computed once per time
/// for all observers.
/// The `Inputs` items and the names they hold.
struct InputsCode {
    tokens: TokenStream,
    names: Vec<String>,
}

fn inputs(
    em: &Emitter,
    derived: &[(String, Expr)],
    d: &Design,
    need: &std::collections::BTreeSet<String>,
    lifted: &[(Ident, Expr)],
) -> Result<InputsCode, String> {
    let missing = |n: String| format!("the observers use `{n}`, which no sample gives");
    let body = |at_sample: bool| -> Result<(TokenStream, Vec<String>), String> {
        em.reset();
        let (mut code, names) =
            bind(em, derived, need, &input_sources(d, at_sample)).map_err(missing)?;
        for (id, e) in lifted {
            let v = em.expr(e)?;
            code.extend(em.flush());
            code.extend(quote!(let #id: Real = #v;));
        }
        Ok((code, names))
    };
    let (at, mut names) = body(false)?;
    let (sample, _) = body(true)?;
    let with_u = with_inputs(em, derived, d, &names, lifted)?;
    let mut fields: Vec<Ident> = names.iter().map(|n| ident(n)).collect::<Result<_, _>>()?;
    fields.extend(lifted.iter().map(|(i, _)| i.clone()));
    names.extend(lifted.iter().map(|(i, _)| i.to_string()));
    let docs: Vec<String> = names
        .iter()
        .map(|n| match lifted.iter().find(|(i, _)| *i == n.as_str()) {
            Some((_, e)) => format!(" `{e}` (lifted out of an observer's right-hand side)."),
            None => format!(" `{n}`."),
        })
        .collect();
    let tokens = quote! {
        /// The values the observers take from the samples at one time.
        #[derive(Debug, Clone, Copy, PartialEq)]
        pub struct Inputs {
            #( #[doc = #docs] pub #fields: Real, )*
        }

        impl Inputs {
            /// At `tau` inside window interval `i`: y and ρ by their pieces, u held from sample `i`.
            #[inline]
            pub fn at(win: &Window, p: &Pieces, tau: Real, i: usize) -> Inputs {
                let __x = p.nodes(tau);
                #at
                Inputs { #(#fields),* }
            }

            /// At window sample `j`.
            #[inline]
            pub fn sample(win: &Window, j: usize) -> Inputs {
                #sample
                Inputs { #(#fields),* }
            }

            /// These inputs with u (and what depends on it) from window sample `j`: the
            /// inputs at the end of an interval, where u is held from its start, become
            /// those of the sample there.
            #[inline]
            pub fn with_u(self, win: &Window, j: usize) -> Inputs {
                let Inputs { #(#fields),* } = self;
                #with_u
                Inputs { #(#fields),* }
            }
        }
    };
    Ok(InputsCode { tokens, names })
}

/// The `let`s that recompute u and everything depending on it from window sample `j`.
fn with_inputs(
    em: &Emitter,
    derived: &[(String, Expr)],
    d: &Design,
    names: &[String],
    lifted: &[(Ident, Expr)],
) -> Result<TokenStream, String> {
    let mut dep: std::collections::BTreeSet<String> = d.inputs.iter().cloned().collect();
    let uses = |e: &Expr, dep: &std::collections::BTreeSet<String>| {
        e.names().iter().any(|n| dep.contains(n))
    };
    em.reset();
    let mut out = TokenStream::new();
    for (c, n) in d.inputs.iter().enumerate() {
        if names.contains(n) {
            let (i, c) = (ident(n)?, ix(c));
            out.extend(quote!(let #i: Real = win.u(#c, j);));
        }
    }
    for (n, e) in derived {
        if names.contains(n) && uses(e, &dep) {
            dep.insert(n.clone());
            let (i, v) = (ident(n)?, em.expr(e)?);
            out.extend(em.flush());
            out.extend(quote!(let #i: Real = #v;));
        }
    }
    for (i, e) in lifted {
        if uses(e, &dep) {
            let v = em.expr(e)?;
            out.extend(em.flush());
            out.extend(quote!(let #i: Real = #v;));
        }
    }
    Ok(out)
}

fn str_array(items: &[String]) -> TokenStream {
    let n = ix(items.len());
    quote!([&str; #n] = [#(#items),*])
}

/// One `#[doc]` attribute per line of `text` (so formatters keep `///` comments).
fn docs(text: &str) -> TokenStream {
    let lines = text.lines().map(|l| format!(" {l}"));
    quote!(#(#[doc = #lines])*)
}

/// The whole module.
pub(crate) fn module(d: &Design, model: &Model, o: &Options) -> Result<TokenStream, String> {
    let name = o.module.clone().unwrap_or_else(|| model.name.clone());
    let modname = syn::parse_str::<Ident>(&name).map_err(|_| {
        format!("the model name `{name}` is not a Rust identifier; give `module = NAME`")
    })?;
    let (real, pow) = match o.float {
        Float::F64 => (quote!(f64), quote!(::libm::pow)),
        Float::F32 => (quote!(f32), quote!(::libm::powf)),
    };
    let kernel = template(include_str!("kernel.rs"), "kernel")?;
    let window = template(include_str!("window.rs"), "window")?;
    let em = Emitter::new(&d.parameters, o.float);
    let derived = derived(d)?;
    let mut observers = Vec::new();
    for od in &d.observers {
        let p = Parsed::of(od, d, o.correction)?;
        observers.push(ObserverCode {
            design: d,
            od,
            p,
            em: &em,
            derived: &derived,
        });
    }
    let mut items = TokenStream::new();
    let mut types = Vec::new();
    let mut mods = Vec::new();
    let mut lens = Vec::new();
    let mut need = std::collections::BTreeSet::new();
    let mut lifted = Vec::new();
    for oc in &observers {
        let (m, t, used, l) = observer_items(oc)?;
        items.extend(m);
        types.push(t);
        mods.push(ident(&oc.od.fault)?);
        lens.push(oc.len());
        need.extend(used.into_iter().filter(|n| !is_xs(n)));
        lifted.extend(l);
    }
    for (id, e) in &lifted {
        need.remove(&id.to_string());
        need.extend(
            e.names()
                .into_iter()
                .filter(|n| !d.parameters.contains_key(n)),
        );
    }
    let inputs_code = inputs(&em, &derived, d, &need, &lifted)?;
    items.extend(inputs_code.tokens);
    let used_y: Vec<bool> = d
        .outputs
        .iter()
        .map(|n| inputs_code.names.contains(n))
        .collect();
    let used_rho: Vec<bool> = d
        .signals
        .iter()
        .map(|n| inputs_code.names.contains(n))
        .collect();
    items.extend(bank(&mods, &types, &lens));
    let (ny, nu, nr, nx, nf) = (
        ix(d.outputs.len()),
        ix(d.inputs.len()),
        ix(d.signals.len()),
        ix(d.states.len()),
        ix(d.observers.len()),
    );
    let (outputs, inputs, signals, states) = (
        str_array(&d.outputs),
        str_array(&d.inputs),
        str_array(&d.signals),
        str_array(&d.states),
    );
    let faults = str_array(
        &d.observers
            .iter()
            .map(|x| x.fault.clone())
            .collect::<Vec<_>>(),
    );
    let substeps = ix(o.substeps.max(1));
    let file = model.file.clone();
    let source = match &o.include_path {
        Some(path) => quote! {
            /// The model file's bytes (`include_bytes!`: editing the file rebuilds the caller).
            pub const MODEL_SOURCE: &[u8] = include_bytes!(#path);
        },
        None => TokenStream::new(),
    };
    let measured: Vec<TokenStream> = d
        .states
        .iter()
        .map(|s| match d.outputs.iter().position(|y| y == s) {
            Some(c) => {
                let c = ix(c);
                quote!(y[#c])
            }
            None => quote!(0.0),
        })
        .collect();
    let variant = if o.correction {
        "with the Φ̇x correction"
    } else {
        "without the Φ̇x correction (the paper's frozen observer)"
    };
    let doc = docs(&format!(
        "The fault-identification observers of model `{}`, generated by `lda-macros` from\n\
         `{file}` ({variant}, {} RK4 step(s) per sample interval).\n\n\
         Each observer type, and [`Bank`] for all of them, is started on the first sample and\n\
         then stepped once per sample; an estimate comes three samples late, when the samples\n\
         around its interval are known (the discretisation of `lda-runtime`'s observer).\n\
         Core and `libm` only: no heap, no solver at run time.",
        d.model,
        o.substeps.max(1)
    ));
    Ok(quote! {
        #doc
        #[allow(non_snake_case, non_upper_case_globals, unused_variables, unused_parens, clippy::all)]
        pub mod #modname {
            /// The floating-point type of this module.
            pub type Real = #real;
            /// The model file the code was generated from.
            pub const MODEL_FILE: &str = #file;
            #source
            /// Output names: the order of `y`.
            pub const OUTPUTS: #outputs;
            /// Input names: the order of `u`.
            pub const INPUTS: #inputs;
            /// Signal names: the order of `signals` (ρ).
            pub const SIGNALS: #signals;
            /// State names: the order of `x0`.
            pub const STATES: #states;
            /// Faults, one observer each, in the order of [`Bank::step`]'s estimates.
            pub const FAULTS: #faults;
            /// Number of outputs.
            pub const NY: usize = #ny;
            /// Number of inputs.
            pub const NU: usize = #nu;
            /// Number of signals.
            pub const NR: usize = #nr;
            /// Number of states.
            pub const NX: usize = #nx;
            /// Number of observers.
            pub const NF: usize = #nf;
            /// RK4 steps per sample interval.
            pub const SUBSTEPS: usize = #substeps;
            /// The outputs some observer reads between samples (the others are not interpolated).
            pub const USED_Y: [bool; NY] = [#(#used_y),*];
            /// The signals some observer reads between samples.
            pub const USED_SIGNALS: [bool; NR] = [#(#used_rho),*];

            /// The observer kernel shared with `lda-runtime` (lda-synth `codegen/kernel.rs`).
            pub mod kernel {
                use super::Real;
                #[inline]
                fn m_pow(a: Real, b: Real) -> Real {
                    #pow(a, b)
                }
                #kernel
            }

            #window

            /// One observer's output at one sample.
            #[derive(Debug, Clone, Copy, PartialEq, Default)]
            pub struct Estimate {
                /// The additive fault estimate d̂.
                pub additive: Real,
                /// The physical size d̂/ψ (held while unexcited).
                pub size: Real,
                /// The residual r = N y − x*₁.
                pub residual: Real,
                /// The size was held, not computed, at this sample.
                pub unexcited: bool,
            }

            /// The state estimate from a measurement: measured states from `y`, the others 0.
            pub fn measured_state(y: &[Real; NY]) -> [Real; NX] {
                [#(#measured),*]
            }

            #items
        }
    })
}

/// The module `fault` with its `Core`, the public observer type, and the input names the
/// observer uses.
fn observer_items(
    oc: &ObserverCode,
) -> Result<
    (
        TokenStream,
        Ident,
        std::collections::BTreeSet<String>,
        Lifted,
    ),
    String,
> {
    let od = oc.od;
    let m = ident(&od.fault)?;
    let tname = camel(&od.fault);
    if RESERVED.contains(&tname.as_str()) || tname.is_empty() {
        return Err(format!(
            "fault `{}` would name a type `{tname}`, which the generated module uses itself",
            od.fault
        ));
    }
    let t = Ident::new(&tname, Span::call_site());
    let start = oc.start()?;
    let (rate, mut used, lifted) = oc.rate()?;
    let (estimate, est_used) = oc.estimate()?;
    used.extend(est_used);
    let (len, k) = (ix(oc.len()), ix(od.order));
    let law = &od.identification;
    let fault = &od.fault;
    let (size, unit) = (&law.size, &law.unit);
    let doc = docs(&format!(
        "Observer of fault `{fault}` (order {}): identifies `{size}` ({unit}) from the\n\
         {} of the residual; the fault enters chain row {}.",
        od.order, law.from, od.entry_row
    ));
    let modoc = format!(" Internals of the observer of fault `{fault}`.");
    let items = quote! {
        #[doc = #modoc]
        pub mod #m {
            use super::*;
            /// Length of the state: x* (order), z, and the regressor filter.
            pub const LEN: usize = #len;
            /// Observer order k.
            pub const ORDER: usize = #k;

            /// The observer's state without its window.
            #[derive(Debug, Clone, Copy, PartialEq)]
            pub struct Core {
                pub(super) s: [Real; LEN],
                est: kernel::Estimator,
            }

            impl Core {
                #start
                #rate
                #estimate

                /// Integrate window interval `i` (RK4, [`SUBSTEPS`] steps), y and ρ by their
                /// pieces, u held from sample `i`.
                ///
                /// `first` is [`Inputs::sample`] of sample `i`: the inputs at the interval's start.
                /// Returns the inputs of the last stage if it is at sample `i + 1`.
                pub fn advance(&mut self, win: &Window, p: &Pieces, i: usize, first: Inputs) -> Option<Inputs> {
                    let mut work = [0.0; 5 * LEN];
                    let end = kernel::rk4_shared(
                        &mut self.s, &mut work, (win.t(i), win.t(i + 1), SUBSTEPS), Some(first),
                        |tau| Inputs::at(win, p, tau, i),
                        Core::rate,
                    );
                    end.filter(|(_, t)| *t == win.t(i + 1)).map(|(x, _)| x)
                }

                /// The observer state x*.
                pub fn state(&self) -> &[Real] {
                    &self.s[..ORDER]
                }

                /// The integral z = ∫r.
                pub fn integral(&self) -> Real {
                    self.s[ORDER]
                }
            }
        }

        #doc
        #[derive(Debug, Clone, Copy)]
        pub struct #t {
            win: Window,
            core: #m::Core,
            /// The inputs of the last estimate's sample, where the next interval starts.
            last: Inputs,
        }

        impl #t {
            /// Fault name.
            pub const FAULT: &'static str = #fault;
            /// The physical size it identifies.
            pub const SIZE: &'static str = #size;
            /// Its unit.
            pub const UNIT: &'static str = #unit;

            /// Start on the first measurement at time `t0`; the states no output measures
            /// start at 0 (see [`measured_state`]). A wrong start of a state that an
            /// open-loop row integrates stays as an offset of the estimate: where the true
            /// state is known, use [`Self::with_state`].
            pub fn new(t0: Real, y: &[Real; NY], u: &[Real; NU], signals: &[Real; NR]) -> Self {
                Self::with_state(t0, y, u, signals, &measured_state(y))
            }

            /// Start with x* = Φ(ρ₀)x₀ from the state estimate `x0` (the matched initial
            /// values of the paper), z = 0 and the regressor filter at rest.
            pub fn with_state(t0: Real, y: &[Real; NY], u: &[Real; NU], signals: &[Real; NR], x0: &[Real; NX]) -> Self {
                let win = Window::new(t0, y, u, signals);
                let core = #m::Core::start(&win, x0);
                let last = Inputs::sample(&win, 0);
                Self { win, core, last }
            }

            /// Take the next sample, `dt` after the last; returns the latest estimate
            /// available (that of three samples before).
            pub fn step(&mut self, y: &[Real; NY], u: &[Real; NU], signals: &[Real; NR], dt: Real) -> Estimate {
                self.win.push(y, u, signals, dt);
                let (j, end) = match kernel::interval(self.win.len()) {
                    None => (0, None),
                    Some(i) => {
                        let p = self.win.pieces(i);
                        (i + 1, self.core.advance(&self.win, &p, i, self.last))
                    }
                };
                self.last = match end {
                    Some(x) => x.with_u(&self.win, j),
                    None => Inputs::sample(&self.win, j),
                };
                let e = self.core.estimate(&self.last, self.win.t(j));
                self.win.settle();
                e
            }

            /// The observer state x*.
            pub fn state(&self) -> &[Real] {
                self.core.state()
            }

            /// The integral z = ∫r.
            pub fn integral(&self) -> Real {
                self.core.integral()
            }
        }
    };
    Ok((items, t, used, lifted))
}

/// The bank: one window, every observer, integrated together so that the inputs at each
/// time are computed once for all.
fn bank(mods: &[Ident], types: &[Ident], lens: &[usize]) -> TokenStream {
    let fields: Vec<Ident> = mods.iter().map(|m| format_ident!("{}", m)).collect();
    let total: usize = lens.iter().sum();
    let mut offsets = Vec::new();
    let mut at = 0;
    for l in lens {
        offsets.push((ix(at), ix(at + l)));
        at += l;
    }
    let (from, to): (Vec<_>, Vec<_>) = offsets.into_iter().unzip();
    let (total, work) = (ix(total), ix(5 * total));
    quote! {
        /// Every observer of the model on one shared window: one step advances them all.
        #[derive(Debug, Clone, Copy)]
        pub struct Bank {
            win: Window,
            /// The inputs of the last estimate's sample, where the next interval starts.
            last: Inputs,
            #(
                #[doc = concat!("The observer of fault `", stringify!(#fields), "` (see [`", stringify!(#types), "`]).")]
                pub #fields: #mods::Core,
            )*
        }

        impl Bank {
            /// Start on the first measurement; unmeasured states start at 0 (see the
            /// observer types' `new`).
            pub fn new(t0: Real, y: &[Real; NY], u: &[Real; NU], signals: &[Real; NR]) -> Self {
                Self::with_state(t0, y, u, signals, &measured_state(y))
            }

            /// Start with the state estimate `x0`.
            pub fn with_state(t0: Real, y: &[Real; NY], u: &[Real; NU], signals: &[Real; NR], x0: &[Real; NX]) -> Self {
                let win = Window::new(t0, y, u, signals);
                Self {
                    #( #fields: #mods::Core::start(&win, x0), )*
                    last: Inputs::sample(&win, 0),
                    win,
                }
            }

            /// Take the next sample, `dt` after the last; one estimate per fault, in the
            /// order of [`FAULTS`] (each that of three samples before).
            pub fn step(&mut self, y: &[Real; NY], u: &[Real; NU], signals: &[Real; NR], dt: Real) -> [Estimate; NF] {
                self.win.push(y, u, signals, dt);
                let (j, end) = match kernel::interval(self.win.len()) {
                    None => (0, None),
                    Some(i) => (i + 1, self.advance(i)),
                };
                let x = match end {
                    Some(x) => x.with_u(&self.win, j),
                    None => Inputs::sample(&self.win, j),
                };
                self.last = x;
                let t = self.win.t(j);
                let out = [ #( self.#fields.estimate(&x, t) ),* ];
                self.win.settle();
                out
            }

            /// All observers over window interval `i` as one RK4 system (the same
            /// operations per observer as alone); the inputs of the last stage if it is at
            /// sample `i + 1`.
            fn advance(&mut self, i: usize) -> Option<Inputs> {
                let win = &self.win;
                let p = win.pieces(i);
                let mut s = [0.0; #total];
                #( s[#from..#to].copy_from_slice(&self.#fields.s); )*
                let mut work = [0.0; #work];
                let end = kernel::rk4_shared(
                    &mut s, &mut work, (win.t(i), win.t(i + 1), SUBSTEPS), Some(self.last),
                    |tau| Inputs::at(win, &p, tau, i),
                    |x, st, out| {
                        #( #mods::Core::rate(x, &st[#from..#to], &mut out[#from..#to]); )*
                    },
                );
                #( self.#fields.s.copy_from_slice(&s[#from..#to]); )*
                end.filter(|(_, t)| *t == win.t(i + 1)).map(|(x, _)| x)
            }
        }
    }
}
