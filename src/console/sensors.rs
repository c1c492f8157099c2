//! The text of `lda sensors`: per candidate set the orders of its observers, the predicted
//! error of each fault relative to its size, the rows that drift; the minimal sets within
//! the target, and what each sensor of a set needs.

use lda_runtime::out::format::{percent, percent_given, six_digits};
use lda_runtime::predict::sensor_sets::{SetReport, Sets};
use lda_synth::Model;
use std::fmt::Write as _;

/// The study for people; `spec` names the sensor spec it assumed.
pub fn text(model: &Model, s: &Sets, spec: &str) -> String {
    let mut out = String::new();
    let sizes: Vec<String> = s
        .sizes
        .iter()
        .map(|(f, v)| format!("{f} {}", six_digits(*v)))
        .collect();
    let _ = writeln!(
        out,
        "sensor sets of {} from [{}]: predicted RMS error over {} s at {} Hz (at the operating point: \
         quantisation as white noise, no closed loop; or along a --scenario's run), relative to the sizes {}, with {spec}; target {}",
        model.name,
        s.candidates.join(", "),
        six_digits(s.horizon_s),
        six_digits(s.sample_rate),
        sizes.join(", "),
        percent_given(s.target)
    );
    let faults: Vec<&String> = s.sizes.keys().collect();
    let _ = write!(
        out,
        "\n{:<34} {:<10}",
        "set (✓: meets the target)", "orders"
    );
    for f in &faults {
        let _ = write!(out, " {:>14}", f.as_str());
    }
    let _ = writeln!(out, "  open-loop rows");
    for set in &s.sets {
        set_line(&mut out, set, &faults);
    }
    if s.minimal.is_empty() {
        let _ = writeln!(
            out,
            "\nno set identifies every fault within {}",
            percent_given(s.target)
        );
    } else {
        let m: Vec<String> = s
            .minimal
            .iter()
            .map(|m| format!("[{}]", m.join(", ")))
            .collect();
        let _ = writeln!(
            out,
            "\nminimal sets within {}: {}",
            percent_given(s.target),
            m.join(", ")
        );
    }
    requirements(&mut out, model, s);
    out
}

/// ` (N bits over one turn)` beside a quantum `q` of an angle in rad: log₂(2π/q).
fn encoder_bits(model: &Model, y: &str, q: f64) -> String {
    let rad = model.states.iter().any(|s| s.name == y && s.unit == "rad");
    if !(rad && q.is_finite() && q > 0.0) {
        return String::new();
    }
    let bits = (std::f64::consts::TAU / q).log2();
    format!(" = {bits:.1} bits over one turn")
}

/// One set: its outputs (✓ where it meets the target), orders, errors, drifting rows.
fn set_line(out: &mut String, set: &SetReport, faults: &[&String]) {
    let orders: Vec<String> = set
        .orders
        .values()
        .map(|o| o.map_or("-".into(), |k| k.to_string()))
        .collect();
    let mark = if set.meets { " ✓" } else { "" };
    let _ = write!(
        out,
        "{:<34} {:<10}",
        format!("[{}]{mark}", set.outputs.join(", ")),
        orders.join(",")
    );
    for f in faults {
        let v = match (set.not_predicted.get(*f), set.relative.get(*f)) {
            (Some(_), _) => "not predicted".into(),
            (None, Some(r)) if r.is_finite() => percent(*r),
            (None, Some(_)) => "UNBOUNDED".into(),
            (None, None) => "no observer".into(),
        };
        let _ = write!(out, " {v:>14}");
    }
    let rows: Vec<String> = set
        .drift_rows
        .iter()
        .filter(|(_, r)| !r.is_empty())
        .map(|(f, r)| {
            let r: Vec<String> = r.iter().map(|x| x.to_string()).collect();
            format!("{f}: {}", r.join(","))
        })
        .collect();
    let rows = if rows.is_empty() {
        "none".into()
    } else {
        rows.join("; ")
    };
    let _ = writeln!(out, "  {rows}");
    notes(out, set);
}

/// Where a set's numbers hold and what they leave out, beside them.
fn notes(out: &mut String, set: &SetReport) {
    let along: Vec<String> = set
        .operating_point_rms
        .keys()
        .filter_map(|f| {
            let r = set.relative.get(f)?;
            let op = set.operating_point_rms[f] / set.predicted_rms[f] * r;
            Some(format!("{f} {}", percent(op)))
        })
        .collect();
    if !along.is_empty() {
        let _ = writeln!(
            out,
            "    along the scenario's run (at its operating point: {})",
            along.join(", ")
        );
    }
    for (f, why) in &set.not_predicted {
        let _ = writeln!(out, "    {f} not predicted: {why}");
    }
    // The operating point's omissions are said once, in the heading.
    if !set.left_out.is_empty() && !set.operating_point_rms.is_empty() {
        let _ = writeln!(out, "    left out: {}", set.left_out.join("; "));
    }
}

/// What each sensor of a set with an observer for every fault needs.
fn requirements(out: &mut String, model: &Model, s: &Sets) {
    let _ = writeln!(out, "\nwhat each sensor of a set with an observer for every fault needs (each of its m sensors an equal share, target/√m, in quadrature):");
    for set in &s.sets {
        let key = set.outputs.join(",");
        let Some(req) = s.requirements.get(&key) else {
            continue;
        };
        if set.orders.values().any(Option::is_none) {
            continue;
        }
        let parts: Vec<String> = req
            .iter()
            .map(|(y, r)| {
                let spec = match (r.noise_max.is_finite(), r.bias_max.is_finite()) {
                    (false, false) => "anything".to_string(),
                    _ => format!(
                        "σ ≤ {} (quantum ≤ {}{}), bias ≤ {}",
                        six_digits(r.noise_max),
                        six_digits(r.quantum_max),
                        encoder_bits(model, y, r.quantum_max),
                        six_digits(r.bias_max)
                    ),
                };
                format!("{y}: {spec}")
            })
            .collect();
        let _ = writeln!(out, "  [{key}]: {}", parts.join("; "));
    }
}
