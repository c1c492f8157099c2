//! The "Real sensors" section of `lda paper`: a documented sensor spec, what it does to the
//! paper's sensor set and to the encoder set by the linear analysis, the analysis beside
//! short Monte Carlo campaigns, the false-alarm rate of the analysis's thresholds, and the
//! sensor-set advice for the servo.

use crate::failure::{stop_requested, Failure};
use crate::text::num;
use indexmap::IndexMap;
use lda_runtime::campaign::summary::{summarise, Stats, Summary};
use lda_runtime::campaign::{Campaign, Hooks, Predictor};
use lda_runtime::predict::prediction::{at_point, read_sensors, Trajectory};
use lda_runtime::predict::sensor_sets::{study, Question};
use lda_runtime::sim::sensors::Sensor;
use lda_synth::diagnose::robustness::{robustness, At, Bias, RobustnessOptions};
use lda_synth::{Analysis, Design, Model};
use std::fmt::Write as _;
use std::path::Path;

/// Runs of each campaign in the report (the full campaigns: `lda campaign`).
const RUNS: u64 = 4;
/// The campaigns' sample rate, for the analysis at the operating point.
const RATE: f64 = 4000.0;

/// The section, or `None` where the models folder lacks its files.
pub fn section(models: &Path) -> Result<Option<String>, Failure> {
    let spec_path = models.join("sensors/servo-realistic.json");
    let precise_path = models.join("sensors/servo-precision.json");
    let campaigns = models.join("campaigns");
    let needed = [
        spec_path.clone(),
        precise_path.clone(),
        campaigns.join("servo-encoder-4khz.json"),
        campaigns.join("servo-encoder-4khz-false-alarms.json"),
        models.join("servo-encoder.json"),
    ];
    if let Some(missing) = needed.iter().find(|p| !p.exists()) {
        println!(
            "{}: not found; the report has no Real sensors section",
            missing.display()
        );
        return Ok(None);
    }
    let spec = read_sensors(&spec_path).map_err(|e| e.to_string())?;
    let mut out = String::new();
    let _ = writeln!(out, "## Real sensors\n");
    spec_table(&mut out, &spec_path, &spec)?;
    let sizes: IndexMap<String, f64> = [("d1", 0.02), ("d2", 0.02), ("d3", 0.2)]
        .map(|(f, v)| (f.to_string(), v))
        .into_iter()
        .collect();
    for file in ["servo.json", "servo-encoder.json"] {
        structure(&mut out, &models.join(file), &spec, &sizes)?;
    }
    monte_carlo(&mut out, &campaigns.join("servo-encoder-4khz.json"))?;
    false_alarms(
        &mut out,
        &campaigns.join("servo-encoder-4khz-false-alarms.json"),
    )?;
    advice(&mut out, models, &spec_path, &precise_path, &sizes)?;
    Ok(Some(out))
}

fn spec_table(
    out: &mut String,
    path: &Path,
    spec: &IndexMap<String, Sensor>,
) -> Result<(), Failure> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Failure::Io(format!("{}: {e}", path.display())))?;
    let v: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    let _ = writeln!(
        out,
        "The documented realistic spec, `{}` (`lda robustness MODEL --sensors` and `lda sensors \
         --spec` read it):\n\n| output | noise σ | bias | quantum |\n|---|---|---|---|",
        path.display()
    );
    for (y, s) in spec {
        let _ = writeln!(
            out,
            "| `{y}` | {} | {} | {} |",
            num(s.noise),
            num(s.bias),
            num(s.step())
        );
    }
    let _ = writeln!(out);
    for n in v["notes"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|n| n.as_str())
    {
        let _ = writeln!(out, "- {n}");
    }
    let _ = writeln!(out);
    Ok(())
}

fn designed(path: &Path) -> Result<(Model, Design), Failure> {
    let model = Model::from_file(path).map_err(|e| e.to_string())?;
    let analysis = Analysis::of(&model).map_err(|e| e.to_string())?;
    let design = Design::new(&analysis).map_err(|e| e.to_string())?;
    Ok((model, design))
}

/// Per fault: what each output's bias does, and the predicted error under the spec.
fn structure(
    out: &mut String,
    path: &Path,
    spec: &IndexMap<String, Sensor>,
    sizes: &IndexMap<String, f64>,
) -> Result<(), Failure> {
    let (model, design) = designed(path)?;
    let opts = RobustnessOptions {
        sample_rate: RATE,
        ..RobustnessOptions::default()
    };
    let r =
        robustness(&model, &design, &At::operating(&model), &opts).map_err(|e| e.to_string())?;
    let _ = writeln!(
        out,
        "`{}` (outputs `{}`), at the operating point, {} Hz, over 30 s (`lda robustness {} \
         --sensors …`):\n\n| fault | orders | a bias on… | predicted RMS | of the size |\n|---|---|---|---|---|",
        path.display(),
        model.outputs.join(", "),
        num(RATE),
        path.display()
    );
    for (f, fr) in &r.faults {
        let kinds: Vec<String> = fr
            .outputs
            .iter()
            .filter_map(|(y, e)| match &e.bias {
                Bias::Drift { rate, rows } => Some(format!(
                    "`{y}` DRIFTS {} {}/s per unit (row {})",
                    num(*rate),
                    fr.unit,
                    rows.iter()
                        .map(|r| r.to_string())
                        .collect::<Vec<_>>()
                        .join(", ")
                )),
                Bias::Offset { gain } if *gain != 0.0 => {
                    Some(format!("`{y}` offset {}", num(*gain)))
                }
                _ => None,
            })
            .collect();
        let p = at_point(fr, spec, opts.horizon_s);
        let order = design.observer(f).map_or(0, |o| o.order);
        let rel = sizes.get(f).map_or(f64::NAN, |s| p.rms / s);
        let _ = writeln!(
            out,
            "| {f} | {order} | {} | {} {} | {} % |",
            kinds.join("; "),
            num(p.rms),
            fr.unit,
            num(rel * 100.0)
        );
    }
    let _ = writeln!(out);
    Ok(())
}

/// `RUNS` runs of the campaign at `path`, with the analysis beside them; with `truth`, the
/// controller reads the true outputs.
fn run_campaign(path: &Path, truth: bool) -> Result<(Campaign, Summary), Failure> {
    let mut c = Campaign::from_file(path).map_err(|e| e.to_string())?;
    c.set_runs(RUNS).map_err(|e| e.to_string())?;
    if truth {
        c.scenario.controller_inputs = lda_runtime::run::scenario::ControllerInputs::True;
    }
    let traj = Trajectory::of_campaign(&c).map_err(|e| e.to_string())?;
    let done = |_: u64| {};
    let hooks = Hooks {
        done: &done,
        stop: &stop_requested,
    };
    let indices: Vec<u64> = (0..c.runs).collect();
    let lines = c
        .run(&indices, Some(&traj as &dyn Predictor), &hooks)
        .map_err(|e| e.to_string())?;
    let values: Vec<serde_json::Value> = lines
        .iter()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect();
    let summary = summarise(&c.name, &values);
    Ok((c, summary))
}

fn q(s: Option<&Stats>, f: fn(&Stats) -> Option<f64>) -> String {
    s.and_then(f).map_or("—".into(), num)
}

fn monte_carlo(out: &mut String, path: &Path) -> Result<(), Failure> {
    let runs = Campaign::from_file(path).map_or(0, |c| c.runs);
    let _ = writeln!(
        out,
        "Analysis beside Monte Carlo: {RUNS} runs of `{}` (`lda campaign {}` runs its {runs}), \
         the exact observers' `rms_error` (size units) against the prediction along the ideal \
         run with each run's drawn sensors; once as the drive is, and once with the controller \
         reading the true outputs (`\"controller_inputs\": \"true\"`), so that the sensors reach \
         the observers only:\n\n| controller reads | fault | measured p05 | p50 | p95 | \
         predicted p50 | measured / predicted p05 | p50 | p95 |\n|---|---|---|---|---|---|---|---|---|",
        path.display(),
        path.display()
    );
    for truth in [false, true] {
        let (_, s) = run_campaign(path, truth)?;
        let reads = if truth { "true outputs" } else { "the sensors" };
        for (f, m) in s.variants.get("exact").into_iter().flatten() {
            let e = m.get("rms_error");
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
    Ok(())
}

fn false_alarms(out: &mut String, path: &Path) -> Result<(), Failure> {
    let (c, s) = run_campaign(path, false)?;
    let alpha = c
        .scenario
        .detection
        .as_ref()
        .and_then(|d| d.false_alarm)
        .unwrap_or(f64::NAN);
    let _ = writeln!(
        out,
        "Detection: {RUNS} fault-free runs of `{}` ({}), thresholds on |d̂| from the analysis for \
         a false-alarm rate of {} % of the samples; the fraction of armed samples in alarm:\n\n\
         | fault | threshold p50 | false alarms p05 | p50 | p95 | asked |\n|---|---|---|---|---|---|",
        path.display(),
        c.description,
        num(alpha * 100.0)
    );
    for (f, m) in s.variants.get("exact").into_iter().flatten() {
        let fa = m.get("detection.false_alarm_fraction");
        let h = m.get("detection.threshold");
        let pct = |v: Option<f64>| v.map_or("—".into(), |x| format!("{} %", num(x * 100.0)));
        let _ = writeln!(
            out,
            "| {f} | {} | {} | {} | {} | {} % |",
            q(h, |s| s.p50),
            pct(fa.and_then(|s| s.p05)),
            pct(fa.and_then(|s| s.p50)),
            pct(fa.and_then(|s| s.p95)),
            num(alpha * 100.0)
        );
    }
    let _ = writeln!(out);
    Ok(())
}

fn advice(
    out: &mut String,
    models: &Path,
    realistic: &Path,
    precise: &Path,
    sizes: &IndexMap<String, f64>,
) -> Result<(), Failure> {
    let path = models.join("servo.json");
    let text = std::fs::read_to_string(&path)
        .map_err(|e| Failure::Io(format!("{}: {e}", path.display())))?;
    let candidates: Vec<String> = ["a_g", "a_g_dot", "a_m", "a_m_dot", "I"]
        .map(String::from)
        .to_vec();
    let _ = writeln!(
        out,
        "Sensor-set advice (`lda sensors {} --candidates {} --spec … --sizes d1=0.02,d2=0.02,d3=0.2 \
         --sample-rate 4000`), target 5 % RMS over 30 s:\n",
        path.display(),
        candidates.join(",")
    );
    for spec_path in [realistic, precise] {
        let spec = read_sensors(spec_path).map_err(|e| e.to_string())?;
        let file = path.display().to_string();
        let question = Question {
            text: &text,
            file: &file,
            candidates: &candidates,
            spec: &spec,
            target: 0.05,
            sizes,
            options: RobustnessOptions {
                sample_rate: RATE,
                ..RobustnessOptions::default()
            },
        };
        let sets = study(&question).map_err(|e| e.to_string())?;
        let rel = |outputs: &[&str], f: &str| {
            sets.sets
                .iter()
                .find(|s| {
                    s.outputs
                        .iter()
                        .map(String::as_str)
                        .eq(outputs.iter().copied())
                })
                .and_then(|s| s.relative.get(f).copied())
                .map_or("no observer".into(), |r| format!("{} %", num(r * 100.0)))
        };
        let minimal: Vec<String> = sets
            .minimal
            .iter()
            .map(|m| format!("`[{}]`", m.join(", ")))
            .collect();
        let need = sets
            .requirements
            .get("a_g,a_m,I")
            .and_then(|r| r.get("a_g"))
            .map_or("—".into(), |r| {
                format!(
                    "a quantum ≤ {} rad ({:.1} bits over a turn)",
                    num(r.quantum_max),
                    (2.0 * std::f64::consts::PI / r.quantum_max).log2()
                )
            });
        let _ = writeln!(
            out,
            "- `{}`: the paper's set `[a_g, a_m_dot, I]` gives d1 {} (it drifts), d2 {}; \
             `[a_g, a_m, I]` gives d1 {}, d2 {}, d3 {}; minimal sets within 5 %: {}; the joint \
             encoder of `[a_g, a_m, I]` needs {}.",
            spec_path.display(),
            rel(&["a_g", "a_m_dot", "I"], "d1"),
            rel(&["a_g", "a_m_dot", "I"], "d2"),
            rel(&["a_g", "a_m", "I"], "d1"),
            rel(&["a_g", "a_m", "I"], "d2"),
            rel(&["a_g", "a_m", "I"], "d3"),
            if minimal.is_empty() {
                "none".into()
            } else {
                minimal.join(", ")
            },
            need
        );
    }
    let _ = writeln!(out);
    Ok(())
}
