//! The text of `lda gains`: per observer its scheme, poles, gains T and feedback rows.

use super::poles::{poles_text, stability_note};
use lda_runtime::out::format::six_digits;
use lda_synth::report::GainsReport;
use std::fmt::Write;

/// The report of `lda gains`.
pub fn gains(r: &GainsReport) -> String {
    let mut out = format!("model {}: residual feedback (paper section 4)\n", r.model);
    for o in &r.observers {
        let t: Vec<String> = o.feedback.gains.iter().map(|x| six_digits(*x)).collect();
        let _ = writeln!(
            out,
            "\n{}: order {}, fault in row v = {}, {} scheme{}",
            o.fault,
            o.order,
            o.entry_row + 1,
            o.feedback.scheme,
            stability_note(&o.feedback.poles, o.feedback.stable)
        );
        let _ = writeln!(out, "  poles: {}", poles_text(&o.feedback.poles).join(", "));
        let _ = writeln!(out, "  T: [{}]", t.join(", "));
        let _ = writeln!(out, "  feedback w = k_p r + k_i ∫r:");
        let fb = &o.feedback.feedback;
        for (i, (kp, ki)) in fb.kp.iter().zip(&fb.ki).enumerate() {
            let _ = writeln!(
                out,
                "    row {}: k_p = {}, k_i = {}",
                i + 1,
                six_digits(*kp),
                six_digits(*ki)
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
