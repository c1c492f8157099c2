//! `lda sensors`: which sets of the candidate sensors identify every fault within a
//! target, and what each sensor of a set needs.

use super::{json, Format};
use crate::console::sensors::text;
use crate::failure::Failure;
use indexmap::IndexMap;
use lda_runtime::out::format::six_digits;
use lda_runtime::predict::prediction::read_sensor_spec;
use lda_runtime::predict::sensor_sets::{study_with, Question};
use lda_runtime::run::scenario::Scenario;
use lda_synth::diagnose::robustness::RobustnessOptions;
use lda_synth::input::number::Num;
use lda_synth::input::{display_name, read_text, InputLimits};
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
    /// The most sets to derive.
    pub max_sets: usize,
    /// Sample rate and horizon.
    pub options: RobustnessOptions,
    /// Whether --sample-rate was given (else a scenario's rate wins over the default).
    pub rate_given: bool,
    /// Text or JSON.
    pub format: Format,
}

/// `lda sensors MODEL`.
pub fn run(a: &Args) -> Result<ExitCode, Failure> {
    let text_in = read_text(a.model, InputLimits::default()).map_err(Failure::input)?;
    let file = display_name(a.model);
    let model = lda_synth::Model::from_json_str(&text_in, &file).map_err(Failure::input)?;
    let candidates = if a.candidates.is_empty() {
        model.states.iter().map(|s| s.name.clone()).collect()
    } else {
        a.candidates.clone()
    };
    let scenario = match a.scenario {
        Some(p) => Some(Scenario::from_file(p).map_err(Failure::input)?),
        None => None,
    };
    let mut sizes = match &scenario {
        Some(s) => scenario_sizes(s)?,
        None => IndexMap::new(),
    };
    let scenario_rate = scenario.as_ref().map(|s| s.sample_rate);
    if let Some(s) = a.sizes {
        sizes.extend(parse_sizes(s).map_err(Failure::Input)?);
    }
    // Without --spec, a scenario's own sensors.
    let (spec, spec_rate) = match (a.spec, &scenario) {
        (Some(p), _) => read_sensor_spec(p).map_err(Failure::input)?,
        (None, Some(s)) => (s.sensors.clone(), None),
        (None, None) => (IndexMap::new(), None),
    };
    let mut options = a.options;
    if let (Some(r), false) = (scenario_rate.or(spec_rate), a.rate_given) {
        options.sample_rate = r;
    }
    let q = Question {
        text: &text_in,
        file: &file,
        candidates: &candidates,
        spec: &spec,
        target: parse_target(a.target).map_err(Failure::Input)?,
        sizes: &sizes,
        options,
        max_sets: a.max_sets,
        scenario: scenario.as_ref(),
    };
    let sets =
        study_with(&q, &mut announce(candidates.len(), a.max_sets)).map_err(Failure::input)?;
    match a.format {
        Format::Json => println!("{}", json(&sets)?),
        Format::Text => {
            let spec_name = match (a.spec, a.scenario) {
                (Some(p), _) => p.display().to_string(),
                (None, Some(p)) => format!("the sensors of {}", p.display()),
                (None, None) => "ideal sensors (no --spec)".into(),
            };
            print!("{}", text(&model, &sets, &spec_name));
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// Say on stderr how many sets will be derived once the question is checked (before the
/// first set), and after the first how long all should take.
fn announce(n: usize, max_sets: usize) -> impl FnMut(usize, usize) {
    let mut start = std::time::Instant::now();
    move |done, total| match done {
        0 if total > 1 => {
            eprintln!(
                "lda sensors: {total} sets of {n} candidates to derive (--max-sets {max_sets})"
            );
            start = std::time::Instant::now();
        }
        1 if total > 1 => {
            let first = start.elapsed().as_secs_f64();
            // Larger sets synthesise larger models: the first (one sensor) is the cheapest.
            eprintln!(
                "lda sensors: the first took {} s; all {total}: about {} s or more",
                six_digits(first),
                six_digits(first * total as f64)
            );
        }
        _ => {}
    }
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

/// `d1=0.02,d2=0.02` → the sizes, each finite and > 0, each fault once (whether the faults
/// are the model's is checked by the study).
fn parse_sizes(s: &str) -> Result<IndexMap<String, f64>, String> {
    let mut out = IndexMap::new();
    for p in s.split(',').filter(|p| !p.trim().is_empty()) {
        let (f, v) = p
            .split_once('=')
            .ok_or_else(|| format!("--sizes {s}: expected FAULT=SIZE,…, got `{p}`"))?;
        let f = f.trim();
        if f.is_empty() {
            return Err(format!("--sizes {s}: `{p}` names no fault"));
        }
        let v: f64 = v
            .trim()
            .parse()
            .map_err(|_| format!("--sizes {s}: `{}` is not a number", v.trim()))?;
        if !(v.is_finite() && v > 0.0) {
            return Err(format!(
                "--sizes {s}: the size of {f} must be a finite number > 0, got {}",
                Num(v)
            ));
        }
        if out.insert(f.to_string(), v).is_some() {
            return Err(format!(
                "--sizes {s}: {f} is given twice (give each fault once)"
            ));
        }
    }
    Ok(out)
}

/// The largest |size| of each fault in a scenario's schedule (at each window's middle).
fn scenario_sizes(s: &Scenario) -> Result<IndexMap<String, f64>, Failure> {
    let mut out: IndexMap<String, f64> = IndexMap::new();
    for f in &s.faults {
        let t = 0.5 * (f.start + f.end);
        let v = f
            .size
            .eval(&|m| (m == "t").then_some(t))
            .map_err(|e| Failure::Input(format!("{}: size of {}: {e}", s.file, f.fault)))?;
        let e = out.entry(f.fault.clone()).or_insert(0.0);
        *e = e.max(v.abs());
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::parse_sizes;

    #[test]
    fn sizes_are_positive_finite_and_each_fault_once() {
        let ok = parse_sizes("d1=0.02, d2=2e-3").expect("sizes");
        assert_eq!(ok.get("d1"), Some(&0.02));
        assert_eq!(ok.get("d2"), Some(&0.002));
        for (bad, says) in [
            ("d1=0.02,d1=0.03", "d1 is given twice"),
            ("d1=0", "> 0, got 0"),
            ("d1=-0.5", "got -0.5"),
            ("d1=inf", "got inf"),
            ("d1=NaN", "got NaN"),
            ("=0.5", "names no fault"),
            ("d1", "expected FAULT=SIZE"),
        ] {
            let e = parse_sizes(bad).expect_err(bad);
            assert!(e.contains(says), "{bad}: {e}");
        }
    }
}
