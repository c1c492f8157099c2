//! The generated observers' run of a scenario against the runtime's, estimate by estimate:
//! `comparison.json` of a `<scenario>-generated` folder, and the worst difference the
//! report gives.

use crate::console::run_summary::summary;
use crate::failure::Failure;
use crate::runs::{create_dir, pretty_json, write_file};
use lda_runtime::run::scenario::Scenario;
use lda_runtime::run::simulate::Outcome;
use lda_runtime::run::trace::ObserverTrace;
use serde_json::{json, Value};
use std::path::Path;

/// Worst |a − b| / max(|a|, |b|) over the samples (0 where equal).
fn worst(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).fold(0.0f64, |w, (p, q)| {
        if p == q {
            w
        } else {
            w.max((p - q).abs() / p.abs().max(q.abs()))
        }
    })
}

/// The worst relative differences of one observer's size estimate, d̂ and residual.
fn differences(x: &ObserverTrace, y: &ObserverTrace) -> [f64; 3] {
    [
        worst(&x.size, &y.size),
        worst(&x.additive, &y.additive),
        worst(&x.residual, &y.residual),
    ]
}

/// Largest relative difference over every estimate of every observer (0 where equal).
pub fn worst_difference(a: &Outcome, b: &Outcome) -> f64 {
    a.trace
        .observers
        .iter()
        .zip(&b.trace.observers)
        .flat_map(|(x, y)| differences(x, y))
        .fold(0.0, f64::max)
}

/// `comparison.json`: the generated observers' run of `s` against the runtime's.
fn comparison(s: &Scenario, runtime: &Outcome, generated: &Outcome) -> Value {
    let (a, b) = (&runtime.trace, &generated.trace);
    let same_shape = a.t.len() == b.t.len()
        && a.observers.len() == b.observers.len()
        && a.observers
            .iter()
            .zip(&b.observers)
            .all(|(x, y)| x.fault == y.fault && x.variant == y.variant);
    let mut excited_differ = 0usize;
    let observers: Vec<Value> = a
        .observers
        .iter()
        .zip(&b.observers)
        .map(|(x, y)| {
            let [size, d, r] = differences(x, y);
            let flags = x
                .excited
                .iter()
                .zip(&y.excited)
                .filter(|(p, q)| p != q)
                .count();
            excited_differ += flags;
            json!({
                "variant": x.variant.name(),
                "fault": x.fault,
                "size": size,
                "d": d,
                "r": r,
                "excited_flags_differing": flags,
            })
        })
        .collect();
    let overall = worst_difference(runtime, generated);
    json!({
        "scenario": s.name,
        "runtime": format!("../{}", s.name),
        "what": "the generated observers (lda_macros::observers!) against the runtime's on the same run: worst |a − b| / max(|a|, |b|) of every sample's size estimate, d̂ and residual (0: equal); the runtime folder has the trace",
        "samples": { "runtime": a.t.len(), "generated": b.t.len() },
        "same_shape": same_shape,
        "identical": same_shape && overall == 0.0 && excited_differ == 0,
        "worst_relative_difference": overall,
        "observers": observers,
        "observer_time_s": {
            "runtime": runtime.metrics.observer_time_s,
            "generated": generated.metrics.observer_time_s,
        },
    })
}

/// The `<scenario>-generated` folder `dir`: metrics.json, summary.txt (of the run
/// `label`) and comparison.json (the trace and the figures would repeat the runtime's).
pub fn write_generated(
    dir: &Path,
    label: &str,
    s: &Scenario,
    runtime: &Outcome,
    generated: &Outcome,
) -> Result<(), Failure> {
    create_dir(dir)?;
    write_file(&dir.join("metrics.json"), &pretty_json(&generated.metrics)?)?;
    write_file(
        &dir.join("summary.txt"),
        &(summary(label, generated) + "\n"),
    )?;
    let c = comparison(s, runtime, generated);
    write_file(&dir.join("comparison.json"), &pretty_json(&c)?)?;
    Ok(())
}
