//! The summary of one scenario run, as `lda simulate` and `lda paper` print it and as
//! `summary.txt` holds it: run time, plant peaks, then one line per variant and fault.

use lda_runtime::assess::metrics::{DetectionMetrics, FaultMetrics};
use lda_runtime::out::format::{percent_fixed, six_digits, NONE};
use lda_runtime::run::simulate::Outcome;

/// The summary of the run `label` (e.g. `paper-constant (runtime observers)`): one line per
/// variant and fault, rms_rel, max_rel, crosstalk; with detection, a second line of its
/// alarms. A fault that is never active (its size is 0) has no relative error: its line
/// gives the largest |estimate| instead, and a run where no fault is active says so first.
pub fn summary(label: &str, o: &Outcome) -> String {
    let m = &o.metrics;
    let mut lines = vec![format!(
        "scenario {label}: run time {:.2} s (observers {:.2} s), {}",
        m.run_time_s,
        m.observer_time_s,
        peaks(o)
    )];
    if !m.mismatch.is_none() {
        lines.push(format!("  {}", m.mismatch.describe()));
    }
    if !m.sensors.is_empty() {
        let names: Vec<&str> = m.sensors.keys().map(String::as_str).collect();
        lines.push(format!(
            "  sensors not ideal: {} (seed {})",
            names.join(", "),
            m.seed
        ));
    }
    if let Some(warning) = no_fault_active(o) {
        lines.push(warning);
    }
    for (v, faults) in &m.variants {
        for (f, fm) in faults {
            lines.push(fault_line(v, f, fm));
            if let Some(d) = &fm.detection {
                lines.push(detection_line(d));
            }
        }
    }
    lines.extend(frozen_note(&m.variants));
    lines.join("\n")
}

/// Where the frozen variant is far off while the exact one is not: that it is the paper's
/// observer without the Φ̇x correction, so the error is the expected finding.
fn frozen_note(
    variants: &indexmap::IndexMap<String, indexmap::IndexMap<String, FaultMetrics>>,
) -> Option<String> {
    let (frozen, exact) = (variants.get("frozen")?, variants.get("exact")?);
    let off: Vec<&str> = frozen
        .iter()
        .filter(|(f, m)| {
            let e = exact.get(*f).map_or(f64::INFINITY, |e| e.rms_rel);
            active(m) && m.rms_rel > 0.1 && m.rms_rel > 10.0 * e
        })
        .map(|(f, _)| f.as_str())
        .collect();
    (!off.is_empty()).then(|| {
        format!(
            "  note: frozen is the paper's observer without the Φ̇x correction; where Φ moves \
             ({}) its error is the expected finding, not a failure (`lda glossary frozen`)",
            off.join(", ")
        )
    })
}

/// The plant's peaks: the servo's current and voltage, else every input's.
fn peaks(o: &Outcome) -> String {
    let plant = &o.metrics.plant;
    match &plant.servo {
        Some(p) => format!(
            "peak current {:.2} A, peak voltage {:.2} V",
            p.peak_current, p.peak_voltage
        ),
        None => {
            let each: Vec<String> = plant
                .peak_inputs
                .iter()
                .map(|(n, v)| format!("{n} {v:.3}"))
                .collect();
            format!("peak |u|: {}", each.join(", "))
        }
    }
}

fn active(m: &FaultMetrics) -> bool {
    m.size > 0.0
}

/// The warning of a run where no fault is active, naming its largest fault-free estimate.
fn no_fault_active(o: &Outcome) -> Option<String> {
    let all = || {
        o.metrics
            .variants
            .iter()
            .flat_map(|(v, fs)| fs.iter().map(move |(f, m)| (v, f, m)))
    };
    if all().next().is_none() || all().any(|(_, _, m)| active(m)) {
        return None;
    }
    let worst = all().max_by(|a, b| a.2.fault_free_max.total_cmp(&b.2.fault_free_max));
    let worst = worst.map_or(String::new(), |(v, f, m)| {
        format!(
            "; fault-free error max {} ({v} {f})",
            six_digits(m.fault_free_max)
        )
    });
    Some(format!(
        "  warning: no fault is active in this run: rms_rel is not defined{worst}"
    ))
}

/// The line of one variant's estimate of fault `f`.
fn fault_line(v: &str, f: &str, m: &FaultMetrics) -> String {
    if !active(m) {
        let crosstalk = if m.crosstalk_abs > 0.0 {
            format!(
                ", {} while another fault is active",
                six_digits(m.crosstalk_abs)
            )
        } else {
            String::new()
        };
        return format!(
            "  {v:6} {f}: not active (rms_rel not defined), |estimate| max {} fault-free{crosstalk}",
            six_digits(m.fault_free_max),
        );
    }
    format!(
        "  {v:6} {f}: rms_rel {}, max_rel {}, crosstalk {}, excluded {}, settle {}",
        percent_fixed(m.rms_rel, 3),
        percent_fixed(m.max_rel, 3),
        percent_fixed(m.crosstalk, 3),
        percent_fixed(m.excluded_fraction, 1),
        seconds(m.settle_s)
    )
}

/// The alarms of one observer: threshold, false alarms, delay, missed windows.
fn detection_line(d: &DetectionMetrics) -> String {
    format!(
        "         alarm |d̂| > {:.3e} from {} s: false alarms {} of {} samples ({} onsets), delay {}, missed {}/{}",
        d.threshold,
        d.arm_s,
        percent_fixed(d.false_alarm_fraction, 3),
        d.fault_free_samples,
        d.false_alarm_onsets,
        seconds(d.detection_delay_s),
        d.missed,
        d.windows
    )
}

/// A time that may never have come: `0.084 s` or `—`.
fn seconds(s: Option<f64>) -> String {
    s.map_or(NONE.into(), |s| format!("{s:.3} s"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use indexmap::IndexMap;

    fn metrics(rms_rel: f64) -> FaultMetrics {
        let m = serde_json::json!({
            "size": 0.02, "rms_error": rms_rel * 0.02, "max_error": rms_rel * 0.04,
            "rms_rel": rms_rel, "max_rel": 2.0 * rms_rel, "excluded_fraction": 0.08,
            "crosstalk": 0.0, "crosstalk_abs": 0.0, "settle_s": 0.1,
            "fault_free_max": 0.0, "fault_free_rel": 0.0, "samples": 1000
        });
        serde_json::from_value(m).unwrap_or_else(|e| panic!("{e}"))
    }

    #[test]
    fn a_frozen_estimate_far_off_where_the_exact_one_is_not_is_explained() {
        let variant = |d1: f64, d2: f64| {
            IndexMap::from([
                ("d1".to_string(), metrics(d1)),
                ("d2".to_string(), metrics(d2)),
            ])
        };
        // Frozen d1 at 10⁵ % beside exact 0.01 %; d2 alike in both.
        let runs = IndexMap::from([
            ("exact".to_string(), variant(1e-4, 1e-5)),
            ("frozen".to_string(), variant(1e3, 1e-5)),
        ]);
        let note = frozen_note(&runs).unwrap_or_else(|| panic!("no note"));
        assert!(
            note.contains("where Φ moves (d1) its error is the expected finding"),
            "{note}"
        );
        // Both variants equally good: nothing to explain.
        let runs = IndexMap::from([
            ("exact".to_string(), variant(1e-4, 1e-5)),
            ("frozen".to_string(), variant(1e-4, 1e-5)),
        ]);
        assert_eq!(frozen_note(&runs), None);
    }
}
