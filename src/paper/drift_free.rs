//! The runs of the "Drift-free identification" section of `lda paper`: the servo with a
//! biased motor-speed sensor and with a noisy one, every variant (the section-5 runs give
//! the ideal sensors). The section's text is written by [`crate::paper::markdown`].

use crate::console::Console;
use crate::failure::Failure;
use crate::runs::{Designed, Observers, Run, RunArgs};
use lda_runtime::run::scenario::Scenario;
use lda_runtime::run::simulate::Outcome;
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

/// One run of the section: its scenario, what its sensors do, its outcome.
pub struct SensorRun {
    /// The scenario's name.
    pub name: String,
    /// What its sensors do.
    pub what: String,
    /// The run.
    pub outcome: Outcome,
}

/// The runs the section makes where the models folder has them: its scenarios up to the
/// first missing one (more may start: the overall count grows as they do).
pub fn planned(models: &Path) -> usize {
    SCENARIOS
        .iter()
        .take_while(|(n, _)| path(models, n).exists())
        .count()
}

/// Run the section's scenarios on `servo` (no trace), or `None` (with a note on
/// `console`) where a file is missing.
pub fn run(
    models: &Path,
    servo: &Designed,
    args: &RunArgs,
    console: &Console,
) -> Result<Option<Vec<SensorRun>>, Failure> {
    let mut runs = Vec::new();
    for (name, what) in SCENARIOS {
        let path = path(models, name);
        if !path.exists() {
            console.say(&format!(
                "{}: not found; the report has no Drift-free section",
                path.display()
            ));
            return Ok(None);
        }
        let s = Scenario::from_file(&path).map_err(Failure::input)?;
        let outcome = Run::new(&s, servo, Observers::Runtime, args).run(None, console)?;
        runs.push(SensorRun {
            name: name.to_string(),
            what: what.to_string(),
            outcome,
        });
    }
    Ok(Some(runs))
}

fn path(models: &Path, name: &str) -> std::path::PathBuf {
    models.join("scenarios").join(format!("{name}.json"))
}
