//! A scenario run from the command line, as `lda simulate`, `lda paper` and `lda replay`
//! make them: the options every run takes ([`RunArgs`]), which observers it steps
//! ([`Observers`]: the generic runtime or the ones compiled in, [`generated`]), a model
//! designed once ([`Designed`]), and one run with its progress on the [`Console`], into a
//! folder or not.

pub mod generated;

use crate::console::run_summary::summary;
use crate::console::Console;
use crate::failure::{checkpoint, stop_requested, Failure};
use lda_runtime::out::output::{self, CsvRecorder};
use lda_runtime::run::cost::Limits;
use lda_runtime::run::scenario::Scenario;
use lda_runtime::run::simulate::{run_recorded, runtime_banks, Outcome, RunOptions};
use lda_synth::{Analysis, Design, Model};
use std::path::Path;

/// Options of every run: limits checked before it starts, recording, the output folder.
#[derive(clap::Args, Debug, Clone)]
pub struct RunArgs {
    /// Replace the output folder even if it holds files lda did not write (they are deleted).
    #[arg(long)]
    pub force: bool,
    /// Refuse a run of more samples (duration × sample_rate) than this.
    #[arg(long, value_name = "N", default_value_t = Limits::default().max_samples)]
    pub max_samples: f64,
    /// Refuse a run of more RK4 steps (plant and observers together) than this.
    #[arg(long, value_name = "N", default_value_t = Limits::default().max_steps)]
    pub max_steps: f64,
    /// Refuse a run whose recorded trace would take more memory than this many MiB (the
    /// states, outputs and inputs stream to trace.csv and are not held).
    #[arg(long, value_name = "MIB", default_value_t = Limits::default().max_memory / MIB)]
    pub max_memory: f64,
    /// Record every N-th sample only (trace.csv, metrics, figures); observers still run at
    /// every sample. (--trace-every thins trace.csv alone, the metrics unchanged.)
    #[arg(long, value_name = "N", default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..))]
    pub decimate: u32,
}

const MIB: f64 = 1024.0 * 1024.0;

impl RunArgs {
    fn limits(&self) -> Limits {
        Limits {
            max_samples: self.max_samples,
            max_steps: self.max_steps,
            max_memory: self.max_memory * MIB,
        }
    }
}

/// Which observers a run steps.
#[derive(Copy, Clone, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Observers {
    /// The generic runtime, which reads any model.
    Runtime,
    /// The servo model's observers compiled into this binary by `lda-macros`.
    Generated,
}

impl Observers {
    /// The name the command line and the console give it.
    pub fn name(self) -> &'static str {
        match self {
            Observers::Runtime => "runtime",
            Observers::Generated => "generated",
        }
    }
}

/// The label of a run of `s` with `observers` on the console and in its summary, e.g.
/// `paper-constant (runtime observers)`.
pub fn label(s: &Scenario, observers: Observers) -> String {
    format!("{} ({} observers)", s.name, observers.name())
}

/// A model with its observers designed at its operating point.
pub struct Designed {
    /// The model.
    pub model: Model,
    /// Its observers.
    pub design: Design,
}

impl Designed {
    /// Read `path` and design its observers.
    pub fn load(path: &Path) -> Result<Designed, Failure> {
        let model = Model::from_file(path).map_err(Failure::input)?;
        let design = Analysis::of(&model)
            .and_then(|a| Design::new(&a))
            .map_err(Failure::input)?;
        Ok(Designed { model, design })
    }
}

/// One run: what it runs, with which observers, under which label and options.
pub struct Run<'a> {
    /// The scenario.
    pub scenario: &'a Scenario,
    /// Its model, designed.
    pub model: &'a Designed,
    /// The observers it steps.
    pub observers: Observers,
    /// Its label on the console and in its summary ([`label`] unless said otherwise).
    pub label: String,
    /// Limits and recording.
    pub args: &'a RunArgs,
}

impl<'a> Run<'a> {
    /// The run of `scenario` on `model` with `observers`, labelled as [`label`] says.
    pub fn new(
        scenario: &'a Scenario,
        model: &'a Designed,
        observers: Observers,
        args: &'a RunArgs,
    ) -> Run<'a> {
        Run {
            scenario,
            model,
            observers,
            label: label(scenario, observers),
            args,
        }
    }

    /// The same run under the console label `label`.
    pub fn labelled(self, label: String) -> Run<'a> {
        Run { label, ..self }
    }

    /// Run it, every recorded sample to `recorder`, its progress on `console`.
    pub fn run(
        &self,
        recorder: Option<&mut CsvRecorder>,
        console: &Console,
    ) -> Result<Outcome, Failure> {
        let (s, m) = (self.scenario, self.model);
        let mut banks = match self.observers {
            Observers::Runtime => runtime_banks(s, &m.design)?,
            Observers::Generated => generated::banks(s, &m.design)?,
        };
        let mut shown = console.start_run(&self.label);
        let mut progress = |f: f64| {
            shown.tick(f);
            !stop_requested()
        };
        let options = RunOptions {
            limits: self.args.limits(),
            decimate: self.args.decimate as usize,
            recorder: recorder.map(|r| r as &mut dyn lda_runtime::run::trace::Recorder),
            progress: &mut progress,
        };
        let outcome = run_recorded(s, &m.model, &mut banks, options);
        shown.finish(outcome.is_ok());
        Ok(outcome?)
    }

    /// Run it into `dir`: trace.csv (every `trace_every`-th recorded sample) as it runs,
    /// then metrics, figures and summary.txt.
    pub fn run_into(
        &self,
        dir: &Path,
        trace_every: u32,
        console: &Console,
    ) -> Result<Outcome, Failure> {
        create_dir(dir)?;
        let mut csv = CsvRecorder::create(&dir.join("trace.csv"))
            .map_err(Failure::io)?
            .every(u64::from(trace_every));
        let outcome = self.run(Some(&mut csv), console)?;
        checkpoint()?;
        output::write(&outcome, dir, &self.model.model).map_err(Failure::io)?;
        write_file(
            &dir.join("summary.txt"),
            &(summary(&self.label, &outcome) + "\n"),
        )?;
        Ok(outcome)
    }
}

/// What the `wrote` line says of a thinned trace.csv.
pub fn trace_note(trace_every: u32) -> String {
    if trace_every > 1 {
        format!(
            " (trace.csv: 1 recorded sample in {trace_every}, --trace-every; metrics and figures: every one)"
        )
    } else {
        String::new()
    }
}

/// Create the folder `dir` (and those above it).
pub fn create_dir(dir: &Path) -> Result<(), Failure> {
    std::fs::create_dir_all(dir).map_err(|e| Failure::Io(format!("{}: {e}", dir.display())))
}

/// Write `text` to the file `path`.
pub fn write_file(path: &Path, text: &str) -> Result<(), Failure> {
    std::fs::write(path, text).map_err(|e| Failure::Io(format!("{}: {e}", path.display())))
}

/// Pretty JSON with a final newline, for a file.
pub fn pretty_json<T: serde::Serialize>(v: &T) -> Result<String, Failure> {
    serde_json::to_string_pretty(v)
        .map(|t| t + "\n")
        .map_err(|e| Failure::Io(format!("cannot write JSON: {e}")))
}
