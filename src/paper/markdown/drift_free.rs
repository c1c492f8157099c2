//! The "Drift-free identification" section: the exact observers with the divide law
//! against the drift-free law (`lda_kernel::drift`) with ideal sensors (the section-5
//! runs), a biased motor-speed sensor and a noisy one.

use crate::paper::drift_free::SensorRun;
use crate::paper::study::ScenarioRuns;
use lda_runtime::observe::observer::Variant;
use lda_runtime::out::format::{percent, two_digits, NONE};
use lda_runtime::run::simulate::Outcome;
use std::fmt::Write as _;

/// The section from the section-5 runs (`ideal`) and the runs of the sensor scenarios.
pub(super) fn section(out: &mut String, ideal: &[ScenarioRuns], sensors: &[SensorRun]) {
    let _ = writeln!(out, "## Drift-free identification\n");
    let _ = writeln!(
        out,
        "O1 and O2 integrate the measured motor speed open loop (rows 3 and 2), so a constant \
         bias of that sensor becomes a ramp of their additive estimates d̂. The drift-free law \
         regresses d̂ on the lag-matched regressor ψ_f and on the observer's own response s to a \
         unit bias of that sensor, d̂ = θ·ψ_f + c·s, by least squares that lets θ move (on \
         τ = T_v/100) and never forgets c; the size is (d̂ − ĉ·s)/ψ_f. A reversal of the speed \
         flips ψ and not s, so c is found; between reversals a ramp of s is no constant θ \
         either. d3 has no open-loop row: there the law is the divide law.\n"
    );
    let _ = writeln!(out, "| run | fault | divide (exact) | drift-free |");
    let _ = writeln!(out, "|---|---|---|---|");
    let ideal_rows = ideal.iter().map(|r| {
        let name = format!("`{}` (ideal sensors)", r.scenario.name);
        (name, &r.runtime, true)
    });
    let sensor_rows = sensors
        .iter()
        .map(|r| (format!("`{}` ({})", r.name, r.what), &r.outcome, false));
    let mut cost = 0.0f64;
    for (name, o, is_ideal) in ideal_rows.chain(sensor_rows) {
        cost = cost.max(rows(out, &name, o, is_ideal));
    }
    let _ = writeln!(
        out,
        "\nRMS relative error of the size over each fault's window. With ideal sensors the law \
         costs at most {} percentage points against the divide law (the size's own steps \
         move ĉ a little until the next reversal). Under white noise it does not help: the open-loop rows integrate \
         the noise into a random walk, which is no constant nuisance, and both laws stay far \
         off. Offsets (a bias through closed-loop rows, an initial error of an open-loop row) \
         look like a constant fault between reversals; the model file may add them \
         (`\"nuisances\": \"all\"`, see `models/README.md`), at the price that each step of the \
         fault leaks into them until the next reversal.\n",
        two_digits(100.0 * cost)
    );
}

/// The rows of one run, a fault each; returns what the drift-free law costs in it against
/// the divide law (counted for ideal sensors only, else 0).
fn rows(out: &mut String, name: &str, o: &Outcome, ideal: bool) -> f64 {
    let (Some(exact), Some(drift_free)) = (
        o.metrics.variants.get(Variant::Exact.name()),
        o.metrics.variants.get(Variant::DriftFree.name()),
    ) else {
        return 0.0;
    };
    let mut cost = 0.0f64;
    for (f, m) in exact {
        let d = drift_free.get(f);
        if let (Some(d), true) = (d, ideal) {
            cost = cost.max(d.rms_rel - m.rms_rel);
        }
        let d = d.map_or(NONE.into(), |m| percent(m.rms_rel));
        let _ = writeln!(out, "| {name} | {f} | {} | {d} |", percent(m.rms_rel));
    }
    cost
}
