//! `lda sensors`: which sensor sets identify every fault within a target, and what each
//! sensor needs.

use crate::text::num;
use indexmap::IndexMap;
use lda_runtime::predict::prediction::read_sensors;
use lda_runtime::predict::sensor_sets::{study, Question, Sets};
use lda_runtime::run::scenario::Scenario;
use lda_synth::diagnose::robustness::RobustnessOptions;
use std::fmt::Write as _;
use std::path::Path;
use std::process::ExitCode;

/// What `lda sensors` was given.
pub struct Args<'a> {
    /// Model file.
    pub model: &'a Path,
    /// Candidate outputs (empty: every state).
    pub candidates: Vec<String>,
    /// Sensor spec file.
    pub spec: Option<&'a Path>,
    /// Target, e.g. `5%` or `0.05`.
    pub target: &'a str,
    /// `d1=0.02,d2=0.02`.
    pub sizes: Option<&'a str>,
    /// A scenario whose fault schedule gives the sizes.
    pub scenario: Option<&'a Path>,
    /// Sample rate and horizon.
    pub options: RobustnessOptions,
    /// JSON instead of text.
    pub json: bool,
}

/// `5%` → 0.05, `0.05` → 0.05.
fn parse_target(s: &str) -> Result<f64, String> {
    let (v, scale) = match s.trim().strip_suffix('%') {
        Some(p) => (p, 0.01),
        None => (s.trim(), 1.0),
    };
    let x: f64 = v
        .trim()
        .parse()
        .map_err(|_| format!("--target {s}: expected a fraction or a percentage, e.g. 5%"))?;
    let t = x * scale;
    if t.is_finite() && t > 0.0 {
        Ok(t)
    } else {
        Err(format!("--target {s}: must be > 0"))
    }
}

fn parse_sizes(s: &str) -> Result<IndexMap<String, f64>, String> {
    s.split(',')
        .filter(|p| !p.trim().is_empty())
        .map(|p| {
            let (f, v) = p
                .split_once('=')
                .ok_or_else(|| format!("--sizes {s}: expected FAULT=SIZE,…"))?;
            let v: f64 = v
                .trim()
                .parse()
                .map_err(|_| format!("--sizes {s}: `{v}` is not a number"))?;
            if v == 0.0 || !v.is_finite() {
                return Err(format!(
                    "--sizes {s}: the size of {f} must be finite and nonzero"
                ));
            }
            Ok((f.trim().to_string(), v))
        })
        .collect()
}

/// The largest |size| of each fault in a scenario's schedule (at each window's middle).
fn scenario_sizes(path: &Path) -> Result<IndexMap<String, f64>, String> {
    let s = Scenario::from_file(path).map_err(|e| e.to_string())?;
    let mut out: IndexMap<String, f64> = IndexMap::new();
    for f in &s.faults {
        let t = 0.5 * (f.start + f.end);
        let v = f
            .size
            .eval(&|m| (m == "t").then_some(t))
            .map_err(|e| format!("{}: size of {}: {e}", s.file, f.fault))?;
        let e = out.entry(f.fault.clone()).or_insert(0.0);
        *e = e.max(v.abs());
    }
    Ok(out)
}

/// `lda sensors MODEL`.
pub fn command(a: &Args) -> Result<ExitCode, String> {
    let limits = lda_synth::input::InputLimits::default();
    let text = lda_synth::input::read_text(a.model, limits).map_err(|e| e.to_string())?;
    let file = lda_synth::input::display_name(a.model);
    let model = lda_synth::Model::from_json_str(&text, &file).map_err(|e| e.to_string())?;
    let candidates = if a.candidates.is_empty() {
        model.states.iter().map(|s| s.name.clone()).collect()
    } else {
        a.candidates.clone()
    };
    let mut sizes = match a.scenario {
        Some(p) => scenario_sizes(p)?,
        None => IndexMap::new(),
    };
    if let Some(s) = a.sizes {
        sizes.extend(parse_sizes(s)?);
    }
    let spec = match a.spec {
        Some(p) => read_sensors(p).map_err(|e| e.to_string())?,
        None => IndexMap::new(),
    };
    let q = Question {
        text: &text,
        file: &file,
        candidates: &candidates,
        spec: &spec,
        target: parse_target(a.target)?,
        sizes: &sizes,
        options: a.options,
    };
    let sets = study(&q).map_err(|e| e.to_string())?;
    if a.json {
        let s =
            serde_json::to_string_pretty(&sets).map_err(|e| format!("cannot write JSON: {e}"))?;
        println!("{s}");
    } else {
        let spec_name = a.spec.map_or("ideal sensors (no --spec)".into(), |p| {
            p.display().to_string()
        });
        print!("{}", text_of(&model, &sets, &spec_name));
    }
    Ok(ExitCode::SUCCESS)
}

fn pct(x: f64) -> String {
    if x.is_finite() {
        format!("{} %", num(x * 100.0))
    } else {
        "∞".into()
    }
}

/// The study for people.
pub fn text_of(model: &lda_synth::Model, s: &Sets, spec: &str) -> String {
    let mut out = String::new();
    let sizes: Vec<String> = s
        .sizes
        .iter()
        .map(|(f, v)| format!("{f} {}", num(*v)))
        .collect();
    let _ = writeln!(
        out,
        "sensor sets of {} from [{}]: predicted RMS error over {} s at {} Hz (operating point), \
         relative to the sizes {}, with {spec}; target {}",
        model.name,
        s.candidates.join(", "),
        num(s.horizon_s),
        num(s.sample_rate),
        sizes.join(", "),
        pct(s.target)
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
        for f in &faults {
            let v = set
                .relative
                .get(*f)
                .map_or("no observer".into(), |r| pct(*r));
            let _ = write!(out, " {v:>14}");
        }
        let rows: Vec<String> = set
            .drift_rows
            .iter()
            .filter(|(_, r)| !r.is_empty())
            .map(|(f, r)| {
                format!(
                    "{f}: {}",
                    r.iter()
                        .map(|x| x.to_string())
                        .collect::<Vec<_>>()
                        .join(",")
                )
            })
            .collect();
        let _ = writeln!(
            out,
            "  {}",
            if rows.is_empty() {
                "none".into()
            } else {
                rows.join("; ")
            }
        );
    }
    if s.minimal.is_empty() {
        let _ = writeln!(
            out,
            "\nno set identifies every fault within {}",
            pct(s.target)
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
            pct(s.target),
            m.join(", ")
        );
    }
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
                        "σ ≤ {} (quantum ≤ {}), bias ≤ {}",
                        num(r.noise_max),
                        num(r.quantum_max),
                        num(r.bias_max)
                    ),
                };
                format!("{y}: {spec}")
            })
            .collect();
        let _ = writeln!(out, "  [{key}]: {}", parts.join("; "));
    }
    out
}
