//! `lda robustness`: what each output's bias, noise, quantisation and delay, and each
//! parameter's error, do to every fault-size estimate; with a sensor spec, the predicted
//! error.

use crate::text::num;
use indexmap::IndexMap;
use lda_runtime::predict::prediction::{at_point, read_sensors, Predicted};
use lda_runtime::sim::sensors::Sensor;
use lda_synth::diagnose::robustness::{robustness, At, Bias, Noise, Robustness, RobustnessOptions};
use lda_synth::{Analysis, Design, Model, Options};
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;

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

/// The analysis of `model` at its operating point.
pub fn report(
    model: &Model,
    design: &Design,
    sensors: IndexMap<String, Sensor>,
    opts: &RobustnessOptions,
) -> Result<Report, String> {
    let r = robustness(model, design, &At::operating(model), opts).map_err(|e| e.to_string())?;
    let prediction = if sensors.is_empty() {
        IndexMap::new()
    } else {
        r.faults
            .iter()
            .map(|(f, fr)| (f.clone(), at_point(fr, &sensors, opts.horizon_s)))
            .collect()
    };
    Ok(Report {
        model: model.name.clone(),
        robustness: r,
        prediction,
        sensors,
    })
}

/// `lda robustness MODEL`.
pub fn command(
    path: &Path,
    sensors: Option<&Path>,
    opts: &RobustnessOptions,
    as_json: bool,
) -> Result<std::process::ExitCode, String> {
    let model = Model::from_file(path).map_err(|e| e.to_string())?;
    let analysis = Analysis::new(&model, model.default_point(), Options::default())
        .map_err(|e| e.to_string())?;
    let design = Design::new(&analysis).map_err(|e| e.to_string())?;
    crate::text::warn_misfits(&model, &design);
    let spec = match sensors {
        Some(p) => read_sensors(p).map_err(|e| e.to_string())?,
        None => IndexMap::new(),
    };
    let r = report(&model, &design, spec, opts)?;
    if as_json {
        let s = serde_json::to_string_pretty(&r).map_err(|e| format!("cannot write JSON: {e}"))?;
        println!("{s}");
    } else {
        print!("{}", text(&model, &r));
    }
    Ok(std::process::ExitCode::SUCCESS)
}

/// A bias response in words, per unit of `unit` (the output's) into `size` units.
pub fn bias_text(b: &Bias) -> String {
    match b {
        Bias::Offset { gain } if *gain == 0.0 => "none".into(),
        Bias::Offset { gain } => format!("offset {}", num(*gain)),
        Bias::Drift { rate, rows } => {
            let rows: Vec<String> = rows.iter().map(|r| r.to_string()).collect();
            format!("DRIFT {}/s (row {})", num(*rate), rows.join(", "))
        }
        Bias::Unbounded => "UNBOUNDED".into(),
    }
}

fn noise_text(n: &Noise) -> String {
    match n {
        Noise::Stationary { rms } => num(*rms),
        Noise::RandomWalk { rms_per_sqrt_s } => {
            format!("{}·√t (random walk)", num(*rms_per_sqrt_s))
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
        num(rb.sample_rate),
        num(rb.horizon_s)
    );
    for (fault, f) in &rb.faults {
        let _ = writeln!(
            out,
            "\n{fault}: {} in {} (regressor ψ = {})",
            f.size,
            f.unit,
            num(f.regressor)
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
    for (fault, p) in &r.prediction {
        if fault == rb.faults.keys().next().map_or("", String::as_str) {
            let names: Vec<&String> = r.sensors.keys().collect();
            let _ = writeln!(
                out,
                "\npredicted with the sensor spec ({}):",
                names
                    .iter()
                    .map(|s| s.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
        let unit = &rb.faults[fault].unit;
        let drift = if p.drift_rate != 0.0 {
            format!(", DRIFT {} {unit}/s", num(p.drift_rate))
        } else {
            String::new()
        };
        let _ = writeln!(
            out,
            "  {fault}: RMS {} {unit} over {} s (offset {}{drift}, noise {}, bias walk {})",
            num(p.rms),
            num(p.horizon_s),
            num(p.offset),
            num(p.noise_rms),
            num(p.bias_walk_rms)
        );
    }
    out
}

/// The section of `lda derive`: per fault, what a bias on each output does (drifts first).
pub fn derive_section(
    r: &Result<Robustness, lda_synth::diagnose::robustness::RobustnessError>,
) -> String {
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
    out
}
