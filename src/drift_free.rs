//! The "Drift-free identification" section of `lda paper`: the exact observers with the
//! divide law against the drift-free law (`lda_kernel::drift`) on the servo with ideal
//! sensors (the section-5 runs themselves), a biased motor-speed sensor and a noisy one.

use crate::failure::Failure;
use crate::run::{run_one, Designed, Observers, RunArgs};
use lda_runtime::observe::observer::Variant;
use lda_runtime::run::scenario::Scenario;
use lda_runtime::run::simulate::Outcome;
use std::fmt::Write as _;
use std::path::Path;

/// The scenarios of the section beyond the section-5 runs: (file, what the sensors do).
const SCENARIOS: [(&str, &str); 2] = [
    (
        "paper-constant-speed-bias",
        "motor speed biased by +0.01 rad/s",
    ),
    (
        "paper-constant-speed-noise",
        "white noise of 0.05 rad/s on the motor speed",
    ),
];

/// The section from the section-5 `runs` (ideal sensors) and the sensor scenarios of
/// `models/scenarios/` (run here, no trace), or `None` where their files are missing.
pub fn section(
    models: &Path,
    ideal: &[(&Scenario, &Outcome)],
    servo: &Designed,
    args: &RunArgs,
) -> Result<Option<String>, Failure> {
    let mut rows: Vec<(String, Outcome)> = Vec::new();
    for (name, what) in SCENARIOS {
        let path = models.join("scenarios").join(format!("{name}.json"));
        if !path.exists() {
            println!(
                "{}: not found; the report has no Drift-free section",
                path.display()
            );
            return Ok(None);
        }
        let s = Scenario::from_file(&path).map_err(|e| e.to_string())?;
        let o = run_one(&s, servo, Observers::Runtime, None, args)?;
        rows.push((format!("`{name}` ({what})"), o));
    }
    let mut out = String::new();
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
    let ideal_rows = ideal
        .iter()
        .map(|(s, o)| (format!("`{}` (ideal sensors)", s.name), *o));
    let all: Vec<(String, &Outcome)> = ideal_rows
        .chain(rows.iter().map(|(n, o)| (n.clone(), o)))
        .collect();
    let mut cost = 0.0f64;
    for (r, (name, o)) in all.iter().enumerate() {
        let (Some(ex), Some(df)) = (
            o.metrics.variants.get(Variant::Exact.name()),
            o.metrics.variants.get(Variant::DriftFree.name()),
        ) else {
            continue;
        };
        for (f, m) in ex {
            let d = df.get(f);
            if let (Some(d), true) = (d, r < ideal.len()) {
                cost = cost.max(d.rms_rel - m.rms_rel);
            }
            let d = d.map_or("—".into(), |m| pct(m.rms_rel));
            let _ = writeln!(out, "| {name} | {f} | {} | {d} |", pct(m.rms_rel));
        }
    }
    let _ = writeln!(
        out,
        "\nRMS relative error of the size over each fault's window. With ideal sensors the law \
         costs at most {:.2} percentage points against the divide law (the size's own steps \
         move ĉ a little until the next reversal). Under white noise it does not help: the open-loop rows integrate \
         the noise into a random walk, which is no constant nuisance, and both laws stay far \
         off. Offsets (a bias through closed-loop rows, an initial error of an open-loop row) \
         look like a constant fault between reversals; the model file may add them \
         (`\"nuisances\": \"all\"`, see `models/README.md`), at the price that each step of the \
         fault leaks into them until the next reversal.\n",
        100.0 * cost
    );
    Ok(Some(out))
}

fn pct(x: f64) -> String {
    if x.is_finite() {
        format!("{:.3} %", 100.0 * x)
    } else {
        "—".into()
    }
}
