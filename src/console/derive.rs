//! The text of `lda derive`: per fault its observer (matrices, the chain row the fault
//! enters, nonlinear terms, reconstruction, eq. 8 residuals, closed forms), its feedback and
//! identification law; and the warnings of a design whose model-file poles do not fit.

use super::layout::{expressions, matrix, number_matrix};
use super::poles::{poles_text, stability_note};
use lda_runtime::out::format::six_digits;
use lda_synth::design::identify::Source;
use lda_synth::design::{Design, ObserverDesign};
use lda_synth::lang::expr::Expr;
use lda_synth::report::{DeriveReport, NumericJson, ObserverJson, Rows, SymbolicJson};
use lda_synth::synth::correction::CorrectionStatus;
use lda_synth::Model;
use std::fmt::Write;

/// The warnings of a design for stderr, one line per fault whose model-file poles or gains
/// do not fit its observer (`lda: warning: FILE: $.faults[i].gains: …`).
pub fn misfit_warnings(model: &Model, design: &Design) -> Vec<String> {
    design
        .observers
        .iter()
        .filter_map(ObserverDesign::feedback_misfit)
        .map(|flag| format!("lda: warning: {}: {flag}", model.file))
        .collect()
}

/// Print [`misfit_warnings`] on stderr.
pub fn warn_misfits(model: &Model, design: &Design) {
    for w in misfit_warnings(model, design) {
        eprintln!("{w}");
    }
}

/// The report of `lda derive`.
pub fn text(model: &Model, r: &DeriveReport) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "model {} ({}){}",
        r.model,
        model.file,
        prefixed(": ", &model.description)
    );
    let _ = writeln!(
        out,
        "states x = [{}], outputs y = [{}], inputs u = [{}]",
        r.states.join(", "),
        r.outputs.join(", "),
        r.inputs.join(", ")
    );
    let signals: Vec<String> = model
        .signals
        .iter()
        .map(|s| s.name.as_str())
        .chain(model.expressions.iter().map(|e| e.name.as_str()))
        .filter_map(|n| r.point.get(n).map(|v| format!("{n} = {}", six_digits(*v))))
        .collect();
    if !signals.is_empty() {
        let _ = writeln!(out, "at the point: {}", signals.join(", "));
    }
    for o in &r.observers {
        out.push('\n');
        observer(&mut out, model, o);
        let d = r
            .design
            .as_ref()
            .and_then(|d| d.observers.iter().find(|x| x.fault == o.fault));
        if let Some(d) = d {
            identification(&mut out, d);
        }
    }
    if let Some(d) = r.design.as_ref().filter(|d| !d.rates.is_empty()) {
        let _ = writeln!(out, "\nrates used by the corrections:");
        for (n, e) in &d.rates {
            let _ = writeln!(out, "  {n} = {e}");
        }
    }
    out
}

/// `e` with its numbers at the six significant digits of the matrices beside it: the text
/// view reads `1000*(…)` where the numeric synthesis left 1000.0000000000003 (the JSON keeps
/// every digit).
fn to_six_digits(e: &Expr) -> Expr {
    match e {
        Expr::Num(v) => Expr::Num(six_digits(*v).parse().unwrap_or(*v)),
        Expr::Name(_) => e.clone(),
        Expr::Neg(a) => Expr::Neg(Box::new(to_six_digits(a))),
        Expr::Bin(op, a, b) => {
            Expr::Bin(*op, Box::new(to_six_digits(a)), Box::new(to_six_digits(b)))
        }
        Expr::Call(f, args) => Expr::Call(*f, args.iter().map(to_six_digits).collect()),
    }
}

/// Feedback, identification law, correction and flags of one observer design.
fn identification(out: &mut String, d: &ObserverDesign) {
    if let Some(f) = &d.feedback {
        let t: Vec<String> = f.gains.iter().map(|x| six_digits(*x)).collect();
        let _ = writeln!(
            out,
            "  feedback ({}): poles {}, T = [{}]{}",
            f.scheme,
            poles_text(&f.poles).join(", "),
            t.join(", "),
            stability_note(&f.poles, f.stable)
        );
    }
    let l = &d.identification;
    let law = if l.from == Source::Integral {
        "∫r/(f_v T0)"
    } else {
        "T r/f_v"
    };
    let _ = writeln!(
        out,
        "  identification: {} = d/({}), d = {law}; held while |{}| < {} and {} s after",
        l.size,
        l.regressor,
        l.excitation,
        six_digits(l.min_excitation),
        six_digits(l.hold_s)
    );
    drift_free(out, d);
    correction(out, d);
    for f in &d.flags {
        let _ = writeln!(out, "  note: {f}");
    }
}

/// The Φ̇x correction of one observer design.
fn correction(out: &mut String, d: &ObserverDesign) {
    let c = &d.correction;
    match c.status {
        CorrectionStatus::Exact => {
            let _ = writeln!(out, "  Φ̇x correction: P_x x* + P_y y");
            matrix(out, "    ", "P_x", &expressions(&c.px));
            matrix(out, "    ", "P_y", &expressions(&c.py));
        }
        CorrectionStatus::NoneNeeded => {
            let _ = writeln!(out, "  Φ̇x correction: none needed (Φ is constant)");
        }
        CorrectionStatus::Unavailable => {
            let reason = c.reason.as_ref().map(ToString::to_string);
            let _ = writeln!(
                out,
                "  Φ̇x correction: unavailable ({})",
                reason.unwrap_or_default()
            );
        }
    }
}

/// The drift-free law: which law the model chose, and the nuisance signals it regresses on.
fn drift_free(out: &mut String, d: &ObserverDesign) {
    let l = &d.identification;
    let names: Vec<&str> = d.nuisance.signals.iter().map(|n| n.name.as_str()).collect();
    let law = match l.law {
        lda_synth::model::Law::Divide => "divide (the model file's default; a scenario variant `drift_free` or `observers!(…, identification = drift_free)` runs the drift-free law)",
        lda_synth::model::Law::DriftFree => "drift_free",
    };
    let _ = writeln!(out, "  law: {law}");
    if names.is_empty() {
        let _ = writeln!(
            out,
            "  drift-free: no nuisance signal (no bias drifts here): the divide law"
        );
    } else {
        let _ = writeln!(
            out,
            "  drift-free: size = (d − Σ ĉ_i s_i)/ψ_f, ĉ jointly with θ by least squares (θ may move on τ = {} s); s_i = the response of d to: {}",
            six_digits(l.tracking_s),
            names.join(", ")
        );
    }
}

/// One fault's observer, or why it has none.
fn observer(out: &mut String, model: &Model, o: &ObserverJson) {
    let desc = model
        .faults
        .iter()
        .find(|f| f.name == o.fault)
        .map(|f| f.description.as_str())
        .unwrap_or("");
    let desc = if desc.is_empty() {
        String::new()
    } else {
        format!(" ({desc})")
    };
    let (Some(order), Some(n)) = (o.order, &o.numeric) else {
        let _ = writeln!(out, "fault {}{desc}: NO OBSERVER", o.fault);
        if let Some(e) = &o.explanation {
            let _ = writeln!(out, "  {e}");
        }
        let reason = o.reason.as_ref().map(ToString::to_string);
        let _ = writeln!(out, "  {}", reason.unwrap_or_default());
        return;
    };
    let _ = writeln!(out, "fault {}{desc}: observer of order {order}", o.fault);
    numeric(out, n);
    if let Some(sym) = &o.symbolic {
        symbolic(out, sym);
    }
    let c = &n.choice;
    let _ = writeln!(
        out,
        "  solution space: dimension {} ({}); rank margin {:.1e} kept / {:.1e} dropped",
        c.feasible_dim, c.note, c.smallest_kept_sv, c.largest_dropped_sv
    );
    if let Some(line) = outputs_read(model, n) {
        let _ = writeln!(out, "{line}");
    }
}

/// Where the observer reads fewer outputs than the model has (the others are zero in N and
/// M*), which it reads and how to choose: a fault's `outputs` in the model file.
fn outputs_read(model: &Model, n: &NumericJson) -> Option<String> {
    let used = |j: usize| {
        n.N.get(j).is_some_and(|x| *x != 0.0)
            || n.Mstar.iter().any(|r| r.get(j).is_some_and(|x| *x != 0.0))
    };
    let read: Vec<&str> = (0..model.outputs.len())
        .filter(|&j| used(j))
        .map(|j| model.outputs[j].as_str())
        .collect();
    (read.len() < model.outputs.len()).then(|| {
        format!(
            "  reads the outputs {} of {} (N and M* are zero for the others; the fault's \
             `outputs` in the model file sets which it may use)",
            read.join(", "),
            model.outputs.join(", ")
        )
    })
}

/// The numeric observer: its matrices, the chain row the fault enters, the nonlinear terms,
/// the reconstruction of the states it needs and its eq. 8 residuals.
fn numeric(out: &mut String, n: &NumericJson) {
    let pairs: [(&str, &Rows); 4] = [
        ("Phi", &n.Phi),
        ("Fstar", &n.Fstar),
        ("Mstar", &n.Mstar),
        ("Gstar", &n.Gstar),
    ];
    number_matrix(out, "N", std::slice::from_ref(&n.N));
    for (name, m) in pairs {
        number_matrix(out, name, m);
    }
    for (i, e) in n.Bstar.iter().enumerate() {
        let label = if i == 0 { "Bstar =" } else { "" };
        let _ = writeln!(out, "  {label:<9}[ {} ]", to_six_digits(e));
    }
    let _ = writeln!(
        out,
        "  the fault enters chain row v = {} with f_v = {}",
        n.entry_row + 1,
        six_digits(n.fv)
    );
    for t in &n.nonlinear {
        let missing = prefixed("; cannot compute ", &t.missing.join(", "));
        let depends = if t.depends_on.is_empty() {
            "no state".to_string()
        } else {
            t.depends_on.join(", ")
        };
        let _ = writeln!(
            out,
            "  B row {} ({}): {} (depends on {depends}{missing})",
            t.row, t.state, t.status
        );
    }
    for rc in &n.reconstruction {
        let _ = writeln!(
            out,
            "  reconstruction: {} = {}  (xs_i = x*_i, y_j = output j)",
            rc.state,
            combination(&rc.xstar, &rc.y)
        );
    }
    let e = &n.eq8_residual;
    let _ = writeln!(
        out,
        "  eq. 8 residual (relative): output {:.1e}, dynamics {:.1e}, input {:.1e}",
        e.output, e.dynamics, e.input
    );
}

/// `xs2 - 0.205945*y1`, coefficients rounded for reading.
fn combination(xstar: &[f64], y: &[f64]) -> String {
    let terms = xstar
        .iter()
        .enumerate()
        .map(|(i, c)| (*c, format!("xs{}", i + 1)));
    let terms = terms.chain(
        y.iter()
            .enumerate()
            .map(|(j, c)| (*c, format!("y{}", j + 1))),
    );
    let mut out = String::new();
    for (c, name) in terms.filter(|(c, _)| six_digits(*c) != "0" && six_digits(*c) != "-0") {
        let mag = six_digits(c.abs());
        let term = if mag == "1" {
            name
        } else {
            format!("{mag}*{name}")
        };
        out.push_str(match (out.is_empty(), c < 0.0) {
            (true, true) => "-",
            (true, false) => "",
            (false, true) => " - ",
            (false, false) => " + ",
        });
        out.push_str(&term);
    }
    if out.is_empty() {
        "0".into()
    } else {
        out
    }
}

/// `prefix` then `s`, or nothing where `s` is empty.
fn prefixed(prefix: &str, s: &str) -> String {
    if s.is_empty() {
        String::new()
    } else {
        format!("{prefix}{s}")
    }
}

/// The closed forms of one observer.
fn symbolic(out: &mut String, s: &SymbolicJson) {
    if let Some(e) = &s.symbolic_error {
        let _ = writeln!(out, "  closed form: none ({e})");
        return;
    }
    let _ = writeln!(out, "  closed forms:");
    if let Some(n) = &s.N_sym {
        matrix(out, "    ", "N", &expressions(std::slice::from_ref(n)));
    }
    let mats = [
        ("Phi", &s.Phi_sym),
        ("Fstar", &s.Fstar_sym),
        ("Mstar", &s.Mstar_sym),
        ("Gstar", &s.Gstar_sym),
    ];
    for (name, m) in mats {
        if let Some(m) = m {
            matrix(out, "    ", name, &expressions(m));
        }
    }
    if let Some(b) = &s.Bstar_sym {
        let cells: Vec<Vec<String>> = b.iter().map(|e| vec![e.to_string()]).collect();
        matrix(out, "    ", "Bstar", &cells);
    }
    for r in s.reconstruction_sym.iter().flatten() {
        let _ = writeln!(out, "    where {r}");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn b_star_reads_six_digits_in_text() {
        let e = Expr::parse("1000.0000000000003*(-M0*sign(w)/J) + 0.12345678*w")
            .unwrap_or_else(|e| panic!("{e}"));
        let text = to_six_digits(&e).to_string();
        assert!(text.starts_with("1000*"), "{text}");
        assert!(text.contains("0.123457*w"), "{text}");
        assert!(!text.contains("0000000000003"), "{text}");
    }
}
