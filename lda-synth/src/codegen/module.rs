//! The emitted module: constants, the model's `Frame` and `Inputs`, one `Core` per observer,
//! their composite, and the bank types of `lda_kernel`.

use super::expr::{free_names, ident, Emitter};
use super::observer::{ix, Lifted, ObserverCode};
use super::{Float, Options};
use crate::design::Design;
use crate::expr::Expr;
use crate::Model;
use proc_macro2::{Ident, Span, TokenStream};
use quote::quote;
use std::collections::BTreeSet;

/// Items the generated module defines itself, which observer types must not shadow.
const RESERVED: [&str; 10] = [
    "Bank", "Window", "Pieces", "Estimate", "Real", "Core", "Cores", "Frame", "Inputs", "Slot",
];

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

/// The values the observers read at one time, and how `Inputs::new` computes them.
struct InputsCode {
    tokens: TokenStream,
    names: Vec<String>,
}

/// `let` bindings of the `need`ed names from the raw channels `y`, `u`, `rho`, then the
/// derived ones, in order; the names bound, or the name nothing binds.
fn bind(
    em: &Emitter,
    d: &Design,
    need: &BTreeSet<String>,
) -> Result<(TokenStream, Vec<String>), String> {
    let derived = d.derived();
    let mut need = need.clone();
    for (name, e) in derived.iter().rev() {
        if need.contains(*name) {
            free_names(e, em.params, &mut need);
        }
    }
    let mut out = TokenStream::new();
    let mut bound = Vec::new();
    let raw = [
        (&d.outputs, quote!(y)),
        (&d.inputs, quote!(u)),
        (&d.signals, quote!(rho)),
    ];
    for (names, arr) in raw {
        for (c, n) in names.iter().enumerate() {
            if need.contains(n) && !bound.contains(n) {
                let (i, c) = (ident(n)?, ix(c));
                out.extend(quote!(let #i: Real = #arr[#c];));
                bound.push(n.clone());
            }
        }
    }
    for (name, e) in &derived {
        if need.contains(*name) && !bound.iter().any(|b| b == name) {
            let i = ident(name)?;
            let v = em.expr(e)?;
            out.extend(em.flush());
            out.extend(quote!(let #i: Real = #v;));
            bound.push(name.to_string());
        }
    }
    match need.iter().find(|n| !bound.contains(*n)) {
        Some(missing) => Err(format!(
            "the observers use `{missing}`, which no sample gives"
        )),
        None => Ok((out, bound)),
    }
}

fn inputs(
    em: &Emitter,
    d: &Design,
    need: &BTreeSet<String>,
    lifted: &Lifted,
) -> Result<InputsCode, String> {
    let derived = d.derived();
    em.reset_for(
        derived
            .iter()
            .map(|(_, e)| *e)
            .chain(lifted.iter().map(|(_, e)| e)),
    );
    let (mut body, mut names) = bind(em, d, need)?;
    for (id, e) in lifted {
        let v = em.expr(e)?;
        body.extend(em.flush());
        body.extend(quote!(let #id: Real = #v;));
    }
    let with_u = with_inputs(em, d, &names, lifted)?;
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
        /// The values the observers read at one time.
        #[derive(Debug, Clone, Copy, PartialEq)]
        pub struct Inputs {
            #( #[doc = #docs] pub #fields: Real, )*
        }

        impl Inputs {
            /// From the outputs, inputs and signals at one time.
            #[inline]
            pub fn new(y: [Real; NY], u: [Real; NU], rho: [Real; NR]) -> Inputs {
                #body
                Inputs { #(#fields),* }
            }

            /// These inputs with u, and what depends on it, from window sample `j`.
            #[inline]
            fn with_u(mut self, win: &Window, j: usize) -> Inputs {
                #with_u
                self
            }
        }
    };
    Ok(InputsCode { tokens, names })
}

/// The assignments that recompute u and everything depending on it from window sample `j`.
fn with_inputs(
    em: &Emitter,
    d: &Design,
    names: &[String],
    lifted: &Lifted,
) -> Result<TokenStream, String> {
    let mut dep: BTreeSet<String> = d.inputs.iter().cloned().collect();
    let uses = |e: &Expr, dep: &BTreeSet<String>| e.names().iter().any(|n| dep.contains(n));
    em.reset();
    let mut out = TokenStream::new();
    // The expressions read the names as locals: bind the fields they need first.
    let mut body = TokenStream::new();
    let mut read = BTreeSet::new();
    let first = d.outputs.len() + d.signals.len();
    for (c, n) in d.inputs.iter().enumerate() {
        if names.contains(n) {
            let (i, c) = (ident(n)?, ix(first + c));
            body.extend(quote!(let #i: Real = win.get(#c, j); self.#i = #i;));
        }
    }
    let assign =
        |id: TokenStream, e: &Expr, body: &mut TokenStream, read: &mut BTreeSet<String>| {
            free_names(e, em.params, read);
            let v = em.expr(e)?;
            body.extend(em.flush());
            body.extend(quote!(let #id: Real = #v; self.#id = #id;));
            Ok::<(), String>(())
        };
    for (n, e) in d.derived() {
        if names.iter().any(|x| x == n) && uses(e, &dep) {
            dep.insert(n.to_string());
            let i = ident(n)?;
            assign(quote!(#i), e, &mut body, &mut read)?;
        }
    }
    for (i, e) in lifted {
        if uses(e, &dep) {
            assign(quote!(#i), e, &mut body, &mut read)?;
        }
    }
    for n in read.iter().filter(|n| !dep.contains(*n)) {
        let i = ident(n)?;
        out.extend(quote!(let #i: Real = self.#i;));
    }
    out.extend(body);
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
pub(crate) fn module(design: &Design, model: &Model, o: &Options) -> Result<TokenStream, String> {
    let evaluated = design.for_evaluation();
    let d = &evaluated;
    let name = o.module.clone().unwrap_or_else(|| model.name.clone());
    let modname = syn::parse_str::<Ident>(&name).map_err(|_| {
        format!("the model name `{name}` is not a Rust identifier; give `module = NAME`")
    })?;
    let real = match o.float {
        Float::F64 => quote!(f64),
        Float::F32 => quote!(f32),
    };
    let em = Emitter::new(&d.parameters);
    let mut items = TokenStream::new();
    let mut need = BTreeSet::new();
    let mut lifted = Vec::new();
    let mut cores = Vec::new();
    for od in &d.observers {
        let fb = od
            .feedback
            .as_ref()
            .ok_or_else(|| format!("fault `{}` has no feedback design", od.fault))?;
        let drift = o.drift_free || od.identification.law == crate::model::Law::DriftFree;
        let oc = ObserverCode::new(d, od, fb, &em, (o.correction, drift));
        let (tokens, used, l) = observer_items(&oc)?;
        items.extend(tokens);
        need.extend(used);
        lifted.extend(l);
        cores.push((ident(&od.fault)?, oc.len(), od.order));
    }
    for (id, e) in &lifted {
        need.remove(&id.to_string());
        need.extend(
            e.names()
                .into_iter()
                .filter(|n| !d.parameters.contains_key(n)),
        );
    }
    let inputs_code = inputs(&em, d, &need, &lifted)?;
    items.extend(inputs_code.tokens);
    items.extend(frame(d, &inputs_code.names));
    items.extend(composite(&cores));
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
    let variant = if o.correction {
        "with the Φ̇x correction"
    } else {
        "without the Φ̇x correction (the paper's frozen observer)"
    };
    let doc = docs(&format!(
        "The fault-identification observers of model `{}`, generated by `lda-macros` from\n\
         `{file}` ({variant}, {} RK4 step(s) per sample interval).\n\n\
         [`Bank`] runs them all, `D1`, `D2`, … one each: start on the first sample, then step\n\
         once per sample; an estimate comes three samples late, when the samples around its\n\
         interval are known. The stepping is `lda_kernel`'s; this module holds the model's\n\
         arithmetic. No heap, no solver at run time.",
        d.model,
        o.substeps.max(1)
    ));
    let channels = ix(d.outputs.len() + d.signals.len() + d.inputs.len());
    let measured = ix(d.outputs.len() + d.signals.len());
    Ok(quote! {
        #doc
        #[allow(non_snake_case, non_upper_case_globals, unused_variables, unused_parens, clippy::all)]
        pub mod #modname {
            use ::lda_kernel as kernel;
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
            /// One observer's output at one sample.
            pub type Estimate = kernel::Estimate<Real>;
            /// The last samples of every channel (outputs, signals, inputs).
            pub type Window = kernel::Window<Real, [[Real; kernel::WINDOW]; #channels]>;
            /// The interpolation of the outputs and signals on one interval.
            pub type Pieces = kernel::Pieces<Real, [kernel::Piece<Real>; #measured]>;
            /// Every observer of the model on one window, integrated as one system.
            pub type Bank = kernel::Bank<Real, Cores>;

            #items
        }
    })
}

/// The model's `Frame`: channels, interpolation, and the inputs at a time.
fn frame(d: &Design, names: &[String]) -> TokenStream {
    let used = |n: &String| names.contains(n);
    let interpolated: Vec<bool> = d.outputs.iter().chain(&d.signals).map(used).collect();
    let (ny, nr) = (d.outputs.len(), d.signals.len());
    // Channels by their index in the window: the outputs, the signals, the inputs.
    let at = |from: usize, n: usize| -> Vec<TokenStream> {
        (from..from + n)
            .map(|c| {
                let c = ix(c);
                quote!(win.at(p, &__x, #c, tau))
            })
            .collect()
    };
    let get = |from: usize, n: usize, j: TokenStream| -> Vec<TokenStream> {
        (from..from + n)
            .map(|c| {
                let c = ix(c);
                quote!(win.get(#c, #j))
            })
            .collect()
    };
    let (y_at, rho_at) = (at(0, ny), at(ny, nr));
    let u_i = get(ny + nr, d.inputs.len(), quote!(i));
    let (y_j, u_j, rho_j) = (
        get(0, ny, quote!(j)),
        get(ny + nr, d.inputs.len(), quote!(j)),
        get(ny, nr, quote!(j)),
    );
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
    // Channels no observer reads between samples are not interpolated.
    let y_at: Vec<TokenStream> = y_at
        .into_iter()
        .zip(&interpolated)
        .map(|(t, u)| if *u { t } else { quote!(0.0) })
        .collect();
    let rho_at: Vec<TokenStream> = rho_at
        .into_iter()
        .zip(&interpolated[d.outputs.len()..])
        .map(|(t, u)| if *u { t } else { quote!(0.0) })
        .collect();
    quote! {
        /// The model's channels and the inputs of its observers at one time.
        #[derive(Debug, Clone, Copy)]
        pub struct Frame;

        impl kernel::Frame<Real> for Frame {
            type Inputs = Inputs;
            type Channels = [[Real; kernel::WINDOW]; NY + NR + NU];
            type Pieces = [kernel::Piece<Real>; NY + NR];
            type Outputs = [Real; NY];
            type Controls = [Real; NU];
            type Signals = [Real; NR];
            type States = [Real; NX];
            const INTERPOLATED: &'static [bool] = &[#(#interpolated),*];
            const SUBSTEPS: usize = SUBSTEPS;

            #[inline]
            fn at(win: &Window, p: &Pieces, tau: Real, i: usize) -> Inputs {
                let __x = p.nodes(tau);
                Inputs::new([#(#y_at),*], [#(#u_i),*], [#(#rho_at),*])
            }

            #[inline]
            fn sample(win: &Window, j: usize) -> Inputs {
                Inputs::new([#(#y_j),*], [#(#u_j),*], [#(#rho_j),*])
            }

            #[inline]
            fn with_u(x: Inputs, win: &Window, j: usize) -> Inputs {
                x.with_u(win, j)
            }

            fn measured(y: &[Real; NY]) -> [Real; NX] {
                [#(#measured),*]
            }
        }
    }
}

/// `Cores`, every observer one after the other in one state.
fn composite(cores: &[(Ident, usize, usize)]) -> TokenStream {
    let mut at = 0;
    let mut parts = Vec::new();
    for (m, len, order) in cores {
        parts.push((m, ix(at), ix(at + len), ix(*order)));
        at += len;
    }
    let fields: Vec<&Ident> = parts.iter().map(|p| p.0).collect();
    let docs: Vec<String> = fields
        .iter()
        .map(|f| format!(" The observer of fault `{f}`."))
        .collect();
    let (from, to): (Vec<_>, Vec<_>) = parts.iter().map(|p| (p.1.clone(), p.2.clone())).unzip();
    let orders: Vec<_> = parts.iter().map(|p| p.3.clone()).collect();
    let nth: Vec<_> = (0..parts.len()).map(ix).collect();
    let next: Vec<_> = (1..=parts.len()).map(ix).collect();
    let (total, work) = (ix(at), ix(5 * at));
    quote! {
        /// Every observer of the model, one after the other in one state.
        #[derive(Debug, Clone, Copy, PartialEq)]
        pub struct Cores {
            #( #[doc = #docs] pub #fields: #fields::Core, )*
        }

        impl kernel::Observers<Real> for Cores {
            type Frame = Frame;
            type State = [Real; #total];
            type Work = [Real; #work];
            type Estimates = [Estimate; NF];
            type Alarms = [kernel::Alarm<Real>; NF];
            const FAULTS: &'static [&'static str] = &FAULTS;
            const SLOTS: &'static [kernel::Slot] = &[#(kernel::Slot { offset: #from, order: #orders }),*];

            fn start(win: &Window, x0: &[Real], s: &mut [Real]) -> Cores {
                Cores { #( #fields: kernel::Observers::start(win, x0, &mut s[#from..#to]), )* }
            }

            #[inline]
            fn rate(x: &Inputs, s: &[Real], out: &mut [Real]) {
                #( <#fields::Core as kernel::Observers<Real>>::rate(x, &s[#from..#to], &mut out[#from..#to]); )*
            }

            fn estimate(&mut self, x: &Inputs, s: &[Real], t: Real, out: &mut [Estimate]) {
                #( kernel::Observers::estimate(&mut self.#fields, x, &s[#from..#to], t, &mut out[#nth..#next]); )*
            }
        }
    }
}

/// The module of one observer with its `Core`, the observer type, and the input names
/// and lifted subexpressions it uses.
fn observer_items(oc: &ObserverCode) -> Result<(TokenStream, BTreeSet<String>, Lifted), String> {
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
    let (start, mut used) = oc.start()?;
    let (rate, needs) = oc.rate()?;
    let (estimate, est_used) = oc.estimate()?;
    used.extend(needs.names);
    used.extend(est_used);
    let (len, k) = (ix(oc.len()), ix(od.order));
    let est_type = if oc.drift_free() {
        let (n, n2) = (ix(oc.nuisances() + 1), ix((oc.nuisances() + 1).pow(2)));
        quote!(kernel::DriftFree<Real, [Real; #n], [Real; #n2]>)
    } else {
        quote!(kernel::Estimator<Real>)
    };
    let law = &od.identification;
    let fault = &od.fault;
    let from = match law.from {
        crate::identify::Source::Integral => "the integral of the residual",
        crate::identify::Source::Residual => "the residual",
    };
    let doc = docs(&format!(
        "The observer of fault `{fault}` (order {}): identifies `{}` ({}) from {from};\n\
         the fault enters chain row {}.",
        od.order,
        law.size,
        law.unit,
        od.entry_row + 1
    ));
    let modoc = format!(" Internals of the observer of fault `{fault}`.");
    let items = quote! {
        #[doc = #modoc]
        pub mod #m {
            use super::*;
            /// Length of the state: x* (order), z, and the regressor filter.
            pub const LEN: usize = #len;

            #doc
            #[derive(Debug, Clone, Copy, PartialEq)]
            pub struct Core {
                est: #est_type,
            }

            impl kernel::Observers<Real> for Core {
                type Frame = Frame;
                type State = [Real; LEN];
                type Work = [Real; 5 * LEN];
                type Estimates = [Estimate; 1];
                type Alarms = [kernel::Alarm<Real>; 1];
                const FAULTS: &'static [&'static str] = &[#fault];
                const SLOTS: &'static [kernel::Slot] = &[kernel::Slot { offset: 0, order: #k }];
                #start
                #[inline]
                #rate
                #estimate
            }
        }

        #doc
        pub type #t = kernel::Bank<Real, #m::Core>;
    };
    Ok((items, used, needs.lifted))
}
