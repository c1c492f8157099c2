//! `lda simulate` and `lda paper`: runs of scenarios, with a progress bar on long runs,
//! into output folders that are replaced whole when everything is written
//! ([`lda_runtime::staging`]) and left as they were otherwise.

use crate::failure::{checkpoint, stop_requested, Failure};
use crate::report;
use indicatif::{ProgressBar, ProgressStyle};
use lda_runtime::budget::Limits;
use lda_runtime::observer::Variant;
use lda_runtime::output::{self, CsvRecorder};
use lda_runtime::scenario::Scenario;
use lda_runtime::simulate::{run_recorded, runtime_banks, Outcome, RunOptions};
use lda_runtime::staging::Staging;
use lda_synth::{Analysis, Design, Model};
use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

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
    /// every sample.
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

/// A model with its observers designed at its operating point.
pub struct Designed {
    /// The model.
    pub model: Model,
    /// Its observers.
    pub design: Design,
}

impl Designed {
    /// Read `path` and design its observers.
    pub fn load(path: &Path) -> Result<Designed, String> {
        let model = Model::from_file(path).map_err(|e| e.to_string())?;
        let design = Analysis::of(&model)
            .and_then(|a| Design::new(&a))
            .map_err(|e| e.to_string())?;
        Ok(Designed { model, design })
    }
}

/// Run `scenario` and write its files into `out`.
pub fn simulate(
    scenario: &Path,
    out: &Path,
    observers: Observers,
    args: &RunArgs,
) -> Result<ExitCode, Failure> {
    let mut s = Scenario::from_file(scenario).map_err(|e| e.to_string())?;
    let m = Designed::load(&s.model)?;
    for note in lda_runtime::prediction::resolve_thresholds(&mut s, &m.model, &m.design)
        .map_err(|e| e.to_string())?
    {
        println!("detection {note}");
    }
    let staging = Staging::begin(out, args.force).map_err(staging_failure)?;
    let outcome = run_into(&s, &m, observers, staging.path(), args)?;
    checkpoint()?;
    staging
        .commit(&format!("lda simulate {}", scenario.display()))
        .map_err(staging_failure)?;
    println!("{}", summary(&outcome));
    println!("wrote {}", out.display());
    Ok(ExitCode::SUCCESS)
}

pub fn staging_failure(e: lda_runtime::staging::StagingError) -> Failure {
    match e {
        lda_runtime::staging::StagingError::Io { .. } => Failure::Io(e.to_string()),
        _ => Failure::Input(e.to_string()),
    }
}

/// Run `s` with `observers` into `dir`: trace.csv as it runs, then metrics and figures.
fn run_into(
    s: &Scenario,
    m: &Designed,
    observers: Observers,
    dir: &Path,
    args: &RunArgs,
) -> Result<Outcome, Failure> {
    std::fs::create_dir_all(dir).map_err(|e| Failure::Io(format!("{}: {e}", dir.display())))?;
    let mut csv =
        CsvRecorder::create(&dir.join("trace.csv")).map_err(|e| Failure::Io(e.to_string()))?;
    let outcome = run_one(s, m, observers, Some(&mut csv), args)?;
    checkpoint()?;
    output::write(&outcome, dir, &m.model).map_err(|e| Failure::Io(e.to_string()))?;
    let path = dir.join("summary.txt");
    std::fs::write(&path, summary(&outcome) + "\n")
        .map_err(|e| Failure::Io(format!("{}: {e}", path.display())))?;
    Ok(outcome)
}

/// Run `s` on its designed model with `observers`, every sample to `recorder`.
pub fn run_one(
    s: &Scenario,
    m: &Designed,
    observers: Observers,
    recorder: Option<&mut CsvRecorder>,
    args: &RunArgs,
) -> Result<Outcome, Failure> {
    let mut banks = match observers {
        Observers::Runtime => runtime_banks(s, &m.design).map_err(|e| e.to_string())?,
        Observers::Generated => crate::generated::banks(s, &m.design)?,
    };
    let started = Instant::now();
    let mut bar: Option<ProgressBar> = None;
    let show = progress_shown();
    let label = format!(
        "{} ({:?} observers, {} Hz)",
        s.name, observers, s.sample_rate
    )
    .replace("Runtime", "runtime")
    .replace("Generated", "generated");
    let mut progress = |f: f64| {
        if show && bar.is_none() && started.elapsed().as_secs_f64() > 0.5 {
            bar = Some(progress_bar(&label));
        }
        if let Some(b) = &bar {
            b.set_position((f * 1000.0) as u64);
        }
        !stop_requested()
    };
    let options = RunOptions {
        limits: args.limits(),
        decimate: args.decimate as usize,
        recorder: recorder.map(|r| r as &mut dyn lda_runtime::trace::Recorder),
        progress: &mut progress,
    };
    let outcome = run_recorded(s, &m.model, &mut banks, options);
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    Ok(outcome?)
}

/// Whether progress bars are drawn: on a terminal, not in CI (`CI` set) or with `TERM=dumb`.
pub fn progress_shown() -> bool {
    use std::io::IsTerminal;
    std::io::stderr().is_terminal()
        && std::env::var_os("CI").is_none()
        && std::env::var_os("TERM").is_none_or(|t| t != "dumb")
}

/// A bar of the fraction done, with the run's label and the time left.
pub fn progress_bar(label: &str) -> ProgressBar {
    let b = ProgressBar::new(1000);
    if let Ok(style) =
        ProgressStyle::with_template("{msg} [{bar:40}] {percent}% ({elapsed}, {eta} left)")
    {
        b.set_style(style);
    }
    b.set_message(label.to_string());
    b
}

/// One line per variant and fault: rms_rel, max_rel, crosstalk; with detection, a second
/// line of its alarms.
pub fn summary(o: &Outcome) -> String {
    let m = &o.metrics;
    let peaks = match &m.plant.servo {
        Some(p) => format!(
            "peak current {:.2} A, peak voltage {:.2} V",
            p.peak_current, p.peak_voltage
        ),
        None => {
            let each: Vec<String> = m
                .plant
                .peak_inputs
                .iter()
                .map(|(n, v)| format!("{n} {v:.3}"))
                .collect();
            format!("peak |u|: {}", each.join(", "))
        }
    };
    let mut lines = vec![format!(
        "scenario {}: run time {:.2} s (observers {:.2} s), {peaks}",
        m.scenario, m.run_time_s, m.observer_time_s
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
    for (v, faults) in &o.metrics.variants {
        for (f, m) in faults {
            lines.push(format!(
                "  {v:6} {f}: rms_rel {:.3}%, max_rel {:.3}%, crosstalk {:.3}%, excluded {:.1}%, settle {}",
                100.0 * m.rms_rel,
                100.0 * m.max_rel,
                100.0 * m.crosstalk,
                100.0 * m.excluded_fraction,
                m.settle_s.map_or("—".into(), |s| format!("{s:.3} s"))
            ));
            if let Some(d) = &m.detection {
                lines.push(detection_line(d));
            }
        }
    }
    lines.join("\n")
}

/// The alarms of one observer: threshold, false alarms, delay, missed windows.
fn detection_line(d: &lda_runtime::metrics::DetectionMetrics) -> String {
    format!(
        "         alarm |d̂| > {:.3e} from {} s: false alarms {:.3}% of {} samples ({} onsets), delay {}, missed {}/{}",
        d.threshold,
        d.arm_s,
        100.0 * d.false_alarm_fraction,
        d.fault_free_samples,
        d.false_alarm_onsets,
        d.detection_delay_s.map_or("—".into(), |s| format!("{s:.3} s")),
        d.missed,
        d.windows
    )
}

/// Whether `a` and `b` name the same file.
fn same_file(a: &Path, b: &Path) -> bool {
    match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
        (Ok(a), Ok(b)) => a == b,
        _ => a == b,
    }
}

/// `lda paper`: everything of section 5 into `out`.
pub fn paper(models: &Path, out: &Path, args: &RunArgs) -> Result<ExitCode, Failure> {
    let started = Instant::now();
    let model_path = models.join("servo.json");
    let servo = Designed::load(&model_path)
        .map_err(|e| format!("{e} (run from the repository root, or give --models DIR)"))?;
    let staging = Staging::begin(out, args.force).map_err(staging_failure)?;
    let dir = staging.path();
    let mut loaded = Vec::new();
    for name in ["paper-constant", "paper-variable"] {
        let path = models.join("scenarios").join(format!("{name}.json"));
        let s = Scenario::from_file(&path).map_err(|e| e.to_string())?;
        // The servo model where the scenario names it, else the scenario's own.
        let other = if same_file(&s.model, &model_path) {
            None
        } else {
            Some(Designed::load(&s.model)?)
        };
        loaded.push((s, other));
    }
    let mut runs = Vec::new();
    for (s, other) in &loaded {
        let m = other.as_ref().unwrap_or(&servo);
        let outcome = run_into(s, m, Observers::Runtime, &dir.join(&s.name), args)?;
        println!("{}", summary(&outcome));
        let g = dir.join(format!("{}-generated", s.name));
        let generated = run_into(s, m, Observers::Generated, &g, args)?;
        println!("{}", summary(&generated));
        runs.push(report::Run {
            scenario: s.clone(),
            runtime: outcome,
            generated,
        });
    }
    let (first, other) = &loaded[0];
    let first_model = other.as_ref().unwrap_or(&servo);
    let sweep = sample_rate_sweep(first, first_model, args)?;
    let sets = sensor_sets(models, &first_model.model, &runs[0], &sweep, args)?;
    let real = crate::real_sensors::section(models)?;
    let ideal: Vec<_> = runs.iter().map(|r| (&r.scenario, &r.runtime)).collect();
    let drift = crate::drift_free::section(models, &ideal, first_model, args)?;
    let all = report::Runs {
        scenarios: &runs,
        sweep: &sweep,
        sensor_sets: &sets,
        real_sensors: real.as_deref(),
        drift_free: drift.as_deref(),
    };
    let text = report::paper(
        &servo.model,
        &servo.design,
        &models.join("servo.paper.json"),
        &all,
        started,
    )?;
    let path = dir.join("report.md");
    std::fs::write(&path, text).map_err(|e| Failure::Io(format!("{}: {e}", path.display())))?;
    checkpoint()?;
    staging.commit("lda paper").map_err(staging_failure)?;
    println!("wrote {}", out.join("report.md").display());
    Ok(ExitCode::SUCCESS)
}

/// The paper's sensor set (from the runs already made) and the industrial one
/// (`servo-encoder`, run here) at 1 and 20 kHz, exact observers, ideal sensors.
fn sensor_sets(
    models: &Path,
    paper_model: &Model,
    paper: &report::Run,
    sweep: &[(f64, Outcome)],
    args: &RunArgs,
) -> Result<Vec<report::SensorSetRun>, Failure> {
    let row = |model: &Model, o: &Outcome| report::SensorSetRun {
        model: Path::new(&model.file)
            .file_name()
            .map_or(model.file.clone(), |f| f.to_string_lossy().into_owned()),
        outputs: model.outputs.clone(),
        outcome: o.clone(),
    };
    let mut rows = Vec::new();
    if let Some((_, o)) = sweep.iter().find(|(r, _)| *r == 1000.0) {
        rows.push(row(paper_model, o));
    }
    rows.push(row(paper_model, &paper.runtime));
    for name in ["servo-encoder-1khz", "servo-encoder"] {
        let path = models.join("scenarios").join(format!("{name}.json"));
        if !path.exists() {
            // A models folder of the paper's files only: the paper's set alone.
            println!(
                "{}: not found; the report compares no other sensor set",
                path.display()
            );
            continue;
        }
        let mut s = Scenario::from_file(&path).map_err(|e| e.to_string())?;
        s.variants = vec![Variant::Exact];
        let m = Designed::load(&s.model)?;
        let o = run_one(&s, &m, Observers::Runtime, None, args)?;
        println!("{}", summary(&o));
        rows.push(row(&m.model, &o));
    }
    Ok(rows)
}

/// The exact observers of a scenario at lower sample rates (plant step unchanged).
fn sample_rate_sweep(
    base: &Scenario,
    m: &Designed,
    args: &RunArgs,
) -> Result<Vec<(f64, Outcome)>, Failure> {
    let mut out = Vec::new();
    for rate in [1000.0, 2000.0, 4000.0, 10000.0] {
        if rate >= base.sample_rate {
            continue;
        }
        let mut s = base.clone();
        s.sample_rate = rate;
        s.plant_step = base.plant_step.max(1.0 / rate).min(1e-4);
        s.variants = vec![Variant::Exact];
        out.push((rate, run_one(&s, m, Observers::Runtime, None, args)?));
    }
    Ok(out)
}
