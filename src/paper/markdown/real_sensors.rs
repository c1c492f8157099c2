//! The "Real sensors" section: the documented spec, what it does to the paper's sensor set
//! and to the encoder set by the linear analysis, the analysis beside Monte Carlo, the
//! false alarms of the analysis's thresholds, the sensor-set advice.

use crate::paper::real_sensors::{
    Advice, FalseAlarms, MonteCarlo, RealSensors, Structure, CANDIDATES, RATE, RUNS,
};
use indexmap::IndexMap;
use lda_runtime::campaign::summary::Stats;
use lda_runtime::out::format::{percent, percent_given, six_digits, NONE};
use lda_runtime::predict::sensor_sets::Sets;
use lda_synth::diagnose::robustness::Bias;
use std::fmt::Write as _;

/// The section.
pub(super) fn section(out: &mut String, r: &RealSensors) {
    let _ = writeln!(out, "## Real sensors\n");
    spec_table(out, r);
    for s in &r.structures {
        structure(out, s, &r.sizes);
    }
    monte_carlo(out, &r.monte_carlo);
    false_alarms(out, &r.false_alarms);
    advice(out, &r.advice);
}

fn spec_table(out: &mut String, r: &RealSensors) {
    let _ = writeln!(
        out,
        "The documented realistic spec, `{}` (`lda robustness MODEL --sensors` and `lda sensors \
         --spec` read it):\n\n| output | noise σ | bias | quantum |\n|---|---|---|---|",
        r.spec_path.display()
    );
    for (y, s) in &r.spec {
        let _ = writeln!(
            out,
            "| `{y}` | {} | {} | {} |",
            six_digits(s.noise),
            six_digits(s.bias),
            six_digits(s.step())
        );
    }
    let _ = writeln!(out);
    for n in &r.notes {
        let _ = writeln!(out, "- {n}");
    }
    let _ = writeln!(out);
}

/// Per fault: what each output's bias does, and the predicted error under the spec.
fn structure(out: &mut String, s: &Structure, sizes: &IndexMap<String, f64>) {
    let _ = writeln!(
        out,
        "`{}` (outputs `{}`), at the operating point, {} Hz, over 30 s (`lda robustness {} \
         --sensors …`):\n\n| fault | orders | a bias on… | predicted RMS | of the size |\n|---|---|---|---|---|",
        s.path.display(),
        s.outputs.join(", "),
        six_digits(RATE),
        s.path.display()
    );
    for (f, fr) in &s.robustness.faults {
        let kinds: Vec<String> = fr
            .outputs
            .iter()
            .filter_map(|(y, e)| match &e.bias {
                Bias::Drift { rate, rows } => {
                    let rows: Vec<String> = rows.iter().map(|r| r.to_string()).collect();
                    Some(format!(
                        "`{y}` DRIFTS {} {}/s per unit (row {})",
                        six_digits(*rate),
                        fr.unit,
                        rows.join(", ")
                    ))
                }
                Bias::Offset { gain } if *gain != 0.0 => {
                    Some(format!("`{y}` offset {}", six_digits(*gain)))
                }
                _ => None,
            })
            .collect();
        let rms = s.predicted.get(f).map_or(f64::NAN, |p| p.rms);
        let rel = sizes.get(f).map_or(f64::NAN, |size| rms / size);
        let _ = writeln!(
            out,
            "| {f} | {} | {} | {} {} | {} |",
            s.orders.get(f).copied().unwrap_or(0),
            kinds.join("; "),
            six_digits(rms),
            fr.unit,
            percent(rel)
        );
    }
    let _ = writeln!(out);
}

/// A quantile `f` of `s` ([`six_digits`]), [`NONE`] where there is none.
fn q(s: Option<&Stats>, f: fn(&Stats) -> Option<f64>) -> String {
    s.and_then(f).map_or(NONE.into(), six_digits)
}

fn monte_carlo(out: &mut String, m: &MonteCarlo) {
    let _ = writeln!(
        out,
        "Analysis beside Monte Carlo: {RUNS} runs of `{}` (`lda campaign {}` runs its {}), \
         the exact observers' `rms_error` (size units) against the prediction along the ideal \
         run with each run's drawn sensors; once as the drive is, and once with the controller \
         reading the true outputs (`\"controller_inputs\": \"true\"`), so that the sensors reach \
         the observers only:\n\n| controller reads | fault | measured p05 | p50 | p95 | \
         predicted p50 | measured / predicted p05 | p50 | p95 |\n|---|---|---|---|---|---|---|---|---|",
        m.path.display(),
        m.path.display(),
        m.runs_in_file
    );
    for (reads, s) in [
        ("the sensors", &m.as_driven),
        ("true outputs", &m.true_outputs),
    ] {
        for (f, fm) in s.variants.get("exact").into_iter().flatten() {
            let e = fm.get("rms_error");
            let p = s.prediction.get(f);
            let pr = p.and_then(|p| p.get("predicted_rms_error"));
            let ratio = p.and_then(|p| p.get("measured_over_predicted"));
            let _ = writeln!(
                out,
                "| {reads} | {f} | {} | {} | {} | {} | {} | {} | {} |",
                q(e, |s| s.p05),
                q(e, |s| s.p50),
                q(e, |s| s.p95),
                q(pr, |s| s.p50),
                q(ratio, |s| s.p05),
                q(ratio, |s| s.p50),
                q(ratio, |s| s.p95)
            );
        }
    }
    let _ = writeln!(
        out,
        "\nWith the sensors reaching the observers only, every estimate is where the linear \
         analysis puts it. As the drive is, the joint encoder's quantisation still dominates d1 \
         and d2 as predicted; but the cascade differentiates the motor encoder for its speed \
         feedback, so its quantisation (±0.6 rad/s of speed noise at 4 kHz) makes the control \
         signal rough at the sample rate, the current follows within a sample, and the sampled \
         observers of d2 and d3 err by more than their own error dynamics predict: a \
         closed-loop effect.\n"
    );
}

fn false_alarms(out: &mut String, a: &FalseAlarms) {
    let _ = writeln!(
        out,
        "Detection: {RUNS} fault-free runs of `{}` ({}), thresholds on |d̂| from the analysis for \
         a false-alarm rate of {} of the samples; the fraction of armed samples in alarm:\n\n\
         | fault | threshold p50 | false alarms p05 | p50 | p95 | asked |\n|---|---|---|---|---|---|",
        a.path.display(),
        a.description,
        percent_given(a.asked)
    );
    for (f, m) in a.summary.variants.get("exact").into_iter().flatten() {
        let fa = m.get("detection.false_alarm_fraction");
        let h = m.get("detection.threshold");
        let pct = |v: Option<f64>| v.map_or(NONE.into(), percent);
        let _ = writeln!(
            out,
            "| {f} | {} | {} | {} | {} | {} |",
            q(h, |s| s.p50),
            pct(fa.and_then(|s| s.p05)),
            pct(fa.and_then(|s| s.p50)),
            pct(fa.and_then(|s| s.p95)),
            percent_given(a.asked)
        );
    }
    let _ = writeln!(out);
}

fn advice(out: &mut String, a: &Advice) {
    let _ = writeln!(
        out,
        "Sensor-set advice (`lda sensors {} --candidates {} --spec … --sizes d1=0.02,d2=0.02,d3=0.2 \
         --sample-rate 4000`), target 5 % RMS over 30 s:\n",
        a.model.display(),
        CANDIDATES.join(",")
    );
    for (spec_path, sets) in &a.specs {
        let paper = ["a_g", "a_m_dot", "I"];
        let encoders = ["a_g", "a_m", "I"];
        let minimal: Vec<String> = sets
            .minimal
            .iter()
            .map(|m| format!("`[{}]`", m.join(", ")))
            .collect();
        let _ = writeln!(
            out,
            "- `{}`: the paper's set `[a_g, a_m_dot, I]` gives d1 {} (it drifts), d2 {}; \
             `[a_g, a_m, I]` gives d1 {}, d2 {}, d3 {}; minimal sets within 5 %: {}; the joint \
             encoder of `[a_g, a_m, I]` needs {}.",
            spec_path.display(),
            relative(sets, &paper, "d1"),
            relative(sets, &paper, "d2"),
            relative(sets, &encoders, "d1"),
            relative(sets, &encoders, "d2"),
            relative(sets, &encoders, "d3"),
            if minimal.is_empty() {
                "none".into()
            } else {
                minimal.join(", ")
            },
            joint_encoder_need(sets)
        );
    }
    let _ = writeln!(out);
}

/// The predicted error of fault `f` relative to its size with the sensors `outputs`.
fn relative(sets: &Sets, outputs: &[&str], f: &str) -> String {
    sets.sets
        .iter()
        .find(|s| {
            s.outputs
                .iter()
                .map(String::as_str)
                .eq(outputs.iter().copied())
        })
        .and_then(|s| s.relative.get(f).copied())
        .map_or("no observer".into(), percent)
}

/// What the joint encoder of `[a_g, a_m, I]` needs: its quantum, and in bits over a turn.
fn joint_encoder_need(sets: &Sets) -> String {
    sets.requirements
        .get("a_g,a_m,I")
        .and_then(|r| r.get("a_g"))
        .map_or(NONE.into(), |r| {
            format!(
                "a quantum ≤ {} rad ({:.1} bits over a turn)",
                six_digits(r.quantum_max),
                (2.0 * std::f64::consts::PI / r.quantum_max).log2()
            )
        })
}
