//! `lda simulate` and `lda paper`: runs of scenarios, with a progress bar on long runs,
//! into output folders that are replaced whole when everything is written
//! ([`lda_runtime::out::staging`]) and left as they were otherwise.
//!
//! A command of several runs (`lda paper`) opens a [`Session`]: on a terminal one overall
//! bar over every run with the current run's bar beneath it, elsewhere (a pipe, CI,
//! `TERM=dumb`) one plain line per finished run on stderr (`[3/12] paper-variable (runtime
//! observers): done in 12.3 s`). A single `lda simulate` draws its bar on a terminal only
//! and is silent elsewhere.

use crate::failure::{checkpoint, stop_requested, Failure};
use crate::report;
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use lda_runtime::observe::observer::Variant;
use lda_runtime::out::output::{self, CsvRecorder};
use lda_runtime::out::staging::Staging;
use lda_runtime::run::cost::Limits;
use lda_runtime::run::scenario::Scenario;
use lda_runtime::run::simulate::{run_recorded, runtime_banks, Outcome, RunOptions};
use lda_synth::{Analysis, Design, Model};
use std::path::Path;
use std::process::ExitCode;
use std::sync::{Mutex, MutexGuard};
use std::time::Instant;

/// The default `--trace-every` of `lda paper`: trace.csv gets every 10th sample (2 kHz of
/// the 20 kHz runs, ≈ 48 MB per scenario instead of ≈ 480 MB); metrics and figures come
/// from every sample whatever it is.
pub const PAPER_TRACE_EVERY: u32 = 10;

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
    pub fn load(path: &Path) -> Result<Designed, String> {
        let model = Model::from_file(path).map_err(|e| e.to_string())?;
        let design = Analysis::of(&model)
            .and_then(|a| Design::new(&a))
            .map_err(|e| e.to_string())?;
        Ok(Designed { model, design })
    }
}

/// Run `scenario` and write its files into `out`, every `trace_every`-th recorded sample to
/// trace.csv.
pub fn simulate(
    scenario: &Path,
    out: &Path,
    observers: Observers,
    args: &RunArgs,
    trace_every: u32,
) -> Result<ExitCode, Failure> {
    let mut s = Scenario::from_file(scenario).map_err(|e| e.to_string())?;
    let m = Designed::load(&s.model)?;
    for note in lda_runtime::predict::prediction::resolve_thresholds(&mut s, &m.model, &m.design)
        .map_err(|e| e.to_string())?
    {
        println!("detection {note}");
    }
    let staging = Staging::begin(out, args.force).map_err(staging_failure)?;
    let label = label(&s, observers);
    let outcome = run_into(&label, &s, &m, observers, staging.path(), args, trace_every)?;
    checkpoint()?;
    staging
        .commit(&format!("lda simulate {}", scenario.display()))
        .map_err(staging_failure)?;
    println!("{}", summary(&label, &outcome));
    println!("wrote {}{}", out.display(), trace_note(trace_every));
    Ok(ExitCode::SUCCESS)
}

/// What the `wrote` line says of a thinned trace.csv.
fn trace_note(trace_every: u32) -> String {
    if trace_every > 1 {
        format!(
            " (trace.csv: 1 recorded sample in {trace_every}, --trace-every; metrics and figures: every one)"
        )
    } else {
        String::new()
    }
}

pub fn staging_failure(e: lda_runtime::out::staging::StagingError) -> Failure {
    match e {
        lda_runtime::out::staging::StagingError::Io { .. } => Failure::Io(e.to_string()),
        _ => Failure::Input(e.to_string()),
    }
}

/// Run `s` with `observers` into `dir`: trace.csv (every `trace_every`-th recorded sample)
/// as it runs, then metrics, figures and summary.txt.
fn run_into(
    label: &str,
    s: &Scenario,
    m: &Designed,
    observers: Observers,
    dir: &Path,
    args: &RunArgs,
    trace_every: u32,
) -> Result<Outcome, Failure> {
    create_dir(dir)?;
    let mut csv = CsvRecorder::create(&dir.join("trace.csv"))
        .map_err(|e| Failure::Io(e.to_string()))?
        .every(u64::from(trace_every));
    let outcome = run_labelled(label, s, m, observers, Some(&mut csv), args)?;
    checkpoint()?;
    output::write(&outcome, dir, &m.model).map_err(|e| Failure::Io(e.to_string()))?;
    write_file(&dir.join("summary.txt"), &(summary(label, &outcome) + "\n"))?;
    Ok(outcome)
}

fn create_dir(dir: &Path) -> Result<(), Failure> {
    std::fs::create_dir_all(dir).map_err(|e| Failure::Io(format!("{}: {e}", dir.display())))
}

fn write_file(path: &Path, text: &str) -> Result<(), Failure> {
    std::fs::write(path, text).map_err(|e| Failure::Io(format!("{}: {e}", path.display())))
}

/// Run `s` on its designed model with `observers`, every recorded sample to `recorder`,
/// labelled as [`label`] says.
pub fn run_one(
    s: &Scenario,
    m: &Designed,
    observers: Observers,
    recorder: Option<&mut CsvRecorder>,
    args: &RunArgs,
) -> Result<Outcome, Failure> {
    run_labelled(&label(s, observers), s, m, observers, recorder, args)
}

/// [`run_one`] under the console label `label`.
pub fn run_labelled(
    label: &str,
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
    let mut shown = RunProgress::start(label);
    let mut progress = |f: f64| {
        shown.tick(f);
        !stop_requested()
    };
    let options = RunOptions {
        limits: args.limits(),
        decimate: args.decimate as usize,
        recorder: recorder.map(|r| r as &mut dyn lda_runtime::run::trace::Recorder),
        progress: &mut progress,
    };
    let outcome = run_recorded(s, &m.model, &mut banks, options);
    shown.finish(outcome.is_ok());
    Ok(outcome?)
}

/// The bars of a session: where they are drawn, and the overall one (drawn first).
type Bars = (MultiProgress, ProgressBar);

/// The console of a command of several runs; see the [module documentation](self).
struct Session {
    /// On a terminal: the bars.
    bars: Option<Bars>,
    /// The command, e.g. `lda paper`.
    command: String,
    /// Runs expected (grows if more start).
    total: usize,
    /// Runs started.
    started: usize,
}

static SESSION: Mutex<Option<Session>> = Mutex::new(None);

fn session() -> MutexGuard<'static, Option<Session>> {
    // A panic while drawing leaves the console as it was; it does not poison the next run.
    SESSION
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// The runs of one command as one progress, while it lives (see the [module
/// documentation](self)).
pub struct Runs(());

impl Runs {
    /// Begin the `total` runs of `command` (more may start: the count grows).
    pub fn begin(command: &str, total: usize) -> Runs {
        let bars = progress_shown().then(|| {
            let multi = MultiProgress::new();
            let overall = multi.add(progress_bar(command));
            overall.set_length(1000 * total.max(1) as u64);
            (multi, overall)
        });
        *session() = Some(Session {
            bars,
            command: command.to_string(),
            total,
            started: 0,
        });
        Runs(())
    }
}

impl Drop for Runs {
    fn drop(&mut self) {
        if let Some(Session {
            bars: Some((_, overall)),
            ..
        }) = session().take()
        {
            overall.finish_and_clear();
        }
    }
}

/// Print `text` on stdout, clear of the bars where they are drawn.
pub fn say(text: &str) {
    let s = session();
    match s.as_ref().and_then(|s| s.bars.as_ref()) {
        // Off the screen until the next run draws them (see `RunProgress::finish`).
        Some((multi, _)) => {
            let _ = multi.clear();
            println!("{text}");
        }
        None => println!("{text}"),
    }
}

/// What one run shows: its bar (at once under a session's bars, else after 0.5 s on a
/// terminal), the session's overall bar, and under a session without bars a plain line
/// when it ends.
struct RunProgress {
    label: String,
    started: Instant,
    show: bool,
    bar: Option<ProgressBar>,
    /// Under a session: the run's number (1-based) and the session's bars.
    place: Option<(usize, Option<Bars>)>,
}

impl RunProgress {
    fn start(label: &str) -> RunProgress {
        let mut s = session();
        let place = s.as_mut().map(|s| {
            s.started += 1;
            s.total = s.total.max(s.started);
            if let Some((_, overall)) = &s.bars {
                overall.set_length(1000 * s.total as u64);
                overall.set_position(1000 * (s.started as u64 - 1));
                overall.set_message(format!("{}: run {}/{}", s.command, s.started, s.total));
            }
            (s.started, s.bars.clone())
        });
        RunProgress {
            label: label.to_string(),
            started: Instant::now(),
            show: progress_shown(),
            bar: None,
            place,
        }
    }

    fn tick(&mut self, f: f64) {
        let multi = self.place.as_ref().and_then(|(_, b)| b.as_ref());
        if self.show
            && self.bar.is_none()
            && (multi.is_some() || self.started.elapsed().as_secs_f64() > 0.5)
        {
            let bar = progress_bar(&format!("  {}", self.label));
            self.bar = Some(match multi {
                Some((m, _)) => m.add(bar),
                None => bar,
            });
        }
        if let Some(b) = &self.bar {
            b.set_position((f.clamp(0.0, 1.0) * 1000.0) as u64);
        }
        if let Some((k, Some((_, overall)))) = &self.place {
            overall.set_position(((*k as f64 - 1.0 + f.clamp(0.0, 1.0)) * 1000.0) as u64);
        }
    }

    fn finish(self, ok: bool) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
            if let Some((_, Some((m, _)))) = &self.place {
                m.remove(b);
            }
        }
        // Between runs the bars are off the screen, so that what the command prints there
        // (its sections' notes) lands on clean lines; the next run draws them again.
        if let Some((_, Some((m, _)))) = &self.place {
            let _ = m.clear();
        }
        if let Some((k, None)) = self.place {
            // The total now: a later run may have raised it (it has not started yet).
            let total = session().as_ref().map_or(k, |s| s.total);
            let how = if ok {
                "done"
            } else if stop_requested() {
                "interrupted"
            } else {
                "failed"
            };
            eprintln!(
                "[{k}/{total}] {}: {how} in {:.1} s",
                self.label,
                self.started.elapsed().as_secs_f64()
            );
        }
    }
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

/// The summary of the run `label` (as [`label`] gives it): one line per variant and fault,
/// rms_rel, max_rel, crosstalk; with detection, a second line of its alarms. A fault that is
/// never active (its size is 0) has no relative error: its line gives the largest |estimate|
/// instead, and a run where no fault is active says so first.
pub fn summary(label: &str, o: &Outcome) -> String {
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
        "scenario {label}: run time {:.2} s (observers {:.2} s), {peaks}",
        m.run_time_s, m.observer_time_s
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
    let active = |m: &lda_runtime::assess::metrics::FaultMetrics| m.size > 0.0;
    let all = || {
        o.metrics
            .variants
            .iter()
            .flat_map(|(v, fs)| fs.iter().map(move |(f, m)| (v, f, m)))
    };
    if all().next().is_some() && !all().any(|(_, _, m)| active(m)) {
        let worst = all().max_by(|a, b| a.2.fault_free_max.total_cmp(&b.2.fault_free_max));
        let worst = worst.map_or(String::new(), |(v, f, m)| {
            format!(
                "; fault-free error max {} ({v} {f})",
                crate::text::num(m.fault_free_max)
            )
        });
        lines.push(format!(
            "  warning: no fault is active in this run: rms_rel is not defined{worst}"
        ));
    }
    for (v, faults) in &o.metrics.variants {
        for (f, m) in faults {
            if !active(m) {
                let crosstalk = if m.crosstalk_abs > 0.0 {
                    format!(
                        ", {} while another fault is active",
                        crate::text::num(m.crosstalk_abs)
                    )
                } else {
                    String::new()
                };
                lines.push(format!(
                    "  {v:6} {f}: not active (rms_rel not defined), |estimate| max {} fault-free{crosstalk}",
                    crate::text::num(m.fault_free_max),
                ));
                if let Some(d) = &m.detection {
                    lines.push(detection_line(d));
                }
                continue;
            }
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
fn detection_line(d: &lda_runtime::assess::metrics::DetectionMetrics) -> String {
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

/// The sample rates of the sweep of `lda paper` (those below the scenario's own).
const SWEEP_RATES: [f64; 4] = [1000.0, 2000.0, 4000.0, 10000.0];

/// The industrial sensor set's scenarios of `lda paper`.
const SENSOR_SETS: [&str; 2] = ["servo-encoder-1khz", "servo-encoder"];

/// The runs `crate::drift_free::section` makes: its scenarios up to the first missing one
/// (the names of its `SCENARIOS`; where they differ, the overall count grows as runs start).
fn drift_free_runs(models: &Path) -> usize {
    ["paper-constant-speed-bias", "paper-constant-speed-noise"]
        .iter()
        .take_while(|n| models.join("scenarios").join(format!("{n}.json")).exists())
        .count()
}

/// A sample rate as `2 kHz` or `500 Hz`.
fn rate_text(hz: f64) -> String {
    if hz >= 1000.0 {
        format!("{} kHz", hz / 1000.0)
    } else {
        format!("{hz} Hz")
    }
}

/// `comparison.json` of a `<scenario>-generated` folder: the generated observers' run
/// against the runtime's of the same scenario, estimate by estimate.
fn comparison(s: &Scenario, runtime: &Outcome, generated: &Outcome) -> serde_json::Value {
    use serde_json::json;
    let worst = |a: &[f64], b: &[f64]| {
        a.iter().zip(b).fold(0.0f64, |w, (p, q)| {
            if p == q {
                w
            } else {
                w.max((p - q).abs() / p.abs().max(q.abs()))
            }
        })
    };
    let (a, b) = (&runtime.trace, &generated.trace);
    let same_shape = a.t.len() == b.t.len()
        && a.observers.len() == b.observers.len()
        && a.observers
            .iter()
            .zip(&b.observers)
            .all(|(x, y)| x.fault == y.fault && x.variant == y.variant);
    let mut overall = 0.0f64;
    let mut excited_differ = 0usize;
    let observers: Vec<serde_json::Value> = a
        .observers
        .iter()
        .zip(&b.observers)
        .map(|(x, y)| {
            let (size, d, r) = (
                worst(&x.size, &y.size),
                worst(&x.additive, &y.additive),
                worst(&x.residual, &y.residual),
            );
            overall = overall.max(size).max(d).max(r);
            let flags = x
                .excited
                .iter()
                .zip(&y.excited)
                .filter(|(p, q)| p != q)
                .count();
            excited_differ += flags;
            json!({
                "variant": x.variant.name(),
                "fault": x.fault,
                "size": size,
                "d": d,
                "r": r,
                "excited_flags_differing": flags,
            })
        })
        .collect();
    json!({
        "scenario": s.name,
        "runtime": format!("../{}", s.name),
        "what": "the generated observers (lda_macros::observers!) against the runtime's on the same run: worst |a − b| / max(|a|, |b|) of every sample's size estimate, d̂ and residual (0: equal); the runtime folder has the trace",
        "samples": { "runtime": a.t.len(), "generated": b.t.len() },
        "same_shape": same_shape,
        "identical": same_shape && overall == 0.0 && excited_differ == 0,
        "worst_relative_difference": overall,
        "observers": observers,
        "observer_time_s": {
            "runtime": runtime.metrics.observer_time_s,
            "generated": generated.metrics.observer_time_s,
        },
    })
}

/// The `<scenario>-generated` folder: metrics.json, summary.txt and comparison.json (the
/// trace and the figures would repeat the runtime's).
fn write_generated(
    dir: &Path,
    label: &str,
    s: &Scenario,
    runtime: &Outcome,
    generated: &Outcome,
) -> Result<(), Failure> {
    create_dir(dir)?;
    write_file(&dir.join("metrics.json"), &pretty(&generated.metrics)?)?;
    write_file(
        &dir.join("summary.txt"),
        &(summary(label, generated) + "\n"),
    )?;
    let c = comparison(s, runtime, generated);
    write_file(&dir.join("comparison.json"), &pretty(&c)?)?;
    Ok(())
}

/// Pretty JSON with a final newline.
fn pretty<T: serde::Serialize>(v: &T) -> Result<String, Failure> {
    serde_json::to_string_pretty(v)
        .map(|t| t + "\n")
        .map_err(|e| Failure::Io(format!("cannot write JSON: {e}")))
}

/// `lda paper`: everything of section 5 into `out`, every `trace_every`-th recorded sample
/// of the runtime runs to their trace.csv.
pub fn paper(
    models: &Path,
    out: &Path,
    args: &RunArgs,
    trace_every: u32,
) -> Result<ExitCode, Failure> {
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
    let sweep_runs = SWEEP_RATES
        .iter()
        .filter(|r| **r < loaded[0].0.sample_rate)
        .count();
    let set_runs = SENSOR_SETS
        .iter()
        .filter(|n| models.join("scenarios").join(format!("{n}.json")).exists())
        .count();
    // The Real sensors section runs its campaigns where the models folder has them.
    let campaigns = models.join("campaigns").is_dir();
    // The scenarios twice, the sweep, the sensor sets, the Real sensors campaigns (one
    // step), the drift-free runs.
    let total =
        2 * loaded.len() + sweep_runs + set_runs + usize::from(campaigns) + drift_free_runs(models);
    let console = Runs::begin("lda paper", total);
    let mut runs = Vec::new();
    for (s, other) in &loaded {
        let m = other.as_ref().unwrap_or(&servo);
        let label = label(s, Observers::Runtime);
        let outcome = run_into(
            &label,
            s,
            m,
            Observers::Runtime,
            &dir.join(&s.name),
            args,
            trace_every,
        )?;
        say(&summary(&label, &outcome));
        let label = crate::run::label(s, Observers::Generated);
        let generated = run_labelled(&label, s, m, Observers::Generated, None, args)?;
        checkpoint()?;
        let g = dir.join(format!("{}-generated", s.name));
        write_generated(&g, &label, s, &outcome, &generated)?;
        say(&summary(&label, &generated));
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
    let real = if campaigns {
        let step = RunProgress::start("Real sensors section (Monte Carlo campaigns)");
        let real = crate::real_sensors::section(models);
        step.finish(real.is_ok());
        real?
    } else {
        crate::real_sensors::section(models)?
    };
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
        dir,
    )?;
    let path = dir.join("report.md");
    std::fs::write(&path, text).map_err(|e| Failure::Io(format!("{}: {e}", path.display())))?;
    checkpoint()?;
    staging.commit("lda paper").map_err(staging_failure)?;
    let ran = session().as_ref().map_or(total, |s| s.started);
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
    for name in SENSOR_SETS {
        let path = models.join("scenarios").join(format!("{name}.json"));
        if !path.exists() {
            // A models folder of the paper's files only: the paper's set alone.
            say(&format!(
                "{}: not found; the report compares no other sensor set",
                path.display()
            ));
            continue;
        }
        let mut s = Scenario::from_file(&path).map_err(|e| e.to_string())?;
        s.variants = vec![Variant::Exact];
        let m = Designed::load(&s.model)?;
        let label = format!("{} (industrial sensor set, exact observers)", s.name);
        let o = run_labelled(&label, &s, &m, Observers::Runtime, None, args)?;
        say(&summary(&label, &o));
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
        let o = run_labelled(&label, &s, m, Observers::Runtime, None, args)?;
        out.push((rate, o));
    }
    Ok(out)
}
