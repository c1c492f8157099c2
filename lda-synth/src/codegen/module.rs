//! The emitted module: constants, the model's `Frame` and `Inputs`, one `Core` per observer,
//! their composite, and the bank types of `lda_kernel`.

use super::error::EmitError;
use super::expr::{free_names, ident, Emitter};
use super::observer::{ix, Lifted, ObserverCode};
use super::options::{Float, Options};
use crate::design::Design;
use crate::lang::expr::Expr;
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
) -> Result<(TokenStream, Vec<String>), EmitError> {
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
        Some(missing) => Err(EmitError::Unsampled(missing.to_string())),
        None => Ok((out, bound)),
    }
}

fn inputs(
    em: &Emitter,
    d: &Design,
    need: &BTreeSet<String>,
    lifted: &Lifted,
) -> Result<InputsCode, EmitError> {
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
) -> Result<TokenStream, EmitError> {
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
            Ok::<(), EmitError>(())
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

/// The unit of a state, input, signal or named expression `name` as the model file gives it,
/// and its description ("unspecified" and "" where the file gives none).
fn unit_of(model: &Model, name: &str) -> (String, String) {
    let found = model
        .states
        .iter()
        .chain(&model.inputs)
        .find(|v| v.name == name)
        .map(|v| (v.unit.clone(), v.description.clone()))
        .or_else(|| {
            model
                .signals
                .iter()
                .find(|q| q.name == name)
                .map(|q| (q.unit.clone(), q.description.clone()))
        })
        .or_else(|| {
            model
                .expressions
                .iter()
                .find(|e| e.name == name)
                .map(|e| (e.unit.clone(), e.description.clone()))
        });
    let (unit, description) = found.unwrap_or_default();
    (unit_or_unspecified(&unit), description)
}

fn unit_or_unspecified(unit: &str) -> String {
    if unit.trim().is_empty() {
        "unspecified".to_string()
    } else {
        unit.to_string()
    }
}

/// `text` fit for one cell of a Markdown table.
fn cell(text: &str) -> String {
    text.replace('|', "\\|").replace(['\n', '\r'], " ")
}

/// A pole as `-90` or `-50+20i` (three decimals).
fn pole(p: &crate::design::feedback::Complex64) -> String {
    let num = |v: f64| {
        let r = (v * 1e3).round() / 1e3;
        format!("{r}")
    };
    if p.im == 0.0 {
        num(p.re)
    } else {
        format!(
            "{}{}{}i",
            num(p.re),
            if p.im < 0.0 { "-" } else { "+" },
            num(p.im.abs())
        )
    }
}

/// The identification law of one observer in words: how d̂ is formed, and what divides it.
fn law_text(
    od: &crate::design::ObserverDesign,
    model: &Model,
    drift: bool,
    nuisances: usize,
) -> String {
    let law = &od.identification;
    let regressor = model
        .faults
        .iter()
        .find(|f| f.name == od.fault)
        .map_or_else(|| law.regressor.to_string(), |f| f.regressor.src.clone());
    let additive = match law.from {
        crate::design::identify::Source::Integral => {
            "the additive estimate d̂ = z/(f_v T₀) of the integral scheme (z the integral of \
             the residual, eq. 21)"
        }
        crate::design::identify::Source::Residual => {
            "the additive estimate d̂ = T r/f_v of the proportional scheme (r the residual, \
             eq. 24)"
        }
    };
    if drift {
        format!(
            "by the drift-free law (`lda_kernel::drift`): {additive}, regressed on the \
             lag-matched regressor ψ_f of ψ = `{regressor}` and on {nuisances} nuisance \
             signal(s), so that a constant sensor bias or open-loop offset is not taken for \
             the fault"
        )
    } else {
        format!(
            "as d̂/ψ_f: {additive}, divided by the lag-matched regressor ψ_f of \
             ψ = `{regressor}` (eq. 25)"
        )
    }
}

/// The contract of the module: the order and units of every array, the estimates, the
/// latency, the start-up, and the sample interval. `read`: the names the observers read.
fn contract(
    d: &Design,
    model: &Model,
    o: &Options,
    read: &[String],
    laws: &[(bool, usize)],
) -> String {
    let mut s = String::new();
    let table = |s: &mut String, names: &[String], extra: &dyn Fn(&str) -> String| {
        s.push_str("| # | name | unit | description |\n|---|---|---|---|\n");
        for (i, n) in names.iter().enumerate() {
            let (unit, description) = unit_of(model, n);
            let more = extra(n);
            let description = match (description.is_empty(), more.is_empty()) {
                (_, true) => description,
                (true, false) => more,
                (false, false) => format!("{description}; {more}"),
            };
            s.push_str(&format!(
                "| {i} | `{n}` | {} | {} |\n",
                cell(&unit),
                cell(&description)
            ));
        }
    };
    let none = |_: &str| String::new();
    s.push_str(
        "# Contract\n\n\
         Every array is in the order below; the constants [`OUTPUTS`], [`INPUTS`], \
         [`SIGNALS`], [`STATES`], [`FAULTS`] give the names and [`OUTPUT_UNITS`], \
         [`INPUT_UNITS`], [`SIGNAL_UNITS`], [`STATE_UNITS`], [`FAULT_UNITS`] the units, as the \
         model file gives them (\"unspecified\" where it gives none). Times (`t0`, `dt`, \
         the hold times) are in seconds.\n\n",
    );
    s.push_str(&format!(
        "## `y`: the outputs, `[Real; NY]` (NY = {})\n\n",
        d.outputs.len()
    ));
    table(&mut s, &d.outputs, &none);
    s.push_str(&format!(
        "\n## `u`: the inputs, `[Real; NU]` (NU = {})\n\n\
         The input applied from this sample to the next (zero-order hold, as a digital \
         controller holds it).\n\n",
        d.inputs.len()
    ));
    table(&mut s, &d.inputs, &none);
    s.push_str(&format!(
        "\n## `signals`: the exogenous signals ρ, `[Real; NR]` (NR = {})\n\n\
         Measured at the same instants as `y`. Every signal the observers read must be \
         supplied, derivatives included: the observers do not differentiate the signals.\n\n",
        d.signals.len()
    ));
    let signal_note = |n: &str| {
        let mut notes = Vec::new();
        if let Some(of) = model
            .signals
            .iter()
            .find(|q| q.derivative.as_deref() == Some(n))
        {
            notes.push(format!("the time derivative of `{}`", of.name));
        }
        if !read.iter().any(|r| r == n) {
            notes.push("not read by these observers (any finite value)".to_string());
        }
        notes.join("; ")
    };
    table(&mut s, &d.signals, &signal_note);
    let measured: Vec<&String> = d.states.iter().filter(|x| d.outputs.contains(x)).collect();
    let unmeasured: Vec<String> = d
        .states
        .iter()
        .filter(|x| !d.outputs.contains(x))
        .map(|x| format!("`{x}`"))
        .collect();
    s.push_str(&format!(
        "\n## `x0`: the states, `[Real; NX]` (NX = {})\n\n\
         The state estimate of [`Bank::with_state`]. [`Bank::new`] takes the measured states \
         ({}) from `y` and starts {} at 0.\n\n",
        d.states.len(),
        if measured.is_empty() {
            "none".to_string()
        } else {
            measured
                .iter()
                .map(|x| format!("`{x}`"))
                .collect::<Vec<_>>()
                .join(", ")
        },
        if unmeasured.is_empty() {
            "none".to_string()
        } else {
            format!("the others ({})", unmeasured.join(", "))
        },
    ));
    table(&mut s, &d.states, &none);
    s.push_str(&format!(
        "\n## Estimates: one per fault, `[Estimate; NF]` (NF = {}) in the order of [`FAULTS`]\n\n\
         `size` is the fault's physical change in [`FAULT_UNITS`], `excited` whether it was \
         computed at this sample (false: held), `additive` the additive fault d̂ in the state \
         equation of its entry row, `residual` r = N y − x*₁, `alarm` the decision set by \
         `lda_kernel::ObserverBank::set_alarm` (off by default).\n\n\
         | # | fault | size | unit | identified | held while | hold | closed-loop poles (1/s) |\n\
         |---|---|---|---|---|---|---|---|\n",
        d.observers.len()
    ));
    let mut fastest: Option<(f64, &str)> = None;
    for (i, (od, (drift, nuis))) in d.observers.iter().zip(laws).enumerate() {
        let law = &od.identification;
        let excitation = model
            .faults
            .iter()
            .find(|f| f.name == od.fault)
            .map_or_else(|| law.excitation.to_string(), |f| f.excitation.src.clone());
        let poles = od.feedback.as_ref().map_or_else(String::new, |fb| {
            for p in &fb.poles {
                if fastest.is_none_or(|(m, _)| p.norm() > m) {
                    fastest = Some((p.norm(), od.fault.as_str()));
                }
            }
            fb.poles.iter().map(pole).collect::<Vec<_>>().join(", ")
        });
        s.push_str(&format!(
            "| {i} | `{}` | `{}` | {} | {} | \\|`{}`\\| < {} | {} s | {} |\n",
            od.fault,
            cell(&law.size),
            cell(&unit_or_unspecified(&law.unit)),
            cell(&law_text(od, model, *drift, *nuis)),
            cell(&excitation),
            format_sig(law.min_excitation),
            law.hold_s,
            poles
        ));
    }
    let substeps = o.substeps.max(1);
    s.push_str(
        "\n# Timing\n\n\
         - **Start**: [`Bank::new`]`(t0, &y, &u, &signals)` on the first sample (or \
         [`Bank::with_state`] with a state estimate `x0`), then [`Bank::step`]`(&y, &u, \
         &signals, dt)` once per sample.\n\
         - **Latency**: an estimate comes [`LATENCY`] samples late, once the samples around \
         its interval are known: the k-th step after `new` returns the estimate at sample \
         max(0, k − LATENCY), time t0 + (k − LATENCY)·dt at a constant dt. The first LATENCY \
         steps repeat the estimate of the first sample, from the initial state.\n\
         - **Start-up**: every size starts at 0 and is held (`excited == false`) while its \
         excitation is below the threshold of the table above, for its hold time after, and \
         where the quotient is not finite; the held value is the last size computed. A wrong \
         initial value of a state no output measures (`new` starts them at 0) decays with \
         the closed-loop poles, or stays as an offset of the estimate where an open-loop row \
         integrates it: where the state is known, start with `with_state`.\n",
    );
    let stable = fastest.map_or_else(String::new, |(m, f)| {
        let h = 2.785 / m;
        format!(
            " The fastest closed-loop pole here is |λ| = {} 1/s (`{f}`): dt/SUBSTEPS < {} s \
             for stability, several times less for accuracy.",
            (m * 1e3).round() / 1e3,
            format_sig(h)
        )
    });
    s.push_str(&format!(
        "- **dt**: the time since the previous sample, positive and finite. It may change \
         from sample to sample (the window keeps the sample times); at a constant dt the sample \
         times are t0 + k·dt, computed as such (no accumulated round-off). Each interval is integrated by \
         {substeps} RK4 step(s) of dt/SUBSTEPS ([`SUBSTEPS`]), stable on the closed loop for \
         |λ|·dt/SUBSTEPS < 2.78 (RK4 on the negative real axis).{stable}\n\
         - **dt in f32**: where the sample period is not exact in f32 (1/20 000 s is not), step \
         with [`Bank::step_period`]`(&y, &u, &signals, kernel::Period::from_f64(period))`: \
         the state then advances by the period itself, not by its rounding (2.6·10⁻⁸ relative \
         for 5·10⁻⁵ s), which an observer integrating an unbounded angle open loop turns into \
         an error growing with the angle.\n"
    ));
    s
}

/// `v` with three significant digits.
fn format_sig(v: f64) -> String {
    if !v.is_finite() || v <= 0.0 {
        return format!("{v}");
    }
    let e = v.log10().floor() as i32;
    let r = if e >= 2 {
        let unit = 10f64.powi(e - 2);
        (v / unit).round() * unit
    } else {
        let scale = 10f64.powi(2 - e);
        (v * scale).round() / scale
    };
    format!("{r}")
}

fn str_array(items: &[String]) -> TokenStream {
    let n = ix(items.len());
    quote!([&str; #n] = [#(#items),*])
}

/// One `#[doc]` attribute per line of `text` (so formatters keep `///` comments).
fn docs(text: &str) -> TokenStream {
    let lines = wrap(text, 92).into_iter().map(|l| format!(" {l}"));
    quote!(#(#[doc = #lines])*)
}

/// One inner `#![doc]` attribute per line of `text` (`//!`: the docs of the module they open,
/// whose items its links name).
fn inner_docs(text: &str) -> TokenStream {
    let lines = wrap(text, 92)
        .into_iter()
        .map(|l| if l.is_empty() { l } else { format!(" {l}") });
    quote!(#(#![doc = #lines])*)
}

/// `text` with its prose lines wrapped at `width` characters: table rows stay whole, the
/// continuation of a list item is indented.
fn wrap(text: &str, width: usize) -> Vec<String> {
    let mut out = Vec::new();
    for line in text.lines() {
        if line.starts_with('|') || line.chars().count() <= width {
            out.push(line.to_string());
            continue;
        }
        let indent = if line.starts_with("- ") { "  " } else { "" };
        let mut cur = String::new();
        for word in line.split(' ') {
            let len = cur.chars().count() + 1 + word.chars().count();
            if !cur.trim().is_empty() && len > width {
                out.push(std::mem::take(&mut cur));
                cur.push_str(indent);
            } else if !cur.is_empty() && cur != indent {
                cur.push(' ');
            }
            cur.push_str(word);
        }
        out.push(cur);
    }
    out
}

/// The whole module.
pub(crate) fn module(
    design: &Design,
    model: &Model,
    o: &Options,
) -> Result<TokenStream, EmitError> {
    let evaluated = design.for_evaluation();
    let d = &evaluated;
    let name = o.module.clone().unwrap_or_else(|| model.name.clone());
    let modname =
        syn::parse_str::<Ident>(&name).map_err(|_| EmitError::ModuleName(name.clone()))?;
    let real = match o.float {
        Float::F64 => quote!(f64),
        Float::F32 => quote!(f32),
    };
    let em = Emitter::new(&d.parameters);
    let mut items = TokenStream::new();
    let mut need = BTreeSet::new();
    let mut lifted = Vec::new();
    let mut cores = Vec::new();
    let mut laws = Vec::new();
    for od in &d.observers {
        let fb = od
            .feedback
            .as_ref()
            .ok_or_else(|| EmitError::NoFeedback(od.fault.clone()))?;
        let drift = o.drift_free || od.identification.law == crate::model::Law::DriftFree;
        let oc = ObserverCode::new(d, od, fb, &em, (o.correction, drift));
        laws.push((oc.drift_free(), oc.nuisances()));
        let (tokens, used, l) = observer_items(&oc, model)?;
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
    let doc = inner_docs(&format!(
        "The fault-identification observers of model `{}`, generated by `lda-macros` from \
         `{file}` ({variant}, {} RK4 step(s) per sample interval).\n\n\
         [`Bank`] runs them all, {} one each: start on the first sample, then step once per \
         sample. The stepping is `lda_kernel`'s; this module holds the model's arithmetic. No \
         heap, no solver at run time.\n\n{}",
        d.model,
        o.substeps.max(1),
        cores
            .iter()
            .map(|(m, _, _)| format!("[`{}`]", camel(&m.to_string())))
            .collect::<Vec<_>>()
            .join(", "),
        contract(d, model, o, &inputs_code.names, &laws)
    ));
    let unit_array = |names: &[String]| {
        str_array(
            &names
                .iter()
                .map(|n| unit_of(model, n).0)
                .collect::<Vec<_>>(),
        )
    };
    let (output_units, input_units, signal_units, state_units) = (
        unit_array(&d.outputs),
        unit_array(&d.inputs),
        unit_array(&d.signals),
        unit_array(&d.states),
    );
    let fault_units = str_array(
        &d.observers
            .iter()
            .map(|x| unit_or_unspecified(&x.identification.unit))
            .collect::<Vec<_>>(),
    );
    let channels = ix(d.outputs.len() + d.signals.len() + d.inputs.len());
    let measured = ix(d.outputs.len() + d.signals.len());
    Ok(quote! {
        #[allow(non_snake_case, non_upper_case_globals, unused_variables, unused_parens, clippy::all)]
        pub mod #modname {
            #doc
            use ::lda_kernel as kernel;
            /// The floating-point type of this module.
            pub type Real = #real;
            /// The model file the code was generated from.
            pub const MODEL_FILE: &str = #file;
            #source
            /// Output names: the order of `y`.
            pub const OUTPUTS: #outputs;
            /// Units of the outputs, as the model file gives them ("unspecified" where it gives none).
            pub const OUTPUT_UNITS: #output_units;
            /// Input names: the order of `u`.
            pub const INPUTS: #inputs;
            /// Units of the inputs, as the model file gives them ("unspecified" where it gives none).
            pub const INPUT_UNITS: #input_units;
            /// Signal names: the order of `signals` (ρ), derivatives included.
            pub const SIGNALS: #signals;
            /// Units of the signals, as the model file gives them ("unspecified" where it gives none).
            pub const SIGNAL_UNITS: #signal_units;
            /// State names: the order of `x0`.
            pub const STATES: #states;
            /// Units of the states, as the model file gives them ("unspecified" where it gives none).
            pub const STATE_UNITS: #state_units;
            /// Faults, one observer each, in the order of [`Bank::step`]'s estimates.
            pub const FAULTS: #faults;
            /// Units of each fault's `size` estimate, in the order of [`FAULTS`].
            pub const FAULT_UNITS: #fault_units;
            /// Samples an estimate comes late: [`Bank::step`] returns the estimate of the
            /// sample `LATENCY` samples before (`lda_kernel::LATENCY`).
            pub const LATENCY: usize = kernel::LATENCY;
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
fn observer_items(
    oc: &ObserverCode,
    model: &Model,
) -> Result<(TokenStream, BTreeSet<String>, Lifted), EmitError> {
    let od = oc.od;
    let m = ident(&od.fault)?;
    let tname = camel(&od.fault);
    if RESERVED.contains(&tname.as_str()) || tname.is_empty() {
        return Err(EmitError::ReservedType {
            fault: od.fault.clone(),
            name: tname,
        });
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
    let how = law_text(od, model, oc.drift_free(), oc.nuisances());
    let doc = docs(&format!(
        "The observer of fault `{fault}` (order {}, the fault entering chain row {}): \
         identifies `{}` ({}) {how}.",
        od.order,
        od.entry_row + 1,
        law.size,
        unit_or_unspecified(&law.unit),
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
