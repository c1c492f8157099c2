//! `lda simulate`: one scenario (plant, sensors, controller, observers) into an output
//! folder that is replaced whole when every file is written, and left as it was otherwise.

use crate::console::run_summary::summary;
use crate::console::Console;
use crate::failure::{checkpoint, Failure};
use crate::runs::{trace_note, Designed, Observers, Run, RunArgs};
use lda_runtime::out::staging::Staging;
use lda_runtime::predict::prediction::resolve_thresholds;
use lda_runtime::run::scenario::Scenario;
use std::path::Path;
use std::process::ExitCode;

/// Run `scenario` and write its files into `out`, every `trace_every`-th recorded sample to
/// trace.csv.
pub fn run(
    scenario: &Path,
    out: &Path,
    observers: Observers,
    args: &RunArgs,
    trace_every: u32,
) -> Result<ExitCode, Failure> {
    let mut s = Scenario::from_file(scenario).map_err(Failure::input)?;
    let m = Designed::load(&s.model)?;
    for note in resolve_thresholds(&mut s, &m.model, &m.design)? {
        println!("detection {note}");
    }
    let mut inputs = s.files();
    inputs.push(("scenario", scenario));
    let staging = Staging::begin(out, args.force, &inputs)?;
    let run = Run::new(&s, &m, observers, args);
    let outcome = run.run_into(staging.path(), trace_every, &Console::single())?;
    checkpoint()?;
    staging.commit(&format!("lda simulate {}", scenario.display()))?;
    println!("{}", summary(&run.label, &outcome));
    println!("wrote {}{}", out.display(), trace_note(trace_every));
    Ok(ExitCode::SUCCESS)
}
