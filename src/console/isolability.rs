//! The isolability analysis of `lda isolability` as text for people and as JSON: the
//! fault-signature matrix of a bank of residual generators, which faults it detects and
//! isolates, and why the others are not.

use lda_runtime::out::format::NONE;
use lda_synth::diagnose::isolation::{Isolability, Residual};
use lda_synth::Model;
use serde_json::{json, Value};
use std::fmt::Write;

/// The names of the faults with indices `faults`.
fn names(model: &Model, faults: &[usize]) -> Vec<String> {
    faults
        .iter()
        .map(|&f| model.faults[f].name.clone())
        .collect()
}

/// The order of a residual's observer (none: it has no observer).
fn order(r: &Residual) -> Option<usize> {
    r.observer.as_ref().ok().map(|o| o.order)
}

/// The outputs a residual's observer reads.
fn outputs_used(model: &Model, r: &Residual) -> Vec<String> {
    r.observer.as_ref().map_or_else(
        |_| Vec::new(),
        |o| {
            o.outputs
                .iter()
                .filter(|&&j| o.n[j] != 0.0 || (0..o.order).any(|i| o.mstar[(i, j)] != 0.0))
                .map(|&j| model.outputs[j].clone())
                .collect()
        },
    )
}

/// Why a fault is not detectable or isolable, in one paragraph.
fn reason(model: &Model, iso: &Isolability, f: usize) -> Option<String> {
    let v = &iso.faults[f];
    let (failure, explanation) = v.why.as_ref()?;
    let lead = if v.detectable {
        format!(
            "no residual tells it from {}; the observer blind to every other fault",
            names(model, &v.confused_with).join(", ")
        )
    } else {
        "no observer sees it".to_string()
    };
    Some(format!(
        "{lead}: {} (by order: {failure})",
        explanation.describe(model)
    ))
}

/// The analysis for people: the signature matrix, the scheme, the verdicts and why.
pub fn text(model: &Model, iso: &Isolability) -> String {
    let mut out = String::new();
    let faults: Vec<&str> = model.faults.iter().map(|f| f.name.as_str()).collect();
    let _ = writeln!(
        out,
        "isolability of {} ({}): faults [{}], outputs [{}]",
        model.name,
        model.file,
        faults.join(", "),
        model.outputs.join(", ")
    );
    signature_text(&mut out, model, iso, &faults);
    let scheme: Vec<&str> = iso
        .scheme
        .iter()
        .map(|&i| iso.residuals[i].name.as_str())
        .collect();
    let _ = writeln!(
        out,
        "\nscheme (* above): {} residual(s): {}",
        scheme.len(),
        scheme.join(", ")
    );
    let list = |v: Vec<&str>| {
        if v.is_empty() {
            "none".to_string()
        } else {
            v.join(", ")
        }
    };
    let _ = writeln!(out, "detectable: {}", list(iso.detectable(model)));
    let _ = writeln!(out, "isolable:   {}", list(iso.isolable(model)));
    matrix_text(&mut out, &faults, &iso.matrix());
    verdicts_text(&mut out, model, iso);
    out
}

/// The fault-signature matrix: a row per residual (`*` where the scheme keeps it), its
/// order, a column per fault, the outputs it uses.
fn signature_text(out: &mut String, model: &Model, iso: &Isolability, faults: &[&str]) {
    let _ = writeln!(
        out,
        "\nfault-signature matrix (1: the residual sees the fault, 0: blind to it; rows without \
         an observer marked —)"
    );
    let width = iso
        .residuals
        .iter()
        .map(|r| r.name.len())
        .max()
        .unwrap_or(0)
        .max(8);
    let mut head = format!("  {:width$}  {:>5}  ", "residual", "order");
    for f in faults {
        let _ = write!(head, "{f:>4}");
    }
    let _ = writeln!(out, "{head}   uses");
    for (i, r) in iso.residuals.iter().enumerate() {
        let mark = if iso.scheme.contains(&i) { '*' } else { ' ' };
        let ord = order(r).map_or(NONE.to_string(), |k| k.to_string());
        let mut line = format!("{mark} {:width$}  {ord:>5}  ", r.name);
        for f in 0..faults.len() {
            let cell = match (&r.observer, r.sees().contains(&f)) {
                (Err(_), _) => NONE,
                (Ok(_), true) => "1",
                (Ok(_), false) => "0",
            };
            let _ = write!(line, "{cell:>4}");
        }
        let _ = writeln!(out, "{line}   {}", outputs_used(model, r).join(", "));
    }
}

/// Per fault: isolable, detectable only, or not detectable, and why.
fn verdicts_text(out: &mut String, model: &Model, iso: &Isolability) {
    for v in &iso.faults {
        let name = &model.faults[v.fault].name;
        let verdict = match (v.detectable, v.isolable) {
            (true, true) => "isolable".to_string(),
            (true, false) => format!(
                "detectable, not isolable from {}",
                names(model, &v.confused_with).join(", ")
            ),
            (false, _) => "not detectable".to_string(),
        };
        let _ = writeln!(out, "\nfault {name}: {verdict}");
        if let Some(r) = reason(model, iso, v.fault) {
            let _ = writeln!(out, "  why: {r}");
        }
    }
}

/// The isolability matrix as a table: X where no residual tells the row's fault from the
/// column's.
fn matrix_text(out: &mut String, faults: &[&str], matrix: &[Vec<bool>]) {
    let width = faults.iter().map(|f| f.len()).max().unwrap_or(0).max(2);
    let _ = writeln!(
        out,
        "\nisolability matrix (X: no residual above tells the row's fault from the column's)"
    );
    let mut head = format!("  {:width$}", "");
    for f in faults {
        let _ = write!(head, "  {f:>width$}");
    }
    let _ = writeln!(out, "{head}");
    for (f, row) in faults.iter().zip(matrix) {
        let mut line = format!("  {f:width$}");
        for &same in row {
            let _ = write!(line, "  {:>width$}", if same { "X" } else { "." });
        }
        let _ = writeln!(out, "{line}");
    }
}

/// The analysis for programs (`isolability.detectable`, `isolability.residuals[].signature`, …).
pub fn json(model: &Model, iso: &Isolability) -> Value {
    let residuals: Vec<Value> = iso
        .residuals
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let row: Vec<Value> = (0..model.faults.len())
                .map(|f| match &r.observer {
                    Ok(_) => json!(u8::from(r.sees().contains(&f))),
                    Err(_) => Value::Null,
                })
                .collect();
            json!({
                "name": r.name,
                "blind": names(model, &r.spec.blind),
                "sensitive": names(model, &r.spec.sensitive),
                "order": order(r),
                "sees": names(model, r.sees()),
                "signature": row,
                "outputs_used": outputs_used(model, r),
                "in_scheme": iso.scheme.contains(&i),
                "reason": r.observer.as_ref().err().map(ToString::to_string),
            })
        })
        .collect();
    let faults: Vec<Value> = iso
        .faults
        .iter()
        .map(|v| {
            json!({
                "name": model.faults[v.fault].name,
                "detectable": v.detectable,
                "isolable": v.isolable,
                "confused_with": names(model, &v.confused_with),
                "reason": reason(model, iso, v.fault),
            })
        })
        .collect();
    json!({
        "model": model.name,
        "file": model.file,
        "outputs": model.outputs,
        "isolability": {
            "faults": model.faults.iter().map(|f| f.name.clone()).collect::<Vec<_>>(),
            "detectable": iso.detectable(model),
            "isolable": iso.isolable(model),
            "scheme": iso.scheme.iter().map(|&i| iso.residuals[i].name.clone()).collect::<Vec<_>>(),
            "matrix": iso.matrix(),
            "residuals": residuals,
            "verdicts": faults,
        }
    })
}
