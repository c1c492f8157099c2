//! `report.md` of `lda paper`: observers, errata, gains, accuracy, plant peaks, run time.

use lda_runtime::observer::Variant;
use lda_runtime::scenario::Scenario;
use lda_runtime::simulate::Outcome;
use lda_synth::check::{self, Reference};
use lda_synth::correction::CorrectionStatus;
use lda_synth::expr::Expr;
use lda_synth::report::GainsReport;
use lda_synth::{Design, Model};
use std::fmt::Write;
use std::path::Path;
use std::time::Instant;

/// One scenario run twice: by the generic runtime and by the generated observers.
pub struct Run {
    /// The scenario.
    pub scenario: Scenario,
    /// With the generic runtime observers.
    pub runtime: Outcome,
    /// With the observers `lda-macros` compiled into the binary.
    pub generated: Outcome,
}

/// One run of a sensor set at one rate (exact observers, ideal sensors).
pub struct SensorSetRun {
    /// The model file of the set.
    pub model: String,
    /// Its outputs.
    pub outputs: Vec<String>,
    /// The run.
    pub outcome: Outcome,
}

/// The runs of `lda paper`.
pub struct Runs<'a> {
    /// Both section-5 scenarios.
    pub scenarios: &'a [Run],
    /// The first scenario at lower sample rates.
    pub sweep: &'a [(f64, Outcome)],
    /// The paper's and the industrial sensor set at 1 and 20 kHz.
    pub sensor_sets: &'a [SensorSetRun],
    /// The "Real sensors" section, where the models folder has its files.
    pub real_sensors: Option<&'a str>,
    /// The "Drift-free identification" section, where the models folder has its files.
    pub drift_free: Option<&'a str>,
}

/// The whole report.
pub fn paper(
    model: &Model,
    d: &Design,
    reference: &Path,
    all: &Runs<'_>,
    started: Instant,
) -> Result<String, String> {
    let (runs, sweep) = (all.scenarios, all.sweep);
    let reference = Reference::from_file(reference, model).map_err(|e| e.to_string())?;
    let checked = check::run(model, &reference).map_err(|e| e.to_string())?;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "# Section 5 of Filaretov, Zuev, Zhirabok, Protsenko (2017), reproduced\n"
    );
    let _ = writeln!(
        out,
        "Produced by `cargo run --release -- paper` from `{}` and `models/scenarios/`. \
         Figures: one folder per scenario (SVG and PNG).\n",
        model.file
    );
    observers(&mut out, d);
    errata(&mut out, &checked);
    gains(&mut out, d);
    for r in runs {
        accuracy(&mut out, &r.scenario, &r.runtime);
    }
    generated(&mut out, runs);
    if let Some(r) = runs.first() {
        rates(&mut out, &r.scenario, &r.runtime, sweep);
    }
    sensor_sets(&mut out, all.sensor_sets);
    for section in [all.drift_free, all.real_sensors].into_iter().flatten() {
        out.push_str(section);
    }
    let _ = writeln!(out, "## Run time\n");
    for r in runs {
        let _ = writeln!(
            out,
            "- {}: {:.2} s for {} s of simulated time (runtime observers), {:.2} s (generated)",
            r.scenario.name,
            r.runtime.metrics.run_time_s,
            r.scenario.duration,
            r.generated.metrics.run_time_s
        );
    }
    let _ = writeln!(
        out,
        "- whole `lda paper`: {:.2} s\n",
        started.elapsed().as_secs_f64()
    );
    Ok(out)
}

/// Largest |a − b| / max(|a|, |b|) over every estimate of every observer (0 where equal).
fn worst_difference(a: &Outcome, b: &Outcome) -> f64 {
    let mut w = 0.0f64;
    for (oa, ob) in a.trace.observers.iter().zip(&b.trace.observers) {
        for (x, y) in [
            (&oa.size, &ob.size),
            (&oa.additive, &ob.additive),
            (&oa.residual, &ob.residual),
        ] {
            for (p, q) in x.iter().zip(y.iter()) {
                if p != q {
                    w = w.max((p - q).abs() / p.abs().max(q.abs()));
                }
            }
        }
    }
    w
}

/// The same scenarios with the generated observers: equality and time.
fn generated(out: &mut String, runs: &[Run]) {
    let _ = writeln!(out, "## Generated versus runtime observers\n");
    let _ = writeln!(
        out,
        "Each scenario run again with the observers `lda_macros::observers!` compiled into \
         the binary from the same model file (`lda simulate --observers generated`; files in \
         `<scenario>-generated/`). Observer time is the wall-clock time spent stepping the \
         observers (both variants) over the whole run.\n"
    );
    let _ = writeln!(
        out,
        "| scenario | observer time, runtime (s) | generated (s) | runtime / generated | worst relative difference of size, d̂, r | samples |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|");
    let mut worst = 0.0f64;
    for r in runs {
        let (a, b) = (
            r.runtime.metrics.observer_time_s,
            r.generated.metrics.observer_time_s,
        );
        let w = worst_difference(&r.runtime, &r.generated);
        worst = worst.max(w);
        let _ = writeln!(
            out,
            "| {} | {a:.2} | {b:.3} | {:.0}× | {:.1e} | {} |",
            r.scenario.name,
            a / b,
            w,
            r.runtime.trace.t.len()
        );
    }
    let agree = if worst == 0.0 {
        "agree to the last bit at every sample, and every metric above holds for both".to_string()
    } else {
        format!("differ by at most {worst:.1e} (relative)")
    };
    let _ = writeln!(
        out,
        "\nThe two share the observer kernel and evaluate every expression in the same order; \
         in f64 they {agree}.\n"
    );
}

fn list(row: &[Expr]) -> String {
    row.iter()
        .map(Expr::to_string)
        .collect::<Vec<_>>()
        .join(", ")
}

fn matrix(out: &mut String, name: &str, rows: &[Vec<Expr>]) {
    let body: Vec<String> = rows.iter().map(|r| format!("[{}]", list(r))).collect();
    let _ = writeln!(out, "- {name} = [{}]", body.join("; "));
}

fn observers(out: &mut String, d: &Design) {
    let _ = writeln!(out, "## The observers (closed forms)\n");
    let _ = writeln!(
        out,
        "x*' = F*x* + G*u + B* + M*y + P_x x* + P_y y + w(r), r = N y − x*₁, with F* the shift \
         matrix; `xs_i` is x*_i, outputs are named as the states they measure.\n"
    );
    for o in &d.observers {
        let _ = writeln!(
            out,
            "### {} — order {}, fault in row v = {}\n",
            o.fault,
            o.order,
            o.entry_row + 1
        );
        let _ = writeln!(out, "- N = [{}]", list(&o.n));
        matrix(out, "Φ", &o.phi);
        matrix(out, "M*", &o.mstar);
        matrix(out, "G*", &o.gstar);
        let _ = writeln!(out, "- B* = [{}]", list(&o.bstar));
        for (s, e) in &o.reconstruction {
            let _ = writeln!(out, "- {s} = {e}");
        }
        match o.correction.status {
            CorrectionStatus::Exact => {
                matrix(out, "P_x", &o.correction.px);
                matrix(out, "P_y", &o.correction.py);
            }
            other => {
                let _ = writeln!(out, "- Φ̇ correction: {}", other.as_str());
            }
        }
        let l = &o.identification;
        let _ = writeln!(
            out,
            "- identification: {} = d̂ / ({}), d̂ from the {}; held while |{}| < {} and {} s after\n",
            l.size,
            l.regressor,
            l.from.as_str(),
            l.excitation,
            l.min_excitation,
            l.hold_s
        );
    }
    if !d.rates.is_empty() {
        let _ = writeln!(
            out,
            "Rates: {}\n",
            d.rates
                .iter()
                .map(|(n, e)| format!("{n} = {e}"))
                .collect::<Vec<_>>()
                .join("; ")
        );
    }
}

fn errata(out: &mut String, c: &check::CheckOutcome) {
    let _ = writeln!(out, "## Errata of the printed observers (eq. 9–11)\n");
    let _ = writeln!(
        out,
        "| observer | entry | printed | derived | recorded |\n|---|---|---|---|---|"
    );
    for diff in &c.differences {
        let derived = diff
            .derived_sym
            .clone()
            .unwrap_or_else(|| format!("{:?}", diff.derived));
        let _ = writeln!(
            out,
            "| {} | {}[{},{}] | `{}` | `{}` | {} |",
            diff.observer,
            diff.matrix,
            diff.row,
            diff.col,
            diff.printed,
            derived,
            if diff.erratum.is_some() { "yes" } else { "NO" }
        );
    }
    let _ = writeln!(
        out,
        "\nCheck {}: every difference is a recorded erratum and the corrected observers satisfy eq. 8.\n",
        if c.passed { "passed" } else { "FAILED" }
    );
}

fn gains(out: &mut String, d: &Design) {
    let g = GainsReport::new(d);
    let _ = writeln!(out, "## Feedback gains and poles (eq. 22–24, 27)\n");
    let _ = writeln!(
        out,
        "| observer | scheme | T | poles | open-loop rows |\n|---|---|---|---|---|"
    );
    for o in &g.observers {
        let t: Vec<String> = o
            .feedback
            .gains
            .iter()
            .map(|x| format!("{x:.4e}"))
            .collect();
        let p: Vec<String> = o
            .feedback
            .poles
            .iter()
            .map(|p| {
                if p.im == 0.0 {
                    format!("{:.2}", p.re)
                } else {
                    format!("{:.2}{:+.2}i", p.re, p.im)
                }
            })
            .collect();
        let rows: Vec<String> = o
            .open_loop_rows
            .iter()
            .map(|r| (r + 1).to_string())
            .collect();
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} | {} |",
            o.fault,
            o.feedback.scheme,
            t.join(", "),
            p.join(", "),
            rows.join(", ")
        );
    }
    let _ = writeln!(out);
}

fn pct(x: f64) -> String {
    format!("{:.3} %", 100.0 * x)
}

fn accuracy(out: &mut String, s: &Scenario, o: &Outcome) {
    let m = &o.metrics;
    let _ = writeln!(out, "## Scenario `{}`\n\n{}\n", s.name, s.description);
    let _ = writeln!(out, "![overview]({}/overview.png)\n", s.name);
    let variants: Vec<&String> = m.variants.keys().collect();
    let mut head = String::from("| fault | metric |");
    let mut rule = String::from("|---|---|");
    for v in &variants {
        let _ = write!(head, " {v} |");
        rule.push_str("---|");
    }
    let _ = writeln!(out, "{head}\n{rule}");
    let faults: Vec<&String> = m
        .variants
        .values()
        .next()
        .map(|f| f.keys().collect())
        .unwrap_or_default();
    type Get = fn(&lda_runtime::metrics::FaultMetrics) -> String;
    let rows: [(&str, Get); 7] = [
        ("rms_rel", |x| pct(x.rms_rel)),
        ("max_rel", |x| pct(x.max_rel)),
        ("crosstalk", |x| pct(x.crosstalk)),
        ("excluded_fraction", |x| pct(x.excluded_fraction)),
        ("settle_s", |x| {
            x.settle_s.map_or("never".into(), |s| format!("{s:.3}"))
        }),
        ("fault_free_rel", |x| pct(x.fault_free_rel)),
        ("rms_error", |x| format!("{:.3e}", x.rms_error)),
    ];
    for f in &faults {
        for (name, get) in &rows {
            let mut line = format!("| {f} | {name} |");
            for v in &variants {
                let cell = m.variants[*v].get(*f).map_or("—".into(), get);
                let _ = write!(line, " {cell} |");
            }
            let _ = writeln!(out, "{line}");
        }
    }
    if let Some(p) = &m.plant.servo {
        let _ = writeln!(
            out,
            "\nPlant: peak current {:.2} A, peak amplifier output {:.2} V (input {:.4} V), tracking error rms {:.2e} rad, max {:.2e} rad.\n",
            p.peak_current, p.peak_voltage, p.peak_u, p.tracking_rms, p.tracking_max
        );
    }
}

/// The paper's sensors against the industrial set, by rate.
fn sensor_sets(out: &mut String, sets: &[SensorSetRun]) {
    let _ = writeln!(out, "## Sensor sets\n");
    let _ = writeln!(
        out,
        "The section-5 trajectory and constant faults, exact observers, ideal sensors, with the \
         paper's sensors (joint angle, motor speed, current: `a_g, a_m_dot, I`) and with the set \
         an industrial drive has (joint encoder, motor encoder, current: `a_g, a_m, I`, \
         `models/servo-encoder.json`, its scenarios in `models/scenarios/`), whose cascade \
         takes the motor speed from a backward difference of the motor encoder. RMS error of \
         each estimate relative to the fault size (`rms_rel`) and the largest estimate while \
         that fault is off (`crosstalk`), relative to its size.\n"
    );
    let first = sets.first().map(|r| r.model.as_str());
    if sets.iter().all(|r| Some(r.model.as_str()) == first) {
        let _ = writeln!(
            out,
            "The models folder holds no `scenarios/servo-encoder*.json`: only the paper's set ran.\n"
        );
    }
    let rows = sets.iter().map(|r| {
        let cells = format!(
            "`{}` | `{}` | {} Hz",
            r.outputs.join(", "),
            r.model,
            r.outcome.metrics.sample_rate
        );
        (cells, &r.outcome)
    });
    exact_table(out, "outputs | model | sample rate", rows);
}

/// A table of the exact observers' rms_rel and crosstalk per fault (the faults of the first
/// row), one row per run, after the row's own `cells` under the header `first`.
fn exact_table<'a>(
    out: &mut String,
    first: &str,
    rows: impl Iterator<Item = (String, &'a Outcome)>,
) {
    let exact = |o: &'a Outcome| o.metrics.variants.get(Variant::Exact.name());
    let mut rows = rows.peekable();
    let faults: Vec<String> = rows
        .peek()
        .and_then(|(_, o)| exact(o))
        .map(|f| f.keys().cloned().collect())
        .unwrap_or_default();
    let mut head = format!("| {first} |");
    let mut rule = "|---".repeat(first.split('|').count()) + "|";
    for f in &faults {
        let _ = write!(head, " {f} rms_rel | {f} crosstalk |");
        rule.push_str("---|---|");
    }
    let _ = writeln!(out, "{head}\n{rule}");
    for (cells, o) in rows {
        let mut line = format!("| {cells} |");
        for f in &faults {
            match exact(o).and_then(|m| m.get(f)) {
                Some(m) => {
                    let _ = write!(line, " {} | {} |", pct(m.rms_rel), pct(m.crosstalk));
                }
                None => line.push_str(" — | — |"),
            }
        }
        let _ = writeln!(out, "{line}");
    }
    let _ = writeln!(out);
}

/// Accuracy of the exact observers against the sample rate of the sensors.
fn rates(out: &mut String, s: &Scenario, o: &Outcome, sweep: &[(f64, Outcome)]) {
    let _ = writeln!(out, "## Sample rate\n");
    let _ = writeln!(
        out,
        "Scenario `{}`, exact observers, plant step 1e-4 s (at most the sample interval). O1 integrates the sampled motor \
         speed open loop into c·i_g/H·a_m (≈ 7·10³ per rad), so the interpolation error of the \
         speed at its kinks (friction at reversals, sticking, fault switchings) becomes a \
         gear-friction offset; the other observers are far less sensitive.\n",
        s.name
    );
    let all = sweep
        .iter()
        .map(|(r, o)| (*r, o))
        .chain([(s.sample_rate, o)])
        .map(|(rate, o)| (format!("{rate} Hz"), o));
    exact_table(out, "sample rate", all);
}
