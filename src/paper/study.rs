//! The runs of `lda paper`, in the order the console numbers them: both section-5
//! scenarios by the runtime and by the generated observers, the first at lower sample
//! rates, the industrial sensor set, the Real sensors campaigns, the drift-free runs.

use super::comparison::write_generated;
use super::drift_free::{self, SensorRun};
use super::real_sensors::{self, RealSensors};
use crate::console::run_summary::summary;
use crate::console::Console;
use crate::failure::{checkpoint, Failure};
use crate::runs::{Designed, Observers, Run, RunArgs};
use lda_runtime::observe::observer::Variant;
use lda_runtime::run::scenario::Scenario;
use lda_runtime::run::simulate::Outcome;
use lda_synth::Model;
use std::path::{Path, PathBuf};

/// The sample rates of the sweep (those below the scenario's own).
const SWEEP_RATES: [f64; 4] = [1000.0, 2000.0, 4000.0, 10000.0];

/// The industrial sensor set's scenarios.
const SENSOR_SETS: [&str; 2] = ["servo-encoder-1khz", "servo-encoder"];

/// One section-5 scenario run twice: by the generic runtime and by the generated observers.
pub struct ScenarioRuns {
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

/// Everything `lda paper` ran, for the report.
pub struct Study {
    /// Both section-5 scenarios.
    pub scenarios: Vec<ScenarioRuns>,
    /// The first scenario at lower sample rates: (rate, run).
    pub sweep: Vec<(f64, Outcome)>,
    /// The paper's and the industrial sensor set at 1 and 20 kHz.
    pub sensor_sets: Vec<SensorSetRun>,
    /// The "Real sensors" findings, where the models folder has their files.
    pub real_sensors: Option<RealSensors>,
    /// The drift-free runs, where the models folder has their files.
    pub drift_free: Option<Vec<SensorRun>>,
}

/// What the study runs: the models folder, the servo, the section-5 scenarios each with
/// its own model where it names another.
pub struct Plan<'a> {
    models: &'a Path,
    servo: &'a Designed,
    scenarios: Vec<(Scenario, Option<Designed>)>,
}

impl<'a> Plan<'a> {
    /// Read the section-5 scenarios of `models` (and their models where not the servo's).
    pub fn load(models: &'a Path, servo: &'a Designed) -> Result<Plan<'a>, Failure> {
        let servo_path = models.join("servo.json");
        let mut scenarios = Vec::new();
        for name in ["paper-constant", "paper-variable"] {
            let s = Scenario::from_file(&scenario_path(models, name)).map_err(Failure::input)?;
            let other = if same_file(&s.model, &servo_path) {
                None
            } else {
                Some(Designed::load(&s.model)?)
            };
            scenarios.push((s, other));
        }
        Ok(Plan {
            models,
            servo,
            scenarios,
        })
    }

    /// The runs the study makes: the scenarios twice, the sweep, the sensor sets, the Real
    /// sensors campaigns (one step), the drift-free runs.
    pub fn runs(&self) -> usize {
        let sweep = SWEEP_RATES
            .iter()
            .filter(|r| **r < self.scenarios[0].0.sample_rate)
            .count();
        let sets = SENSOR_SETS
            .iter()
            .filter(|n| scenario_path(self.models, n).exists())
            .count();
        2 * self.scenarios.len()
            + sweep
            + sets
            + usize::from(self.has_campaigns())
            + drift_free::planned(self.models)
    }

    /// Whether the models folder has the Real sensors section's campaigns.
    fn has_campaigns(&self) -> bool {
        self.models.join("campaigns").is_dir()
    }

    /// A scenario's own model where it has one, else the servo.
    fn model_of<'b>(&'b self, other: &'b Option<Designed>) -> &'b Designed {
        other.as_ref().unwrap_or(self.servo)
    }
}

/// Run the plan, the runtime runs into `dir` (every `trace_every`-th recorded sample to
/// their trace.csv), the progress and the run summaries on `console`.
pub fn run(
    plan: &Plan,
    dir: &Path,
    args: &RunArgs,
    trace_every: u32,
    console: &Console,
) -> Result<Study, Failure> {
    let mut scenarios = Vec::new();
    for (s, other) in &plan.scenarios {
        let m = plan.model_of(other);
        scenarios.push(twice(s, m, dir, args, trace_every, console)?);
    }
    let (first, other) = &plan.scenarios[0];
    let first_model = plan.model_of(other);
    let sweep = sample_rate_sweep(first, first_model, args, console)?;
    let sensor_sets = sensor_sets(
        plan.models,
        first_model,
        &scenarios[0],
        &sweep,
        args,
        console,
    )?;
    let real_sensors = if plan.has_campaigns() {
        let step = console.start_run("Real sensors section (Monte Carlo campaigns)");
        let real = real_sensors::findings(plan.models, console);
        step.finish(real.is_ok());
        real?
    } else {
        real_sensors::findings(plan.models, console)?
    };
    let drift_free = drift_free::run(plan.models, first_model, args, console)?;
    Ok(Study {
        scenarios,
        sweep,
        sensor_sets,
        real_sensors,
        drift_free,
    })
}

/// `s` by the runtime observers into `dir/<name>`, then by the generated ones into
/// `dir/<name>-generated`.
fn twice(
    s: &Scenario,
    m: &Designed,
    dir: &Path,
    args: &RunArgs,
    trace_every: u32,
    console: &Console,
) -> Result<ScenarioRuns, Failure> {
    let run = Run::new(s, m, Observers::Runtime, args);
    let runtime = run.run_into(&dir.join(&s.name), trace_every, console)?;
    console.say(&summary(&run.label, &runtime));
    let run = Run::new(s, m, Observers::Generated, args);
    let generated = run.run(None, console)?;
    checkpoint()?;
    let folder = dir.join(format!("{}-generated", s.name));
    write_generated(&folder, &run.label, s, &runtime, &generated)?;
    console.say(&summary(&run.label, &generated));
    Ok(ScenarioRuns {
        scenario: s.clone(),
        runtime,
        generated,
    })
}

/// The exact observers of a scenario at lower sample rates (plant step unchanged).
fn sample_rate_sweep(
    base: &Scenario,
    m: &Designed,
    args: &RunArgs,
    console: &Console,
) -> Result<Vec<(f64, Outcome)>, Failure> {
    let mut out = Vec::new();
    for rate in SWEEP_RATES {
        if rate >= base.sample_rate {
            continue;
        }
        let mut s = base.clone();
        s.sample_rate = rate;
        s.plant_step = base.plant_step.max(1.0 / rate).min(1e-4);
        s.variants = vec![Variant::Exact];
        let label = format!(
            "{}, sample rate {} (exact observers)",
            base.name,
            rate_text(rate)
        );
        let o = Run::new(&s, m, Observers::Runtime, args)
            .labelled(label)
            .run(None, console)?;
        out.push((rate, o));
    }
    Ok(out)
}

/// The paper's sensor set (from the runs already made) and the industrial one
/// (`servo-encoder`, run here) at 1 and 20 kHz, exact observers, ideal sensors.
fn sensor_sets(
    models: &Path,
    paper: &Designed,
    runs: &ScenarioRuns,
    sweep: &[(f64, Outcome)],
    args: &RunArgs,
    console: &Console,
) -> Result<Vec<SensorSetRun>, Failure> {
    let mut rows = Vec::new();
    if let Some((_, o)) = sweep.iter().find(|(r, _)| *r == 1000.0) {
        rows.push(set_run(&paper.model, o));
    }
    rows.push(set_run(&paper.model, &runs.runtime));
    for name in SENSOR_SETS {
        let path = scenario_path(models, name);
        if !path.exists() {
            // A models folder of the paper's files only: the paper's set alone.
            console.say(&format!(
                "{}: not found; the report compares no other sensor set",
                path.display()
            ));
            continue;
        }
        let mut s = Scenario::from_file(&path).map_err(Failure::input)?;
        s.variants = vec![Variant::Exact];
        let m = Designed::load(&s.model)?;
        let run = Run::new(&s, &m, Observers::Runtime, args).labelled(format!(
            "{} (industrial sensor set, exact observers)",
            s.name
        ));
        let o = run.run(None, console)?;
        console.say(&summary(&run.label, &o));
        rows.push(set_run(&m.model, &o));
    }
    Ok(rows)
}

/// The row of a sensor set: `model`'s file name and outputs, and the run.
fn set_run(model: &Model, o: &Outcome) -> SensorSetRun {
    SensorSetRun {
        model: Path::new(&model.file)
            .file_name()
            .map_or(model.file.clone(), |f| f.to_string_lossy().into_owned()),
        outputs: model.outputs.clone(),
        outcome: o.clone(),
    }
}

/// The file of the scenario `name` in the models folder.
fn scenario_path(models: &Path, name: &str) -> PathBuf {
    models.join("scenarios").join(format!("{name}.json"))
}

/// Whether `a` and `b` name the same file.
fn same_file(a: &Path, b: &Path) -> bool {
    match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
        (Ok(a), Ok(b)) => a == b,
        _ => a == b,
    }
}

/// A sample rate as `2 kHz` or `500 Hz`.
fn rate_text(hz: f64) -> String {
    if hz >= 1000.0 {
        format!("{} kHz", hz / 1000.0)
    } else {
        format!("{hz} Hz")
    }
}
