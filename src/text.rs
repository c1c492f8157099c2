//! Text output for people: the same content as the JSON reports, laid out for reading.

use lda_synth::design::feedback::Complex64;
use lda_synth::design::identify::Source;
use lda_synth::design::{Design, ObserverDesign};
use lda_synth::diagnose::check::CheckOutcome;
use lda_synth::lang::expr::Expr;
use lda_synth::report::{DeriveReport, GainsReport, ObserverJson, Rows, SymbolicJson};
use lda_synth::synth::correction::CorrectionStatus;
use lda_synth::Model;
use std::fmt::Write;

/// A number in at most 6 significant digits, without trailing zeros.
pub fn num(x: f64) -> String {
    if x == 0.0 {
        return "0".into();
    }
    let a = x.abs();
    if !(1e-4..1e6).contains(&a) {
        return format!("{x:.5e}");
    }
    let digits = (5 - a.log10().floor() as i32).max(0) as usize;
    let s = format!("{x:.digits$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

fn matrix(out: &mut String, name: &str, rows: &Rows) {
    let cells: Vec<Vec<String>> = rows
        .iter()
        .map(|r| r.iter().map(|x| num(*x)).collect())
        .collect();
    string_matrix(out, "  ", name, &cells);
}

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
pub fn derive(model: &Model, r: &DeriveReport) -> String {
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
        .filter_map(|n| r.point.get(n).map(|v| format!("{n} = {}", num(*v))))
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

/// Feedback, identification law, correction and flags of one observer design.
fn identification(out: &mut String, d: &ObserverDesign) {
    if let Some(f) = &d.feedback {
        let poles: Vec<String> = f.poles.iter().filter(|p| p.im >= 0.0).map(pole).collect();
        let t: Vec<String> = f.gains.iter().map(|x| num(*x)).collect();
        let _ = writeln!(
            out,
            "  feedback ({}): poles {}, T = [{}]{}",
            f.scheme,
            poles.join(", "),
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
        num(l.min_excitation),
        num(l.hold_s)
    );
    drift_free(out, d);
    let c = &d.correction;
    match c.status {
        CorrectionStatus::Exact => {
            let _ = writeln!(out, "  Φ̇x correction: P_x x* + P_y y");
            string_matrix(out, "    ", "P_x", &strings(&c.px));
            string_matrix(out, "    ", "P_y", &strings(&c.py));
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
    for f in &d.flags {
        let _ = writeln!(out, "  note: {f}");
    }
}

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
    let pairs: [(&str, &Rows); 4] = [
        ("Phi", &n.Phi),
        ("Fstar", &n.Fstar),
        ("Mstar", &n.Mstar),
        ("Gstar", &n.Gstar),
    ];
    matrix(out, "N", &vec![n.N.clone()]);
    for (name, m) in pairs {
        matrix(out, name, m);
    }
    for (i, e) in n.Bstar.iter().enumerate() {
        let label = if i == 0 { "Bstar =" } else { "" };
        let _ = writeln!(out, "  {label:<9}[ {e} ]");
    }
    let _ = writeln!(
        out,
        "  the fault enters chain row v = {} with f_v = {}",
        n.entry_row + 1,
        num(n.fv)
    );
    for t in &n.nonlinear {
        let missing = if t.missing.is_empty() {
            String::new()
        } else {
            format!("; cannot compute {}", t.missing.join(", "))
        };
        let _ = writeln!(
            out,
            "  B row {} ({}): {} (depends on {}{missing})",
            t.row,
            t.state,
            t.status,
            join_or_none(&t.depends_on)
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
    if let Some(sym) = &o.symbolic {
        symbolic(out, sym);
    }
    let c = &n.choice;
    let _ = writeln!(
        out,
        "  solution space: dimension {} ({}); rank margin {:.1e} kept / {:.1e} dropped",
        c.feasible_dim, c.note, c.smallest_kept_sv, c.largest_dropped_sv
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
    for (c, name) in terms.filter(|(c, _)| num(*c) != "0" && num(*c) != "-0") {
        let sign = if c < 0.0 { " - " } else { " + " };
        let mag = num(c.abs());
        let term = if mag == "1" {
            name
        } else {
            format!("{mag}*{name}")
        };
        out.push_str(if out.is_empty() {
            if c < 0.0 {
                "-"
            } else {
                ""
            }
        } else {
            sign
        });
        out.push_str(&term);
    }
    if out.is_empty() {
        "0".into()
    } else {
        out
    }
}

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
        string_matrix(out, "    ", "N", &strings(std::slice::from_ref(n)));
    }
    let mats = [
        ("Phi", &s.Phi_sym),
        ("Fstar", &s.Fstar_sym),
        ("Mstar", &s.Mstar_sym),
        ("Gstar", &s.Gstar_sym),
    ];
    for (name, m) in mats {
        if let Some(m) = m {
            string_matrix(out, "    ", name, &strings(m));
        }
    }
    if let Some(b) = &s.Bstar_sym {
        string_matrix(
            out,
            "    ",
            "Bstar",
            &b.iter().map(|e| vec![e.to_string()]).collect::<Vec<_>>(),
        );
    }
    for r in s.reconstruction_sym.iter().flatten() {
        let _ = writeln!(out, "    where {r}");
    }
}

/// Expressions as the cells of a matrix.
fn strings(rows: &[Vec<Expr>]) -> Vec<Vec<String>> {
    rows.iter()
        .map(|r| r.iter().map(Expr::to_string).collect())
        .collect()
}

/// A labelled matrix of right-aligned cells, indented by `indent`.
fn string_matrix(out: &mut String, indent: &str, name: &str, rows: &[Vec<String>]) {
    let width = rows
        .iter()
        .flatten()
        .map(|c| c.chars().count())
        .max()
        .unwrap_or(1);
    for (i, row) in rows.iter().enumerate() {
        let label = if i == 0 {
            format!("{name} =")
        } else {
            String::new()
        };
        let body: Vec<String> = row.iter().map(|c| format!("{c:>width$}")).collect();
        let _ = writeln!(out, "{indent}{label:<9}[ {} ]", body.join("  "));
    }
}

fn join_or_none(v: &[String]) -> String {
    if v.is_empty() {
        "no state".into()
    } else {
        v.join(", ")
    }
}

/// The report of `lda check`.
pub fn check(c: &CheckOutcome) -> String {
    let mut out = String::new();
    let times: Vec<String> = c.times.iter().map(|t| num(*t)).collect();
    let _ = writeln!(out, "reference {} ({})", c.reference, c.source);
    let _ = writeln!(
        out,
        "compared at t = {} s: {}",
        times.join(", "),
        c.trajectory
    );
    for o in &c.observers {
        let derived = o
            .derived_order
            .map_or("none".to_string(), |k| k.to_string());
        let eq8 = if o.printed_eq8 <= lda_synth::diagnose::check::EQ8_TOL {
            "satisfies eq. 8".to_string()
        } else {
            format!("VIOLATES eq. 8 (relative residual {:.2e})", o.printed_eq8)
        };
        let _ = writeln!(
            out,
            "\n{} (fault {}, eq. {}): order {} printed, {} derived{}; as printed it {eq8}",
            o.observer,
            o.fault,
            o.equation,
            o.order,
            derived,
            if o.derived_unique { " (unique)" } else { "" }
        );
        for d in c.differences.iter().filter(|d| d.observer == o.observer) {
            let pv: Vec<String> = d.printed_values.iter().map(|x| num(*x)).collect();
            let dv: Vec<String> = d.derived.iter().map(|x| num(*x)).collect();
            let _ = writeln!(
                out,
                "  {}[{},{}]: printed {} = [{}], derived [{}]",
                d.matrix,
                d.row,
                d.col,
                d.printed,
                pv.join(", "),
                dv.join(", ")
            );
            if let Some(sym) = &d.derived_sym {
                let _ = writeln!(
                    out,
                    "    as closed forms: printed {}, derived {sym}",
                    d.printed
                );
            }
            match &d.erratum {
                Some(e) if e.matches => {
                    let _ = writeln!(
                        out,
                        "    recorded erratum, corrected to {} — {}",
                        e.corrected, e.reason
                    );
                }
                Some(e) => {
                    let _ = writeln!(
                        out,
                        "    recorded erratum {} does NOT match the derived value",
                        e.corrected
                    );
                }
                None => {
                    let _ = writeln!(out, "    NOT recorded as an erratum");
                }
            }
        }
        if o.differences > 0 {
            let _ = writeln!(
                out,
                "  with the recorded errata applied: eq. 8 residual {:.2e}",
                o.corrected_eq8
            );
        }
    }
    for e in &c.unused_errata {
        let _ = writeln!(
            out,
            "\nunused erratum: {} {}[{},{}] matches no difference",
            e.observer, e.matrix, e.row, e.col
        );
    }
    let n = c.differences.len();
    let _ = writeln!(
        out,
        "\n{}",
        if c.passed {
            format!("PASS: {n} differences, every one a recorded erratum")
        } else {
            format!("FAIL: {n} differences; see above")
        }
    );
    out
}

/// A pole `p` is on the imaginary axis (marginal) when |Re p| ≤ `MARGINAL_RTOL`·max(1, |p|):
/// the rounding of a root finder leaves ≈ 1e-16·|p| there, a decaying pole is far off it.
pub const MARGINAL_RTOL: f64 = 1e-9;

/// Where a closed-loop pole lies.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum PoleStatus {
    /// Re p < −tolerance: its mode decays.
    Stable,
    /// |Re p| ≤ tolerance ([`MARGINAL_RTOL`]): on the imaginary axis, its mode never decays.
    Marginal,
    /// Re p > tolerance (or not finite): its mode grows.
    Unstable,
}

impl PoleStatus {
    /// `stable`, `marginal` or `unstable` (the JSON's word).
    pub fn name(self) -> &'static str {
        match self {
            PoleStatus::Stable => "stable",
            PoleStatus::Marginal => "marginal",
            PoleStatus::Unstable => "unstable",
        }
    }
}

/// Where `p` lies: see [`MARGINAL_RTOL`].
pub fn pole_status(p: Complex64) -> PoleStatus {
    if !(p.re.is_finite() && p.im.is_finite()) {
        return PoleStatus::Unstable;
    }
    let tolerance = MARGINAL_RTOL * p.norm().max(1.0);
    if p.re.abs() <= tolerance {
        PoleStatus::Marginal
    } else if p.re > 0.0 {
        PoleStatus::Unstable
    } else {
        PoleStatus::Stable
    }
}

/// A pole as `-90` or `-50 ± 20i` (the conjugate printed once), followed by
/// `(marginal: on the imaginary axis)` or `(unstable)` where it is not stable.
fn pole(p: &Complex64) -> String {
    let at = if p.im == 0.0 {
        num(p.re)
    } else {
        format!("{} ± {}i", num(p.re), num(p.im.abs()))
    };
    match pole_status(*p) {
        PoleStatus::Stable => at,
        PoleStatus::Marginal => format!("{at} (marginal: on the imaginary axis)"),
        PoleStatus::Unstable => format!("{at} (unstable: positive real part)"),
    }
}

/// After an observer's heading: ` — UNSTABLE` or ` — MARGINAL …` where a pole is not stable.
fn stability_note(poles: &[Complex64], stable: bool) -> String {
    let status: Vec<PoleStatus> = poles.iter().map(|p| pole_status(*p)).collect();
    if !stable || status.contains(&PoleStatus::Unstable) {
        " — UNSTABLE".into()
    } else if status.contains(&PoleStatus::Marginal) {
        format!(
            " — MARGINAL (a pole on the imaginary axis, |Re p| ≤ {MARGINAL_RTOL:e}·max(1, |p|): the error does not decay)"
        )
    } else {
        String::new()
    }
}

/// The report of `lda gains`.
pub fn gains(r: &GainsReport) -> String {
    let mut out = format!("model {}: residual feedback (paper section 4)\n", r.model);
    for o in &r.observers {
        let poles: Vec<String> = o
            .feedback
            .poles
            .iter()
            .filter(|p| p.im >= 0.0)
            .map(pole)
            .collect();
        let t: Vec<String> = o.feedback.gains.iter().map(|x| num(*x)).collect();
        let _ = writeln!(
            out,
            "\n{}: order {}, fault in row v = {}, {} scheme{}",
            o.fault,
            o.order,
            o.entry_row + 1,
            o.feedback.scheme,
            stability_note(&o.feedback.poles, o.feedback.stable)
        );
        let _ = writeln!(out, "  poles: {}", poles.join(", "));
        let _ = writeln!(out, "  T: [{}]", t.join(", "));
        let _ = writeln!(out, "  feedback w = k_p r + k_i ∫r:");
        let fb = &o.feedback.feedback;
        for (i, (kp, ki)) in fb.kp.iter().zip(&fb.ki).enumerate() {
            let _ = writeln!(
                out,
                "    row {}: k_p = {}, k_i = {}",
                i + 1,
                num(*kp),
                num(*ki)
            );
        }
        if !o.open_loop_rows.is_empty() {
            let rows: Vec<String> = o
                .open_loop_rows
                .iter()
                .map(|r| (r + 1).to_string())
                .collect();
            let _ = writeln!(out, "  open loop: row {} (no feedback)", rows.join(", "));
        }
    }
    for m in &r.missing {
        let _ = writeln!(out, "\n{}: no feedback — {}", m.fault, m.reason);
    }
    out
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
            num(l.tracking_s),
            names.join(", ")
        );
    }
}
