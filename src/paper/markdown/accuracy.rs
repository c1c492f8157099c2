//! The accuracy sections of the report: per scenario its figures, table of every metric
//! and lag; the generated observers against the runtime's; the exact observers by sample
//! rate and by sensor set.

use super::figures::figure_list;
use super::lags::lag_section;
use super::names::{unit_of, variant_label};
use crate::paper::comparison::worst_difference;
use crate::paper::study::{ScenarioRuns, SensorSetRun};
use lda_runtime::assess::metrics::FaultMetrics;
use lda_runtime::observe::observer::Variant;
use lda_runtime::out::format::{percent, three_digits_exp, two_digits_sci, NONE};
use lda_runtime::run::scenario::Scenario;
use lda_runtime::run::simulate::Outcome;
use lda_synth::Design;
use std::fmt::Write;

/// What a metric is measured in.
#[derive(Clone, Copy)]
enum Unit {
    /// Percent of the fault's size.
    OfSize,
    /// Percent of the fault's active samples.
    OfActive,
    /// Seconds.
    Seconds,
    /// The fault's own unit.
    Fault,
}

impl Unit {
    fn label(self, d: &Design, fault: &str) -> String {
        match self {
            Unit::OfSize => "% of size".into(),
            Unit::OfActive => "% of active samples".into(),
            Unit::Seconds => "s".into(),
            Unit::Fault => unit_of(d, fault).into(),
        }
    }
}

type Get = fn(&FaultMetrics) -> String;

/// The rows of a scenario's table: metric, unit, value. Each is defined in the glossary.
const ROWS: [(&str, Unit, Get); 8] = [
    ("size", Unit::Fault, |x| two_digits_sci(x.size)),
    ("rms_rel", Unit::OfSize, |x| percent(x.rms_rel)),
    ("max_rel", Unit::OfSize, |x| percent(x.max_rel)),
    ("crosstalk", Unit::OfSize, |x| percent(x.crosstalk)),
    ("fault_free_rel", Unit::OfSize, |x| {
        percent(x.fault_free_rel)
    }),
    ("excluded_fraction", Unit::OfActive, |x| {
        percent(x.excluded_fraction)
    }),
    ("settle_s", Unit::Seconds, |x| {
        x.settle_s.map_or("never".into(), |s| format!("{s:.3}"))
    }),
    ("rms_error", Unit::Fault, |x| two_digits_sci(x.rms_error)),
];

/// The section of scenario `s`: its figures (the PNG files of its folder, none where the
/// folder is missing), then its accuracy table.
pub(super) fn accuracy(
    out: &mut String,
    d: &Design,
    s: &Scenario,
    o: &Outcome,
    figures: Option<&(String, Vec<String>)>,
) {
    let m = &o.metrics;
    let _ = writeln!(out, "## Scenario `{}`\n\n{}\n", s.name, s.description);
    if let Some((folder, pngs)) = figures {
        figure_list(out, d, folder, pngs);
    }
    let variants: Vec<&String> = m.variants.keys().collect();
    let mut head = String::from("| fault | metric | unit |");
    let mut rule = String::from("|---|---|---|");
    for v in &variants {
        let _ = write!(head, " {} |", variant_label(v));
        rule.push_str("---|");
    }
    let _ = writeln!(out, "{head}\n{rule}");
    let faults: Vec<&String> = m
        .variants
        .values()
        .next()
        .map(|f| f.keys().collect())
        .unwrap_or_default();
    for f in &faults {
        for (name, unit, get) in &ROWS {
            let mut line = format!("| {f} | `{name}` | {} |", unit.label(d, f));
            for v in &variants {
                let cell = m.variants[*v].get(*f).map_or(NONE.into(), get);
                let _ = write!(line, " {cell} |");
            }
            let _ = writeln!(out, "{line}");
        }
    }
    let _ = writeln!(out);
    lag_section(out, s, o, d);
    if let Some(p) = &m.plant.servo {
        let _ = writeln!(
            out,
            "Plant: peak current {:.2} A, peak amplifier output {:.2} V (input {:.4} V), tracking error rms {} rad, max {} rad.\n",
            p.peak_current, p.peak_voltage, p.peak_u, two_digits_sci(p.tracking_rms), two_digits_sci(p.tracking_max)
        );
    }
}

/// The same scenarios with the generated observers: equality and time.
pub(super) fn generated(out: &mut String, runs: &[ScenarioRuns]) {
    let _ = writeln!(out, "## Generated versus runtime observers\n");
    let _ = writeln!(
        out,
        "Each scenario run again with the observers `lda_macros::observers!` compiled into \
         the binary from the same model file (`lda simulate --observers generated`; files in \
         `<scenario>-generated/`). Observer time is the wall-clock time spent stepping the \
         observers (every variant) over the whole run.\n"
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
            "| {} | {a:.2} | {b:.2} | {:.1}× | {} | {} |",
            r.scenario.name,
            a / b,
            if w == 0.0 {
                "0".into()
            } else {
                two_digits_sci(w)
            },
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

/// Accuracy of the exact observers against the sample rate of the sensors.
pub(super) fn rates(out: &mut String, s: &Scenario, o: &Outcome, sweep: &[(f64, Outcome)]) {
    let _ = writeln!(out, "## Sample rate\n");
    let _ = writeln!(
        out,
        "Scenario `{}`, exact observers, each row at the sample rate and plant step it ran \
         with. O1 integrates the sampled motor speed open loop into c·i_g/H·a_m (≈ 7·10³ per \
         rad), so the interpolation error of the speed at its kinks (friction at reversals, \
         sticking, fault switchings) becomes a gear-friction offset; the other observers are \
         far less sensitive.\n",
        s.name
    );
    let all = sweep.iter().map(|(_, o)| o).chain([o]).map(|o| {
        let m = &o.metrics;
        let cells = format!(
            "{} | {} | {}",
            m.sample_rate,
            1e3 / m.sample_rate,
            three_digits_exp(m.plant_step)
        );
        (cells, o)
    });
    exact_table(
        out,
        "sample rate (Hz) | sample interval (ms) | plant step (s)",
        all,
    );
}

/// The paper's sensors against the industrial set, by rate.
pub(super) fn sensor_sets(out: &mut String, sets: &[SensorSetRun]) {
    let _ = writeln!(out, "## Sensor sets\n");
    let _ = writeln!(
        out,
        "The section-5 trajectory and constant faults, exact observers, ideal sensors, with the \
         paper's sensors (joint angle, motor speed, current: `a_g, a_m_dot, I`) and with the set \
         an industrial drive has (joint encoder, motor encoder, current: `a_g, a_m, I`, \
         `models/servo-encoder.json`, its scenarios in `models/scenarios/`), whose cascade \
         takes the motor speed from a backward difference of the motor encoder: `rms_rel` and \
         `crosstalk` of each fault (see Metrics).\n"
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
            "`{}` | `{}` | {} | {}",
            r.outputs.join(", "),
            r.model,
            r.outcome.metrics.sample_rate,
            three_digits_exp(r.outcome.metrics.plant_step)
        );
        (cells, &r.outcome)
    });
    exact_table(
        out,
        "outputs | model | sample rate (Hz) | plant step (s)",
        rows,
    );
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
        let _ = write!(head, " {f} `rms_rel` (%) | {f} `crosstalk` (%) |");
        rule.push_str("---|---|");
    }
    let _ = writeln!(out, "{head}\n{rule}");
    for (cells, o) in rows {
        let mut line = format!("| {cells} |");
        for f in &faults {
            match exact(o).and_then(|m| m.get(f)) {
                Some(m) => {
                    let _ = write!(line, " {} | {} |", percent(m.rms_rel), percent(m.crosstalk));
                }
                None => line.push_str(" — | — |"),
            }
        }
        let _ = writeln!(out, "{line}");
    }
    let _ = writeln!(out);
}
