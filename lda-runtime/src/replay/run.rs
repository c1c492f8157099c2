//! The replay loop: rows of the log in batches, their time stamps turned into steps once,
//! then every model instance stepped over the batch (in parallel where there are several),
//! each writing its estimates as it goes. Memory is constant: a batch of rows, per instance
//! one row of estimates, the running metrics and a trace for the figures thinned to at most
//! [`KEPT`] samples.
//!
//! Instances run in groups of at most [`Options::group`], one pass over the log per group:
//! an instance is built, opens its files, runs and is closed within its group's pass, and
//! only its summary is kept. So memory and open files are bounded by the group whatever
//! the number of instances (which the caller limits up front; the passes cost time).
//!
//! Every value the observers read and every estimate they make is checked finite on every
//! sample; the first that is not stops the replay ([`ReplayError::NonFinite`], a numerical
//! failure as in `lda simulate`) naming the row, time, channel or observer, and instance.

use super::channels::{InstanceChannels, Time};
use super::mapping::{OnGap, Timing};
use super::sink::{Column, Sink, SinkFormat};
use super::source::{Source, SourceError};
use super::timing::{Clock, Step, TimingError};
use crate::assess::metrics::{FaultMetrics, MetricOptions};
use crate::assess::online_metrics::OnlineMetrics;
use crate::observe::bank::VariantBank;
use crate::run::scenario::Detection;
use crate::run::simulate::{non_finite_estimate, ErrorClass};
use crate::run::trace::{ObserverTrace, Trace};
use indexmap::IndexMap;
use lda_kernel::{Alarm, AlarmError, Estimate, ShapeError};
use lda_synth::Model;
use rayon::prelude::*;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Rows read at a time.
const BATCH: usize = 4096;

/// The most samples the figures' trace keeps (it halves itself past twice this).
pub const KEPT: usize = 20_000;

/// Why a replay stopped.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The log could not be read.
    #[error(transparent)]
    Source(#[from] SourceError),
    /// A time stamp cannot be replayed.
    #[error("{file}: {source}")]
    Timing {
        /// The log.
        file: String,
        /// Cause.
        source: TimingError,
    },
    /// A value the observers would read is not finite.
    #[error(
        "{file}: row {row} (t = {t} s): {what} is {value}; the replay stops (nothing \
         after it would mean anything)"
    )]
    NonFinite {
        /// The log.
        file: String,
        /// 1-based row.
        row: u64,
        /// Its time.
        t: f64,
        /// What (e.g. "the output a_g of instance j1").
        what: String,
        /// The value.
        value: f64,
    },
    /// A bank does not fit the model.
    #[error("instance {instance}: {source}")]
    Bank {
        /// The instance.
        instance: String,
        /// Cause.
        source: ShapeError,
    },
    /// An observer refused its alarm.
    #[error("instance {instance}: {source}")]
    Alarm {
        /// The instance.
        instance: String,
        /// Cause.
        source: AlarmError,
    },
    /// The caller could not make an instance.
    #[error("instance {index}: {message}")]
    Instance {
        /// 0-based, in the mapping's order.
        index: usize,
        /// What went wrong.
        message: String,
    },
    /// An output file could not be written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// A figure or metrics file could not be written.
    #[error(transparent)]
    Output(#[from] crate::out::output::OutputError),
    /// The progress callback asked to stop.
    #[error("stopped")]
    Stopped,
}

impl ReplayError {
    /// The kind of failure, as [`crate::run::simulate::RunError::class`] tells it.
    pub fn class(&self) -> ErrorClass {
        match self {
            ReplayError::Io { .. } | ReplayError::Output(_) => ErrorClass::Io,
            ReplayError::NonFinite { .. } => ErrorClass::Numerical,
            ReplayError::Stopped => ErrorClass::Stopped,
            _ => ErrorClass::Input,
        }
    }
}

/// One model instance to run over the log.
pub struct Instance {
    /// Its name (`None`: the only one, written to the output folder itself).
    pub name: Option<String>,
    /// Its model.
    pub model: Model,
    /// Its channels, compiled against the log's columns.
    pub channels: InstanceChannels,
    /// Its observers, one bank per variant.
    pub banks: Vec<VariantBank>,
}

/// How a replay goes.
pub struct Options<'a> {
    /// Gaps.
    pub timing: Timing,
    /// The estimates' file format.
    pub format: SinkFormat,
    /// Alarm thresholds (faults without one never alarm).
    pub detection: Option<Detection>,
    /// Draw the figures.
    pub figures: bool,
    /// Step several instances on several threads.
    pub parallel: bool,
    /// The most instances run in one pass over the log (at least 1): bounds the memory and
    /// the open files.
    pub group: usize,
    /// The output folder as it will be named once in place (`replay.json` names it, not
    /// the folder written to).
    pub named: PathBuf,
    /// Told the samples done and the fraction of the log read after each batch; `false`
    /// stops the replay.
    pub progress: &'a mut dyn FnMut(u64, Option<f64>) -> bool,
}

/// A gap in the log.
#[derive(Debug, Clone, Serialize)]
pub struct Gap {
    /// The row after it (1-based).
    pub row: u64,
    /// Its time (s).
    pub t: f64,
    /// Its length (s).
    pub length_s: f64,
}

/// What one instance's replay did.
#[derive(Debug, Clone, Serialize)]
pub struct InstanceSummary {
    /// Its name.
    pub name: Option<String>,
    /// Its folder.
    pub dir: PathBuf,
    /// Starts of the observers (the first sample and each gap under `restart`).
    pub starts: u64,
    /// Samples whose estimates were held after a gap (under `hold`).
    pub held_samples: u64,
    /// Time in the observers (s).
    pub observer_time_s: f64,
    /// variant → fault → metrics, where the log has true sizes.
    #[serde(skip_serializing_if = "IndexMap::is_empty")]
    pub metrics: IndexMap<String, IndexMap<String, FaultMetrics>>,
}

/// What a replay did (`replay.json`).
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Samples replayed.
    pub samples: u64,
    /// First and last time stamps (s).
    pub t_first: f64,
    /// Last time stamp.
    pub t_last: f64,
    /// The shortest and longest step that is not a gap (s).
    pub dt_min: f64,
    /// Longest step.
    pub dt_max: f64,
    /// Times the step changed (beyond the rounding of the time stamps).
    pub rate_changes: u64,
    /// The gaps (the first 1000).
    pub gaps: Vec<Gap>,
    /// How many gaps in all.
    pub gap_count: u64,
    /// Per instance.
    pub instances: Vec<InstanceSummary>,
    /// Wall-clock time (s).
    pub run_time_s: f64,
    /// Samples per second of wall-clock time.
    pub samples_per_s: f64,
}

/// The default of [`Options::group`].
pub const GROUP: usize = 64;

/// Replay the log that `open` opens (named `file` in messages) through the `count`
/// instances `build` makes (`build(i)` is called once per instance, in its pass), writing
/// each instance's estimates, metrics and figures into `dir` (or `dir/<name>`).
///
/// # Errors
/// [`ReplayError`]: the log cannot be read or its times replayed, a value is not finite,
/// a file cannot be written, or the progress callback stopped it.
pub fn replay(
    file: &str,
    open: &mut dyn FnMut() -> Result<Box<dyn Source>, SourceError>,
    time: &Time,
    count: usize,
    build: &mut dyn FnMut(usize) -> Result<Instance, ReplayError>,
    dir: &Path,
    mut options: Options<'_>,
) -> Result<Summary, ReplayError> {
    let started = Instant::now();
    let group = options.group.max(1);
    let passes = count.div_ceil(group).max(1);
    let mut instances = Vec::with_capacity(count);
    let mut first: Option<Stats> = None;
    let mut done = 0;
    for p in 0..passes {
        let range = p * group..count.min((p + 1) * group);
        let runners = range
            .map(|i| build(i).and_then(|inst| Runner::new(inst, dir, &options)))
            .collect::<Result<Vec<_>, _>>()?;
        let mut source = open()?;
        let pass = Pass {
            file,
            time: time.clone(),
            done,
            fraction: (p, passes),
        };
        let (stats, runners) = pass.run(source.as_mut(), runners, &mut options)?;
        done += stats.samples;
        for r in runners {
            instances.push(r.finish(options.figures)?);
        }
        first.get_or_insert(stats);
    }
    let run_time_s = started.elapsed().as_secs_f64();
    let summary = first.unwrap_or_default().summary(instances, run_time_s);
    write_json(&dir.join("replay.json"), &summary)?;
    Ok(summary)
}

/// One pass over the log.
struct Pass<'a> {
    file: &'a str,
    time: Time,
    /// Samples done in the passes before.
    done: u64,
    /// This pass and the number of them, for the progress.
    fraction: (usize, usize),
}

impl Pass<'_> {
    fn run(
        mut self,
        source: &mut dyn Source,
        mut runners: Vec<Runner>,
        options: &mut Options<'_>,
    ) -> Result<(Stats, Vec<Runner>), ReplayError> {
        let width = source.columns().len();
        let mut clock = Clock::new(options.timing.gap_s);
        let mut stats = Stats::default();
        let mut rows = vec![0.0; BATCH * width];
        let mut steps: Vec<(u64, f64, Step)> = Vec::with_capacity(BATCH);
        loop {
            steps.clear();
            while steps.len() < BATCH {
                let k = steps.len();
                if !source.next_row(&mut rows[k * width..(k + 1) * width])? {
                    break;
                }
                let row = source.row();
                let t = self.time.of(&rows[k * width..(k + 1) * width]);
                let step = clock.next(t, row).map_err(|source| ReplayError::Timing {
                    file: self.file.to_string(),
                    source,
                })?;
                stats.add(row, t, step);
                steps.push((row, t, step));
            }
            if steps.is_empty() {
                break;
            }
            let batch = Batch {
                file: self.file,
                rows: &rows,
                width,
                steps: &steps,
                timing: &options.timing,
            };
            if options.parallel && runners.len() > 1 {
                runners.par_iter_mut().try_for_each(|r| r.batch(&batch))?;
            } else {
                runners.iter_mut().try_for_each(|r| r.batch(&batch))?;
            }
            let (p, n) = self.fraction;
            let f = source.fraction().map(|f| (p as f64 + f) / n as f64);
            if !(options.progress)(self.done + stats.samples, f) {
                return Err(ReplayError::Stopped);
            }
        }
        Ok((stats, runners))
    }
}

fn write_json(path: &Path, value: &impl Serialize) -> Result<(), ReplayError> {
    let text =
        serde_json::to_string_pretty(value).map_err(crate::out::output::OutputError::from)?;
    std::fs::write(path, text + "\n").map_err(|source| ReplayError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// The log's timing, counted as it is read.
#[derive(Default)]
struct Stats {
    samples: u64,
    t_first: f64,
    t_last: f64,
    dt_min: f64,
    dt_max: f64,
    last_dt: Option<f64>,
    rate_changes: u64,
    gaps: Vec<Gap>,
    gap_count: u64,
}

impl Stats {
    fn add(&mut self, row: u64, t: f64, step: Step) {
        if self.samples == 0 {
            (self.t_first, self.dt_min, self.dt_max) = (t, f64::INFINITY, 0.0);
        }
        self.samples += 1;
        self.t_last = t;
        match step {
            Step::First => {}
            Step::Regular(dt) => {
                if self.last_dt.is_some_and(|p| p != dt) {
                    self.rate_changes += 1;
                }
                self.last_dt = Some(dt);
                self.dt_min = self.dt_min.min(dt);
                self.dt_max = self.dt_max.max(dt);
            }
            Step::Gap { length, .. } => {
                self.gap_count += 1;
                if self.gaps.len() < 1000 {
                    self.gaps.push(Gap {
                        row,
                        t,
                        length_s: length,
                    });
                }
            }
        }
    }

    fn summary(self, instances: Vec<InstanceSummary>, run_time_s: f64) -> Summary {
        Summary {
            samples: self.samples,
            t_first: self.t_first,
            t_last: self.t_last,
            dt_min: if self.dt_max > 0.0 { self.dt_min } else { 0.0 },
            dt_max: self.dt_max,
            rate_changes: self.rate_changes,
            gaps: self.gaps,
            gap_count: self.gap_count,
            instances,
            run_time_s,
            samples_per_s: self.samples as f64 / run_time_s.max(1e-9),
        }
    }
}

/// One batch of rows with their steps.
struct Batch<'a> {
    file: &'a str,
    rows: &'a [f64],
    width: usize,
    steps: &'a [(u64, f64, Step)],
    timing: &'a Timing,
}

/// One instance during the replay.
struct Runner {
    inst: Instance,
    dir: PathBuf,
    /// `dir` as it will be named once in place.
    named: PathBuf,
    label: String,
    estimates: Vec<Vec<Estimate<f64>>>,
    sink: Sink,
    values: Vec<f64>,
    flat: Vec<Estimate<f64>>,
    alarms: bool,
    /// The faults whose truth the log has.
    scored: Vec<usize>,
    metrics: Option<Scoring>,
    kept: Kept,
    held_until: f64,
    starts: u64,
    held_samples: u64,
    observer_time: Duration,
}

impl Runner {
    fn new(mut inst: Instance, dir: &Path, options: &Options<'_>) -> Result<Runner, ReplayError> {
        let (dir, named) = match &inst.name {
            Some(n) => (dir.join(n), options.named.join(n)),
            None => (dir.to_path_buf(), options.named.clone()),
        };
        let io = |path: &Path| {
            let path = path.to_path_buf();
            move |source| ReplayError::Io { path, source }
        };
        std::fs::create_dir_all(&dir).map_err(io(&dir))?;
        let label = inst.name.clone().unwrap_or_else(|| inst.model.name.clone());
        let alarms = options.detection.is_some();
        if let Some(d) = &options.detection {
            set_alarms(&mut inst, d, &label)?;
        }
        let trace = trace_of(&inst, alarms);
        let path = dir.join(options.format.file_name());
        let columns = columns(&inst, &trace);
        let sink = Sink::create(&path, options.format, &columns).map_err(io(&path))?;
        let (scored, metrics) = online(&inst, &trace);
        Ok(Runner {
            estimates: inst
                .banks
                .iter()
                .map(|b| vec![Estimate::default(); b.bank.shape().observers])
                .collect(),
            values: Vec::with_capacity(columns.len()),
            flat: Vec::new(),
            sink,
            alarms,
            metrics,
            kept: Kept::new(trace, scored.clone()),
            scored,
            held_until: f64::NEG_INFINITY,
            starts: 0,
            held_samples: 0,
            observer_time: Duration::ZERO,
            label,
            dir,
            named,
            inst,
        })
    }

    fn batch(&mut self, b: &Batch<'_>) -> Result<(), ReplayError> {
        for (k, &(row, t, step)) in b.steps.iter().enumerate() {
            let data = &b.rows[k * b.width..(k + 1) * b.width];
            self.sample(b, row, t, step, data)?;
        }
        Ok(())
    }

    fn sample(
        &mut self,
        b: &Batch<'_>,
        row: u64,
        t: f64,
        step: Step,
        data: &[f64],
    ) -> Result<(), ReplayError> {
        let dt = match step {
            Step::First => None,
            Step::Regular(dt) => Some(dt),
            Step::Gap { before, .. } => match b.timing.on_gap {
                OnGap::Restart => None,
                OnGap::Hold => {
                    self.held_until = t + b.timing.hold_s;
                    Some(before.unwrap_or(0.0))
                }
            },
        };
        let ch = &mut self.inst.channels;
        ch.eval(t, data, dt);
        self.check(b.file, row, t, dt.is_none())?;
        let ch = &self.inst.channels;
        let clock = Instant::now();
        for (bank, out) in self.inst.banks.iter_mut().zip(&mut self.estimates) {
            let shaped = match dt {
                None => {
                    out.fill(Estimate::default());
                    bank.bank.restart(t, &ch.y, &ch.u, &ch.rho, &ch.x0)
                }
                Some(dt) => bank.bank.step(&ch.y, &ch.u, &ch.rho, dt, out),
            };
            shaped.map_err(|source| ReplayError::Bank {
                instance: self.label.clone(),
                source,
            })?;
        }
        self.observer_time += clock.elapsed();
        self.estimates_finite(b.file, row, t)?;
        self.starts += u64::from(dt.is_none());
        let held = t < self.held_until;
        if held {
            self.held_samples += 1;
            self.estimates
                .iter_mut()
                .flatten()
                .for_each(|e| e.excited = false);
        }
        self.record(t, dt.is_none(), held)
    }

    /// Every output, input and signal, the initial state at a start and the true sizes
    /// the log has, finite after the mapping.
    fn check(&self, file: &str, row: u64, t: f64, start: bool) -> Result<(), ReplayError> {
        let ch = &self.inst.channels;
        let m = &self.inst.model;
        let scored: Vec<f64> = self.scored.iter().map(|&j| ch.truth_values[j]).collect();
        let x0: &[f64] = if start { &ch.x0 } else { &[] };
        type Named<'a> = (&'a [f64], &'a str, &'a dyn Fn(usize) -> String);
        let groups: [Named<'_>; 5] = [
            (&ch.y, "output", &|i| m.outputs[i].clone()),
            (&ch.u, "input", &|i| m.inputs[i].name.clone()),
            (&ch.rho, "signal", &|i| m.signals[i].name.clone()),
            (x0, "initial state", &|i| m.states[i].name.clone()),
            (&scored, "true size", &|i| {
                m.faults[self.scored[i]].name.clone()
            }),
        ];
        for (values, what, name) in groups {
            if let Some(i) = values.iter().position(|v| !v.is_finite()) {
                return Err(self.non_finite(
                    file,
                    row,
                    t,
                    format!("the {what} {}", name(i)),
                    values[i],
                ));
            }
        }
        Ok(())
    }

    /// Every observer's size estimate, d̂ and residual finite.
    fn estimates_finite(&self, file: &str, row: u64, t: f64) -> Result<(), ReplayError> {
        let observers = &self.kept.trace.observers;
        match non_finite_estimate(self.estimates.iter().flatten(), observers) {
            None => Ok(()),
            Some((what, value)) => Err(self.non_finite(file, row, t, what, value)),
        }
    }

    fn non_finite(&self, file: &str, row: u64, t: f64, what: String, value: f64) -> ReplayError {
        ReplayError::NonFinite {
            file: file.to_string(),
            row,
            t,
            what: format!("{what} of instance {}", self.label),
            value,
        }
    }

    /// The row of the estimates file, the running metrics, the figures' trace.
    fn record(&mut self, t: f64, start: bool, held: bool) -> Result<(), ReplayError> {
        let truth = &self.inst.channels.truth_values;
        self.values.clear();
        self.values.push(t);
        self.values.extend(self.scored.iter().map(|&j| truth[j]));
        for e in self.estimates.iter().flatten() {
            self.values.extend([
                e.size,
                e.additive,
                e.residual,
                f64::from(u8::from(e.excited)),
            ]);
            if self.alarms {
                self.values.push(f64::from(u8::from(e.alarm)));
            }
        }
        self.values.push(f64::from(u8::from(start)));
        self.values.push(f64::from(u8::from(held)));
        // The path only on failure: this runs at every sample.
        let written = self.sink.row(&self.values);
        written.map_err(|source| ReplayError::Io {
            path: self.sink.path().to_path_buf(),
            source,
        })?;
        if let Some(m) = &mut self.metrics {
            self.flat.clear();
            self.flat.extend(self.estimates.iter().flatten());
            m.push(t, &self.scored, truth, &self.flat);
        }
        self.kept.push(t, truth, self.estimates.iter().flatten());
        Ok(())
    }

    fn finish(self, figures: bool) -> Result<InstanceSummary, ReplayError> {
        let path = self.sink.path().to_path_buf();
        self.sink
            .finish()
            .map_err(|source| ReplayError::Io { path, source })?;
        let trace = self.kept.trace;
        let metrics = match self.metrics {
            Some(m) => m.finish(),
            None => IndexMap::new(),
        };
        if !metrics.is_empty() {
            write_json(&self.dir.join("metrics.json"), &metrics)?;
        }
        #[cfg(feature = "plot")]
        if figures && !trace.t.is_empty() {
            let title = format!("replay of {}: fault size estimates", self.label);
            crate::out::output::figures(&trace, &title, &self.dir, &self.inst.model)?;
        }
        #[cfg(not(feature = "plot"))]
        let _ = figures;
        Ok(InstanceSummary {
            name: self.inst.name,
            dir: self.named,
            starts: self.starts,
            held_samples: self.held_samples,
            observer_time_s: self.observer_time.as_secs_f64(),
            metrics,
        })
    }
}

/// Every observer gets its fault's threshold; one without never alarms.
fn set_alarms(inst: &mut Instance, d: &Detection, label: &str) -> Result<(), ReplayError> {
    for b in &mut inst.banks {
        for i in 0..b.bank.shape().observers {
            let fault = b.bank.fault(i).unwrap_or("");
            let alarm = d.alarm(fault).unwrap_or_else(Alarm::off);
            b.bank
                .set_alarm(i, alarm)
                .map_err(|source| ReplayError::Alarm {
                    instance: label.to_string(),
                    source,
                })?;
        }
    }
    Ok(())
}

/// An empty trace of the instance's observers (its truth rows empty where the log has no
/// true size).
fn trace_of(inst: &Instance, alarms: bool) -> Trace {
    let m = &inst.model;
    Trace {
        states: Vec::new(),
        outputs: m.outputs.clone(),
        inputs: m.inputs.iter().map(|v| v.name.clone()).collect(),
        faults: m.faults.iter().map(|f| f.name.clone()).collect(),
        truth: vec![Vec::new(); m.faults.len()],
        t: Vec::new(),
        observers: inst
            .banks
            .iter()
            .flat_map(|b| {
                (0..b.bank.shape().observers)
                    .map(|i| ObserverTrace::new(b.bank.fault(i).unwrap_or(""), b.variant))
            })
            .collect(),
        alarms,
    }
}

/// The estimates file's columns: t, the true sizes the log has, per observer its size
/// estimate, d̂, residual, excited (and alarm) flags, then the start and hold flags.
fn columns(inst: &Instance, tr: &Trace) -> Vec<Column> {
    let value = |name: String| Column { name, flag: false };
    let flag = |name: String| Column { name, flag: true };
    let mut out = vec![value("t".into())];
    for (j, f) in tr.faults.iter().enumerate() {
        if inst.channels.has_truth(j) {
            out.push(value(format!("true_{f}")));
        }
    }
    for o in &tr.observers {
        let (v, f) = (o.variant, &o.fault);
        out.push(value(format!("size_{v}_{f}")));
        out.push(value(format!("d_{v}_{f}")));
        out.push(value(format!("r_{v}_{f}")));
        out.push(flag(format!("excited_{v}_{f}")));
        if tr.alarms {
            out.push(flag(format!("alarm_{v}_{f}")));
        }
    }
    out.push(flag("start".into()));
    out.push(flag("held".into()));
    out
}

/// The running metrics of the observers whose fault's true size the log has.
struct Scoring {
    metrics: OnlineMetrics,
    /// Per scored observer: its flat index, variant and fault name.
    observers: Vec<(usize, String, String)>,
    active: Vec<bool>,
    truth: Vec<f64>,
    estimate: Vec<f64>,
    excited: Vec<bool>,
    alarm: Vec<bool>,
}

/// The faults with a true size, and the scoring of their observers (`None`: no truth).
fn online(inst: &Instance, tr: &Trace) -> (Vec<usize>, Option<Scoring>) {
    let faults: Vec<usize> = (0..tr.faults.len())
        .filter(|&j| inst.channels.has_truth(j))
        .collect();
    if faults.is_empty() {
        return (faults, None);
    }
    let mut watched = Vec::new();
    let mut observers = Vec::new();
    for (i, o) in tr.observers.iter().enumerate() {
        if let Some(k) = faults.iter().position(|&j| tr.faults[j] == o.fault) {
            watched.push(k);
            observers.push((i, o.variant.name().to_string(), o.fault.clone()));
        }
    }
    let names: Vec<String> = faults.iter().map(|&j| tr.faults[j].clone()).collect();
    let alarms = inst.banks.first().filter(|_| tr.alarms).map(|_| {
        observers
            .iter()
            .map(|(i, ..)| alarm_of_flat(inst, *i))
            .collect()
    });
    let n = observers.len();
    let scoring = Scoring {
        metrics: OnlineMetrics::new(&names, &watched, alarms, MetricOptions::default()),
        observers,
        active: vec![false; faults.len()],
        truth: vec![0.0; faults.len()],
        estimate: vec![0.0; n],
        excited: vec![false; n],
        alarm: vec![false; n],
    };
    (faults, Some(scoring))
}

/// The alarm of the flat `i`-th observer of the instance.
fn alarm_of_flat(inst: &Instance, mut i: usize) -> Alarm<f64> {
    for b in &inst.banks {
        let n = b.bank.shape().observers;
        if i < n {
            return b.bank.alarm(i).unwrap_or_else(Alarm::off);
        }
        i -= n;
    }
    Alarm::off()
}

impl Scoring {
    /// One sample: a fault is active where its true size is finite and not 0.
    fn push(&mut self, t: f64, faults: &[usize], truth: &[f64], flat: &[Estimate<f64>]) {
        for (k, &j) in faults.iter().enumerate() {
            self.truth[k] = truth[j];
            self.active[k] = truth[j].is_finite() && truth[j] != 0.0;
        }
        for (k, (i, ..)) in self.observers.iter().enumerate() {
            let e = &flat[*i];
            (self.estimate[k], self.excited[k], self.alarm[k]) = (e.size, e.excited, e.alarm);
        }
        let (a, tr, e, x, al) = (
            &self.active,
            &self.truth,
            &self.estimate,
            &self.excited,
            &self.alarm,
        );
        self.metrics.push(t, a, tr, e, x, al);
    }

    /// variant → fault → metrics.
    fn finish(self) -> IndexMap<String, IndexMap<String, FaultMetrics>> {
        let mut out: IndexMap<String, IndexMap<String, FaultMetrics>> = IndexMap::new();
        for ((_, v, f), m) in self.observers.into_iter().zip(self.metrics.finish()) {
            out.entry(v).or_default().insert(f, m);
        }
        out
    }
}

/// The trace the figures are drawn from, every `stride`-th sample, at most 2·[`KEPT`].
struct Kept {
    trace: Trace,
    faults: Vec<usize>,
    stride: u64,
    count: u64,
}

impl Kept {
    fn new(trace: Trace, faults: Vec<usize>) -> Kept {
        Kept {
            trace,
            faults,
            stride: 1,
            count: 0,
        }
    }

    fn push<'a>(
        &mut self,
        t: f64,
        truth: &[f64],
        estimates: impl Iterator<Item = &'a Estimate<f64>>,
    ) {
        self.count += 1;
        if !(self.count - 1).is_multiple_of(self.stride) {
            return;
        }
        let tr = &mut self.trace;
        tr.t.push(t);
        for &j in &self.faults {
            tr.truth[j].push(truth[j]);
        }
        for (o, e) in tr.observers.iter_mut().zip(estimates) {
            o.record(e);
            if tr.alarms {
                o.alarm.push(e.alarm);
            }
        }
        if tr.t.len() >= 2 * KEPT {
            self.halve();
        }
    }

    /// Keep every other sample.
    fn halve(&mut self) {
        fn odd_out<T: Copy>(v: &mut Vec<T>) {
            let mut k = 0;
            v.retain(|_| {
                k += 1;
                (k - 1) % 2 == 0
            });
        }
        let tr = &mut self.trace;
        odd_out(&mut tr.t);
        tr.truth.iter_mut().for_each(odd_out);
        for o in &mut tr.observers {
            odd_out(&mut o.size);
            odd_out(&mut o.additive);
            odd_out(&mut o.residual);
            odd_out(&mut o.excited);
            odd_out(&mut o.alarm);
        }
        self.stride *= 2;
    }
}
