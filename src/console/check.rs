//! The text of `lda check`: per reference observer its order and eq. 8 verdict, every entry
//! that differs from the derived one with its recorded erratum, and the verdict.

use lda_runtime::out::format::six_digits;
use lda_synth::diagnose::check::{CheckOutcome, Difference, EQ8_TOL};
use std::fmt::Write;

/// The report of `lda check`.
pub fn check(c: &CheckOutcome) -> String {
    let mut out = String::new();
    let times: Vec<String> = c.times.iter().map(|t| six_digits(*t)).collect();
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
        let eq8 = if o.printed_eq8 <= EQ8_TOL {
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
            difference(&mut out, d);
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

/// One entry that differs: printed and derived values, and what the errata say of it.
fn difference(out: &mut String, d: &Difference) {
    let pv: Vec<String> = d.printed_values.iter().map(|x| six_digits(*x)).collect();
    let dv: Vec<String> = d.derived.iter().map(|x| six_digits(*x)).collect();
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
