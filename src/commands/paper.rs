//! `lda paper`: everything of section 5 into one folder, replaced whole when the report is
//! written: the study's runs ([`crate::paper::study`]) and `report.md`.

use crate::console::Console;
use crate::failure::{checkpoint, Failure};
use crate::paper::markdown::report;
use crate::paper::study::{self, Plan};
use crate::runs::{trace_note, write_file, Designed, RunArgs};
use lda_runtime::out::staging::Staging;
use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

/// The default `--trace-every` of `lda paper`: trace.csv gets every 10th sample (2 kHz of
/// the 20 kHz runs, ≈ 48 MB per scenario instead of ≈ 480 MB); metrics and figures come
/// from every sample whatever it is.
pub const TRACE_EVERY: u32 = 10;

/// `lda paper`: the study of the `models` folder into `out`, every `trace_every`-th
/// recorded sample of the runtime runs to their trace.csv.
pub fn run(
    models: &Path,
    out: &Path,
    args: &RunArgs,
    trace_every: u32,
) -> Result<ExitCode, Failure> {
    let started = Instant::now();
    let servo = Designed::load(&models.join("servo.json")).map_err(|e| match e {
        Failure::Input(m) => Failure::Input(format!(
            "{m} (run from the repository root, or give --models DIR)"
        )),
        other => other,
    })?;
    let staging = Staging::begin(out, args.force, &[("models folder", models)])?;
    let dir = staging.path();
    let plan = Plan::load(models, &servo)?;
    let console = Console::session("lda paper", plan.runs());
    let study = study::run(&plan, dir, args, trace_every, &console)?;
    let reference = models.join("servo.paper.json");
    let text = report(
        &servo.model,
        &servo.design,
        &reference,
        &study,
        started,
        dir,
    )?;
    write_file(&dir.join("report.md"), &text)?;
    checkpoint()?;
    staging.commit("lda paper")?;
    let ran = console.runs_started();
    drop(console);
    println!(
        "lda paper: {ran} runs in {:.1} s",
        started.elapsed().as_secs_f64()
    );
    println!(
        "wrote {}{}",
        out.join("report.md").display(),
        trace_note(trace_every)
    );
    Ok(ExitCode::SUCCESS)
}
