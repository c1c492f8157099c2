//! `report.md` of `lda paper`, written in Markdown from what the study ran ([`Study`]): the
//! terms it uses ([`terms`]), the observers ([`observers`]: closed forms, errata, gains),
//! the accuracy of every run ([`accuracy`], with the lag a varying fault is seen with,
//! [`lags`]), the Drift-free and Real sensors sections, the figures ([`figures`]) and the
//! run time. Every number is written by [`lda_runtime::out::format`]: results to
//! [`PRECISION`], design values as `lda gains` writes them.

mod accuracy;
mod drift_free;
mod figures;
mod lags;
mod names;
mod observers;
mod real_sensors;
mod terms;
mod tidy;

use crate::failure::Failure;
use crate::paper::study::Study;
use lda_synth::diagnose::check::{self, Reference};
use lda_synth::{Design, Model};
use std::fmt::Write;
use std::path::Path;
use std::time::Instant;

/// The precision rule, stated where the report opens.
const PRECISION: &str = "Percentages carry two significant digits (0.0012 %, 0.35 %, 1.3 %, \
     32 %), whole numbers from 100 % on (264 %) and a power of ten from 10⁴ % on (2.6·10⁵ %); \
     absolute errors two significant digits in the fault's unit; `∞` is an estimate that \
     diverged or was not finite. More digits would claim more than a sampled run resolves \
     (see how the errors move with the sample rate below).";

/// The whole report of the servo `model` designed as `d`, checked against the printed
/// observers of `reference`; `dir` is the folder `report.md` is written into: every
/// `*.png` of its run folders is linked, each beside the scenario it belongs to.
pub fn report(
    model: &Model,
    d: &Design,
    reference: &Path,
    study: &Study,
    started: Instant,
    dir: &Path,
) -> Result<String, Failure> {
    let runs = &study.scenarios;
    let reference = Reference::from_file(reference, model).map_err(Failure::input)?;
    let checked = check::run(model, &reference).map_err(Failure::input)?;
    let folders = figures::figure_folders(dir);
    let mut out = String::new();
    let _ = writeln!(
        out,
        "# Section 5 of Filaretov, Zuev, Zhirabok, Protsenko (2017), reproduced\n"
    );
    let _ = writeln!(
        out,
        "Produced by `cargo run --release -- paper` from `{}` and `models/scenarios/`. \
         Figures: one folder per scenario (SVG and PNG).\n\n{PRECISION}\n",
        model.file
    );
    terms::variants(&mut out, d, runs);
    terms::glossary(&mut out, d);
    observers::observers(&mut out, model, d);
    observers::errata(&mut out, &checked);
    observers::gains(&mut out, d);
    for r in runs {
        let figures = folders.iter().find(|(n, _)| *n == r.scenario.name);
        accuracy::accuracy(&mut out, d, &r.scenario, &r.runtime, figures);
    }
    accuracy::generated(&mut out, runs);
    if let Some(r) = runs.first() {
        accuracy::rates(&mut out, &r.scenario, &r.runtime, &study.sweep);
    }
    accuracy::sensor_sets(&mut out, &study.sensor_sets);
    if let Some(sensor_runs) = &study.drift_free {
        drift_free::section(&mut out, runs, sensor_runs);
    }
    if let Some(real) = &study.real_sensors {
        real_sensors::section(&mut out, real);
    }
    figures::other_figures(&mut out, d, &folders, runs);
    run_time(&mut out, study, started);
    Ok(out)
}

/// How long the section-5 runs and the whole `lda paper` took.
fn run_time(out: &mut String, study: &Study, started: Instant) {
    let _ = writeln!(out, "## Run time\n");
    for r in &study.scenarios {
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
}
