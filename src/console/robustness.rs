//! The robustness of `lda robustness` (text and the JSON's shape) and its short section in
//! `lda derive`: what each output's bias, noise and delay, and each parameter's error, do
//! to every fault-size estimate; with a sensor spec, the predicted error.

use indexmap::IndexMap;
use lda_runtime::out::format::six_digits;
use lda_runtime::predict::prediction::Predicted;
use lda_runtime::sim::sensors::Sensor;
use lda_synth::diagnose::robustness::{Bias, FaultRobustness, Noise, Robustness, RobustnessError};
use lda_synth::Model;
use serde::Serialize;
use std::fmt::Write as _;

/// The robustness of a model's observers, with the prediction for a sensor spec.
#[derive(Debug, Serialize)]
pub struct Report {
    /// Model name.
    pub model: String,
    /// Per fault and output (and parameter).
    pub robustness: Robustness,
    /// Per fault, for the sensor spec.
    #[serde(skip_serializing_if = "IndexMap::is_empty")]
    pub prediction: IndexMap<String, Predicted>,
    /// The sensor spec used.
    #[serde(skip_serializing_if = "IndexMap::is_empty")]
    pub sensors: IndexMap<String, Sensor>,
}

/// A bias response in words, per unit of the output into the size's units.
fn bias_text(b: &Bias) -> String {
    match b {
        Bias::Offset { gain } if *gain == 0.0 => "none".into(),
        Bias::Offset { gain } => format!("offset {}", six_digits(*gain)),
        Bias::Drift { rate, rows } => {
            let rows: Vec<String> = rows.iter().map(|r| r.to_string()).collect();
            format!("DRIFT {}/s (row {})", six_digits(*rate), rows.join(", "))
        }
        Bias::Unbounded => "UNBOUNDED".into(),
    }
}

fn noise_text(n: &Noise) -> String {
    match n {
        Noise::Stationary { rms } => six_digits(*rms),
        Noise::RandomWalk { rms_per_sqrt_s } => {
            format!("{}·√t (random walk)", six_digits(*rms_per_sqrt_s))
        }
        Noise::Unbounded => "UNBOUNDED".into(),
    }
}

/// The report for people.
pub fn text(model: &Model, r: &Report) -> String {
    let rb = &r.robustness;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "robustness of {} at its operating point: per unit of each output, the error of each size \
         estimate (white noise at {} Hz; random walks over {} s; coefficients frozen at the point)",
        r.model,
        six_digits(rb.sample_rate),
        six_digits(rb.horizon_s)
    );
    for (fault, f) in &rb.faults {
        fault_text(&mut out, model, fault, f);
    }
    for (fault, why) in &rb.not_computed {
        let _ = writeln!(out, "\n{fault}: not computed: {why}");
    }
    prediction_text(&mut out, model, r);
    out
}

/// One fault: per output its bias, noise and delay response; the parameters that move it
/// most.
fn fault_text(out: &mut String, model: &Model, fault: &str, f: &FaultRobustness) {
    let _ = writeln!(
        out,
        "\n{fault}: {} in {} (regressor ψ = {})",
        f.size,
        f.unit,
        six_digits(f.regressor)
    );
    let _ = writeln!(
        out,
        "  {:<16} {:<28} {:<30} delay (per sample)",
        "output", "bias (per unit)", "noise RMS (per unit σ)"
    );
    for (y, e) in &f.outputs {
        let unit = model
            .states
            .iter()
            .find(|s| &s.name == y)
            .map_or("", |s| s.unit.as_str());
        let _ = writeln!(
            out,
            "  {:<16} {:<28} {:<30} {}",
            format!("{y} [{unit}]"),
            bias_text(&e.bias),
            noise_text(&e.noise),
            bias_text(&e.delay_per_sample)
        );
    }
    let mut params: Vec<(&String, &Bias)> = f
        .parameters
        .iter()
        .filter(|(_, b)| b.after(1.0) > 0.0)
        .collect();
    params.sort_by(|a, b| b.1.after(1.0).total_cmp(&a.1.after(1.0)));
    let shown: Vec<String> = params
        .iter()
        .take(6)
        .map(|(n, b)| format!("{n} {}", bias_text(b)))
        .collect();
    if !shown.is_empty() {
        let _ = writeln!(out, "  a plant parameter 1 % larger: {}", shown.join("; "));
    }
}

/// The predicted error of every fault under the sensor spec (its outputs the model lacks
/// are ignored, and not named).
fn prediction_text(out: &mut String, model: &Model, r: &Report) {
    let rb = &r.robustness;
    for (fault, p) in &r.prediction {
        if fault == rb.faults.keys().next().map_or("", String::as_str) {
            let names: Vec<&str> = r
                .sensors
                .keys()
                .map(String::as_str)
                .filter(|y| model.outputs.iter().any(|o| o == y))
                .collect();
            let _ = writeln!(
                out,
                "\npredicted with the sensor spec ({}):",
                names.join(", ")
            );
        }
        let unit = &rb.faults[fault].unit;
        let drift = if p.drift_rate != 0.0 {
            format!(", DRIFT {} {unit}/s", six_digits(p.drift_rate))
        } else {
            String::new()
        };
        if !p.rms.is_finite() {
            let _ = writeln!(
                out,
                "  {fault}: UNBOUNDED (an unstable or integrating response meets a sensor error)"
            );
            continue;
        }
        let _ = writeln!(
            out,
            "  {fault}: RMS {} {unit} over {} s (offset {}{drift}, noise {}, bias walk {})",
            six_digits(p.rms),
            six_digits(p.horizon_s),
            six_digits(p.offset),
            six_digits(p.noise_rms),
            six_digits(p.bias_walk_rms)
        );
    }
    // Every fault lists the same fields: each once, in order.
    let mut not_counted: Vec<&str> = Vec::new();
    for u in r.prediction.values().flat_map(|p| &p.unpredicted) {
        if !not_counted.contains(&u.as_str()) {
            not_counted.push(u);
        }
    }
    if !not_counted.is_empty() {
        let _ = writeln!(
            out,
            "  not predicted (nonlinear; assumed inside its limits): {}",
            not_counted.join(", ")
        );
    }
}

/// The section of `lda derive`: per fault, what a bias on each output does (drifts first).
pub fn derive_section(r: &Result<Robustness, RobustnessError>) -> String {
    let mut out = String::from(
        "\nsensor robustness at this point (a constant bias per unit of each output; \
         `lda robustness` adds noise, delay, parameters and a sensor spec):\n",
    );
    let r = match r {
        Ok(r) => r,
        Err(e) => {
            let _ = writeln!(out, "  not computed: {e}");
            return out;
        }
    };
    for (fault, f) in &r.faults {
        let mut parts: Vec<(bool, String)> = f
            .outputs
            .iter()
            .filter(|(_, e)| e.bias != Bias::Offset { gain: 0.0 })
            .map(|(y, e)| {
                (
                    !matches!(e.bias, Bias::Drift { .. }),
                    format!("{y}: {}", bias_text(&e.bias)),
                )
            })
            .collect();
        parts.sort_by_key(|p| p.0);
        let list: Vec<String> = parts.into_iter().map(|p| p.1).collect();
        let none = if list.is_empty() {
            "no output biases it".to_string()
        } else {
            list.join("; ")
        };
        let _ = writeln!(out, "  {fault} ({}, {}): {none}", f.size, f.unit);
    }
    for (fault, why) in &r.not_computed {
        let _ = writeln!(out, "  {fault}: not computed: {why}");
    }
    out
}
