//! The observer sections of the report: the observers in closed form, the errata of the
//! printed observers, the feedback gains and poles.

use super::tidy::simplest;
use lda_runtime::out::format::{pole, six_digits};
use lda_synth::design::identify::Source;
use lda_synth::design::ObserverDesign;
use lda_synth::diagnose::check;
use lda_synth::lang::expr::Expr;
use lda_synth::report::GainsReport;
use lda_synth::synth::correction::CorrectionStatus;
use lda_synth::{Design, Model};
use std::fmt::Write;

/// A row of expressions, comma-separated.
fn list(row: &[Expr]) -> String {
    row.iter()
        .map(Expr::to_string)
        .collect::<Vec<_>>()
        .join(", ")
}

/// A matrix of expressions on one line: `- Φ = [[…]; […]]`.
fn matrix(out: &mut String, name: &str, rows: &[Vec<Expr>]) {
    let body: Vec<String> = rows.iter().map(|r| format!("[{}]", list(r))).collect();
    let _ = writeln!(out, "- {name} = [{}]", body.join("; "));
}

/// Every observer in closed form, then the rates its corrections use.
pub(super) fn observers(out: &mut String, model: &Model, d: &Design) {
    let _ = writeln!(out, "## The observers (closed forms)\n");
    let _ = writeln!(
        out,
        "x*' = F*x* + G*u + B* + M*y + P_x x* + P_y y + w(r), r = N y − x*₁, with F* the shift \
         matrix; `xs_i` is x*_i, outputs are named as the states they measure.\n"
    );
    for o in &d.observers {
        observer(out, o);
    }
    if !d.rates.is_empty() {
        let rates: Vec<String> = d
            .rates
            .iter()
            .map(|(n, e)| format!("{n} = {}", simplest(model, e)))
            .collect();
        let _ = writeln!(out, "Rates: {}\n", rates.join("; "));
    }
}

/// One observer: its matrices, reconstruction, correction and identification law.
fn observer(out: &mut String, o: &ObserverDesign) {
    let _ = writeln!(
        out,
        "### {} — order {}, fault in row v = {}\n",
        o.fault,
        o.order,
        o.entry_row + 1
    );
    let _ = writeln!(out, "- N = [{}]", list(&o.n));
    matrix(out, "Φ", &o.phi);
    matrix(out, "M*", &o.mstar);
    matrix(out, "G*", &o.gstar);
    let _ = writeln!(out, "- B* = [{}]", list(&o.bstar));
    for (s, e) in &o.reconstruction {
        let _ = writeln!(out, "- {s} = {e}");
    }
    correction(out, o);
    let l = &o.identification;
    let from = match l.from {
        Source::Integral => "the integral of the residual, d̂ = z/(f_v T₀)",
        Source::Residual => "the residual, d̂ = T r/f_v",
    };
    let unit = if l.unit.is_empty() {
        "the model's units"
    } else {
        &l.unit
    };
    let _ = writeln!(
        out,
        "- identification: {} = d̂ / ({}) in {unit}, d̂ from {from}; held while |{}| < {} and \
         {} s after\n",
        l.size,
        l.regressor,
        l.excitation,
        six_digits(l.min_excitation),
        six_digits(l.hold_s)
    );
}

/// The Φ̇ correction of one observer: P_x and P_y, or why there is none.
fn correction(out: &mut String, o: &ObserverDesign) {
    match o.correction.status {
        CorrectionStatus::Exact => {
            matrix(out, "P_x", &o.correction.px);
            matrix(out, "P_y", &o.correction.py);
        }
        CorrectionStatus::NoneNeeded => {
            let _ = writeln!(
                out,
                "- Φ̇ correction: none needed (Φ is constant along every trajectory, so the \
                 frozen observer is the exact one)"
            );
        }
        CorrectionStatus::Unavailable => {
            let why = o
                .correction
                .reason
                .as_ref()
                .map_or(String::new(), |r| format!(": {r}"));
            let _ = writeln!(
                out,
                "- Φ̇ correction: not computable{why}; the observer is exact only while Φ \
                 stands still"
            );
        }
    }
}

/// Every entry where the printed observers differ from the derived ones.
pub(super) fn errata(out: &mut String, c: &check::CheckOutcome) {
    let _ = writeln!(out, "## Errata of the printed observers (eq. 9–11)\n");
    let _ = writeln!(
        out,
        "| observer | entry | printed | derived | recorded |\n|---|---|---|---|---|"
    );
    for diff in &c.differences {
        let derived = diff
            .derived_sym
            .clone()
            .unwrap_or_else(|| format!("{:?}", diff.derived));
        let _ = writeln!(
            out,
            "| {} | {}[{},{}] | `{}` | `{}` | {} |",
            diff.observer,
            diff.matrix,
            diff.row,
            diff.col,
            diff.printed,
            derived,
            if diff.erratum.is_some() { "yes" } else { "NO" }
        );
    }
    let _ = writeln!(
        out,
        "\nCheck {}: every difference is a recorded erratum and the corrected observers satisfy eq. 8.\n",
        if c.passed { "passed" } else { "FAILED" }
    );
}

/// The gains and poles of every observer, as `lda gains` writes them.
pub(super) fn gains(out: &mut String, d: &Design) {
    let g = GainsReport::new(d);
    let _ = writeln!(out, "## Feedback gains and poles (eq. 22–24, 27)\n");
    let _ = writeln!(
        out,
        "| observer | scheme | T | poles | open-loop rows |\n|---|---|---|---|---|"
    );
    for o in &g.observers {
        let t: Vec<String> = o.feedback.gains.iter().map(|x| six_digits(*x)).collect();
        let p: Vec<String> = o
            .feedback
            .poles
            .iter()
            .filter(|p| p.im >= 0.0)
            .map(|p| pole(*p))
            .collect();
        let rows: Vec<String> = o
            .open_loop_rows
            .iter()
            .map(|r| (r + 1).to_string())
            .collect();
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} | {} |",
            o.fault,
            o.feedback.scheme,
            t.join(", "),
            p.join(", "),
            rows.join(", ")
        );
    }
    let _ = writeln!(out);
}
