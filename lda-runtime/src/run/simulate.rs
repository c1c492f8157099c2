//! One scenario run: plant, sampled sensors, digital controller and observers, step by step.
//!
//! At each sample $t_k = k/f_s$: the sensors measure y, the controller computes u (held
//! until $t_{k+1}$), every observer advances from $t_{k-1}$ to $t_k$ and estimates, and the
//! plant integrates to $t_{k+1}$ by RK4 with the scenario's plant step (rounded so that a
//! whole number of steps fills the sample interval).
//!
//! With a `detection` section every observer of every bank gets its fault's alarm before the
//! first sample ([`lda_kernel::ObserverBank::set_alarm`]); the trace then records the alarms
//! and the metrics say how they went ([`crate::assess::metrics::detection_metrics`]).

use crate::assess::metrics::{
    detection_metrics, fault_metrics, FaultMetrics, FaultTrace, MetricOptions, Window,
};
use crate::observe::bank::VariantBank;
use crate::observe::observer::{ObserverError, RuntimeBank};
use crate::run::closed_loop::{ClosedLoop, Row, SampleRow};
use crate::run::cost::{BudgetError, Cost, Limits};
use crate::run::rig::{Mismatch, Rig, RigError};
use crate::run::scenario::{Detection, Scenario};
use crate::run::trace::{ObserverTrace, Recorder, Sample, Trace};
use crate::sim::control::{ControllerError, PlantSummary};
use crate::sim::sensors::{Sensor, Sensors};
use indexmap::IndexMap;
use lda_kernel::{Alarm, AlarmError, Estimate, ShapeError};
use lda_synth::design::Design;
use lda_synth::Model;
use serde::Serialize;
use std::time::Instant;

/// Why a run could not start.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The plant could not be built or wired to the model.
    #[error("{file}: {source}")]
    Plant {
        /// Scenario file.
        file: String,
        /// Cause.
        source: RigError,
    },
    /// The plant's model file (`$.plant.model`) could not be read.
    #[error("{scenario}: $.plant.model: {source}")]
    PlantModel {
        /// Scenario file.
        scenario: String,
        /// Cause.
        source: lda_synth::input::error::InputError,
    },
    /// An observer could not be compiled.
    #[error(transparent)]
    Observer(#[from] ObserverError),
    /// The controller does not fit the model.
    #[error("{file}: {source}")]
    Controller {
        /// Scenario file.
        file: String,
        /// Cause.
        source: ControllerError,
    },
    /// An observer bank does not fit the model's samples.
    #[error("{file}: observer bank: {source}")]
    Bank {
        /// Scenario file.
        file: String,
        /// Cause.
        source: ShapeError,
    },
    /// An observer's alarm could not be set (a bank that decides no alarms).
    #[error("{file}: $.detection: observer bank: {source}")]
    Alarm {
        /// Scenario file.
        file: String,
        /// Cause.
        source: AlarmError,
    },
    /// An observed fault has no threshold the run can use: neither in the file nor filled
    /// in by the caller ([`Detection::resolve`]), or not a number > 0.
    #[error("{file}: {path}: {message}")]
    Threshold {
        /// Scenario file.
        file: String,
        /// JSON path.
        path: String,
        /// The fault.
        fault: String,
        /// What is wrong.
        message: String,
    },
    /// A name in the scenario is not in the model.
    #[error("{file}: {path}: {message}")]
    Name {
        /// Scenario file.
        file: String,
        /// JSON path.
        path: String,
        /// What is wrong.
        message: String,
    },
    /// The run would cost more than the limits allow.
    #[error("{file}: {source}")]
    Budget {
        /// Scenario file.
        file: String,
        /// The limit exceeded.
        source: BudgetError,
    },
    /// A value of the run is not finite: the run stops there.
    #[error("{file}: at t = {t} s {what} is {value}; the run stops (nothing after it would mean anything)")]
    NonFinite {
        /// Scenario file.
        file: String,
        /// Time of the sample.
        t: f64,
        /// The variable, e.g. `signal q3` or `the exact d1 observer's size estimate`.
        what: String,
        /// Its value.
        value: f64,
    },
    /// The recorder (the trace file) failed.
    #[error("cannot write the trace: {0}")]
    Record(#[source] std::io::Error),
    /// The caller stopped the run (e.g. on SIGINT).
    #[error("the run was interrupted")]
    Stopped,
}

/// What kind of failure a [`RunError`] is, for exit statuses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorClass {
    /// The scenario or model is wrong or too costly.
    Input,
    /// Writing failed.
    Io,
    /// The numbers of the run stopped meaning anything.
    Numerical,
    /// The caller stopped the run.
    Stopped,
}

impl RunError {
    /// The kind of failure.
    pub fn class(&self) -> ErrorClass {
        match self {
            RunError::Record(_) => ErrorClass::Io,
            RunError::NonFinite { .. } => ErrorClass::Numerical,
            RunError::Stopped => ErrorClass::Stopped,
            _ => ErrorClass::Input,
        }
    }
}

/// `metrics.json`.
#[derive(Debug, Clone, Serialize)]
pub struct ScenarioMetrics {
    /// Scenario name.
    pub scenario: String,
    /// variant → fault → metrics.
    pub variants: IndexMap<String, IndexMap<String, FaultMetrics>>,
    /// Controller kind (`servo`, `open_loop`, `expressions`).
    pub controller: String,
    /// Plant peaks.
    pub plant: PlantSummary,
    /// How the simulated plant differs from the observers' model (absent: it does not).
    #[serde(skip_serializing_if = "Mismatch::is_none")]
    pub mismatch: Mismatch,
    /// The sensors that are not ideal, by output.
    pub sensors: IndexMap<String, Sensor>,
    /// Seed of the sensors' random draws.
    pub seed: u64,
    /// Wall-clock time of the run (s).
    pub run_time_s: f64,
    /// Of that, the time spent in the observers (s).
    pub observer_time_s: f64,
    /// Plant step (s) and sample rate (Hz) used.
    pub plant_step: f64,
    /// Sample rate (Hz).
    pub sample_rate: f64,
    /// Every how many samples one was recorded (1: all).
    pub decimate: usize,
}

/// A finished run.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// The trace.
    pub trace: Trace,
    /// Its metrics.
    pub metrics: ScenarioMetrics,
}

/// What to run besides the plant.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Plant, controller and observers.
    Full,
    /// Plant and controller only (the reference for timing).
    PlantOnly,
}

/// Run `scenario` on `model` with the generic runtime observers of `design`; `progress`
/// gets the fraction done.
pub fn run(
    scenario: &Scenario,
    model: &Model,
    design: &Design,
    mode: Mode,
    progress: &mut dyn FnMut(f64),
) -> Result<Outcome, RunError> {
    let mut banks = if mode == Mode::Full {
        runtime_banks(scenario, design)?
    } else {
        Vec::new()
    };
    run_with(scenario, model, &mut banks, progress)
}

/// The generic runtime observers of `design`, one bank per variant of the scenario.
pub fn runtime_banks(scenario: &Scenario, design: &Design) -> Result<Vec<VariantBank>, RunError> {
    scenario
        .variants
        .iter()
        .map(|&v| {
            let bank = RuntimeBank::new(design, v, scenario.observer_substeps)?;
            Ok(VariantBank::new(v, bank))
        })
        .collect()
}

/// How a run goes besides its scenario: its limits, what records it, who may stop it.
pub struct RunOptions<'a> {
    /// Limits checked before the run starts.
    pub limits: Limits,
    /// Record every `decimate`-th sample (1: all); the observers run at every sample.
    pub decimate: usize,
    /// Gets every recorded sample as it is made (e.g. the CSV trace).
    pub recorder: Option<&'a mut dyn Recorder>,
    /// Told the fraction done every 1000 samples; returning `false` stops the run
    /// ([`RunError::Stopped`]).
    pub progress: &'a mut dyn FnMut(f64) -> bool,
}

/// Run `scenario` on `model` with the observer `banks` (none: plant and controller only),
/// within the default [`Limits`], every sample kept, nothing streamed.
///
/// # Errors
/// As [`run_recorded`].
pub fn run_with(
    scenario: &Scenario,
    model: &Model,
    banks: &mut [VariantBank],
    progress: &mut dyn FnMut(f64),
) -> Result<Outcome, RunError> {
    let mut go_on = |f: f64| {
        progress(f);
        true
    };
    let options = RunOptions {
        limits: Limits::default(),
        decimate: 1,
        recorder: None,
        progress: &mut go_on,
    };
    run_recorded(scenario, model, banks, options)
}

/// The state of one run between samples.
struct Run<'a> {
    scenario: &'a Scenario,
    trace: Trace,
    estimates: Vec<Vec<Estimate<f64>>>,
    /// The estimates of every bank in one row, for the recorder.
    flat: Vec<Estimate<f64>>,
    observer_time: std::time::Duration,
}

/// Run `scenario` on `model` with the observer `banks`, as `options` say.
///
/// # Errors
/// The scenario does not fit the model or exceeds the limits; a value of the run is not
/// finite ([`RunError::NonFinite`], naming it and the time); the recorder fails; the
/// progress callback stops the run.
pub fn run_recorded(
    scenario: &Scenario,
    model: &Model,
    banks: &mut [VariantBank],
    options: RunOptions<'_>,
) -> Result<Outcome, RunError> {
    let started = Instant::now();
    let file = scenario.file.clone();
    let observers: usize = banks.iter().map(|b| b.bank.shape().observers).sum();
    let decimate = options.decimate.max(1);
    Cost::of(scenario, model.faults.len(), observers, decimate)
        .check(&options.limits)
        .map_err(|source| RunError::Budget {
            file: file.clone(),
            source,
        })?;
    let dt = 1.0 / scenario.sample_rate;
    let closed = closed_loop(scenario, model, dt)?;
    set_alarms(scenario, model, banks)?;
    let samples = closed.samples;
    let h = dt / closed.sub as f64;
    let row = closed.row;
    let pm = &closed.rig.plant_model;
    let mut run = Run::new(scenario, model, pm, banks, samples / decimate + 1);
    let state_names: Vec<String> = pm.states.iter().map(|s| s.name.clone()).collect();
    let mut recorder = options.recorder;
    if let Some(r) = recorder.as_mut() {
        r.start(&run.trace).map_err(RunError::Record)?;
    }
    let bank_error = |source| RunError::Bank {
        file: file.clone(),
        source,
    };
    let progress = options.progress;
    let (closed, result) = std::thread::scope(|scope| {
        let (to, from) = std::sync::mpsc::sync_channel::<Vec<f64>>(4);
        let producer = scope.spawn(move || closed.run(to));
        let mut k = 0;
        let mut result = Ok(());
        'chunks: for chunk in from.iter() {
            for data in chunk.chunks_exact(row.width()) {
                let s = row.unpack(data);
                let step = run
                    .sample(k, &s, banks, &state_names, model, dt)
                    .map_err(|e| match e {
                        StepError::Run(e) => e,
                        StepError::Bank(e) => bank_error(e),
                    });
                let recorded = step.and_then(|()| {
                    if k % decimate != 0 {
                        return Ok(());
                    }
                    run.keep(s.t, s.sizes);
                    match recorder.as_mut() {
                        Some(r) => run.record(&s, *r),
                        None => Ok(()),
                    }
                });
                if let Err(e) = recorded {
                    result = Err(e);
                    break 'chunks;
                }
                if k % 1000 == 0 && !progress(k as f64 / samples.max(1) as f64) {
                    result = Err(RunError::Stopped);
                    break 'chunks;
                }
                k += 1;
            }
        }
        drop(from);
        match producer.join() {
            Ok(closed) => (closed, result),
            Err(panic) => std::panic::resume_unwind(panic),
        }
    });
    result?;
    if let Some(r) = recorder.as_mut() {
        r.finish().map_err(RunError::Record)?;
    }
    let (rig, controller, mut peaks) = (closed.rig, closed.controller, closed.peaks);
    peaks.servo = controller.servo_summary();
    let metrics = ScenarioMetrics {
        scenario: scenario.name.clone(),
        variants: metrics_of(scenario, &run.trace),
        controller: scenario.controller.kind().to_string(),
        plant: peaks,
        mismatch: rig.mismatch,
        sensors: scenario
            .sensors
            .iter()
            .filter(|(_, s)| !s.is_ideal())
            .map(|(n, s)| (n.clone(), s.clone()))
            .collect(),
        seed: scenario.seed,
        run_time_s: started.elapsed().as_secs_f64(),
        observer_time_s: run.observer_time.as_secs_f64(),
        plant_step: h,
        sample_rate: scenario.sample_rate,
        decimate,
    };
    progress(1.0);
    Ok(Outcome {
        trace: run.trace,
        metrics,
    })
}

/// Why one sample of the observers failed.
enum StepError {
    Run(RunError),
    Bank(ShapeError),
}

impl From<RunError> for StepError {
    fn from(e: RunError) -> Self {
        StepError::Run(e)
    }
}

impl<'a> Run<'a> {
    /// Check sample `k`, step the observers on it and check their estimates, in the order
    /// a value is used: states, outputs, signals, inputs, estimates, true sizes.
    fn sample(
        &mut self,
        k: usize,
        s: &SampleRow<'_>,
        banks: &mut [VariantBank],
        state_names: &[String],
        model: &Model,
        dt: f64,
    ) -> Result<(), StepError> {
        let t = s.t;
        self.finite(t, s.x, |i| format!("state {}", state_names[i]))?;
        self.finite(t, s.y, |i| format!("output {}", model.outputs[i]))?;
        self.finite(t, s.rho, |i| format!("signal {}", model.signals[i].name))?;
        self.finite(t, s.u, |i| format!("input {}", model.inputs[i].name))?;
        // Each row holds what the observer has *available* at t_k: after the start its
        // initial state, later the estimate of t_{k-3}, which the interpolation needs y(t_k)
        // for.
        let clock = Instant::now();
        for (b, out) in banks.iter_mut().zip(&mut self.estimates) {
            if k == 0 {
                b.bank
                    .restart(t, s.y, s.u, s.rho, s.xm)
                    .map_err(StepError::Bank)?;
                out.fill(Estimate::default());
            } else {
                b.bank
                    .step(s.y, s.u, s.rho, dt, out)
                    .map_err(StepError::Bank)?;
            }
        }
        self.observer_time += clock.elapsed();
        self.estimates_finite(t)?;
        self.finite(t, s.sizes, |i| {
            format!("the true size of {}", model.faults[i].name)
        })?;
        Ok(())
    }

    /// Give sample `s` with the current estimates to `recorder`.
    fn record(&mut self, s: &SampleRow<'_>, recorder: &mut dyn Recorder) -> Result<(), RunError> {
        self.flat.clear();
        self.flat.extend(self.estimates.iter().flatten());
        let sample = Sample {
            t: s.t,
            x: s.x,
            y: s.y,
            u: s.up,
            truth: s.sizes,
            estimates: &self.flat,
        };
        recorder.sample(&sample).map_err(RunError::Record)
    }

    /// `plant`: the plant's model, whose states and inputs the trace records.
    fn new(
        scenario: &'a Scenario,
        model: &Model,
        plant: &Model,
        banks: &[VariantBank],
        kept: usize,
    ) -> Self {
        let trace = Trace {
            states: plant.states.iter().map(|s| s.name.clone()).collect(),
            outputs: model.outputs.clone(),
            inputs: plant.inputs.iter().map(|s| s.name.clone()).collect(),
            faults: model.faults.iter().map(|f| f.name.clone()).collect(),
            truth: vec![Vec::with_capacity(kept); model.faults.len()],
            t: Vec::with_capacity(kept),
            observers: banks
                .iter()
                .flat_map(|b| {
                    (0..b.bank.shape().observers)
                        .map(|i| ObserverTrace::new(b.bank.fault(i).unwrap_or(""), b.variant))
                })
                .collect(),
            alarms: scenario.detection.is_some(),
        };
        Run {
            scenario,
            flat: Vec::with_capacity(trace.observers.len()),
            trace,
            estimates: banks
                .iter()
                .map(|b| vec![Estimate::default(); b.bank.shape().observers])
                .collect(),
            observer_time: std::time::Duration::ZERO,
        }
    }

    /// Every value of `values` is finite; else the error naming `name(i)` and `t`.
    fn finite(
        &self,
        t: f64,
        values: &[f64],
        name: impl Fn(usize) -> String,
    ) -> Result<(), RunError> {
        match values.iter().position(|v| !v.is_finite()) {
            None => Ok(()),
            Some(i) => Err(RunError::NonFinite {
                file: self.scenario.file.clone(),
                t,
                what: name(i),
                value: values[i],
            }),
        }
    }

    fn estimates_finite(&self, t: f64) -> Result<(), RunError> {
        match non_finite_estimate(self.estimates.iter().flatten(), &self.trace.observers) {
            None => Ok(()),
            Some((what, value)) => Err(RunError::NonFinite {
                file: self.scenario.file.clone(),
                t,
                what,
                value,
            }),
        }
    }

    fn keep(&mut self, t: f64, sizes: &[f64]) {
        for (tr, e) in self
            .trace
            .observers
            .iter_mut()
            .zip(self.estimates.iter().flatten())
        {
            tr.record(e);
            if self.trace.alarms {
                tr.alarm.push(e.alarm);
            }
        }
        for (row, s) in self.trace.truth.iter_mut().zip(sizes) {
            row.push(*s);
        }
        self.trace.t.push(t);
    }
}

fn name_error(s: &Scenario, path: String, message: String) -> RunError {
    RunError::Name {
        file: s.file.clone(),
        path,
        message,
    }
}

/// The model's states at every sample of `s`'s closed loop (no observers), with `kick` on
/// what its controller reads.
///
/// # Errors
/// The plant, the sensors or the controller cannot be built.
pub fn model_path(
    s: &Scenario,
    model: &Model,
    kick: Option<crate::run::closed_loop::Kick>,
) -> Result<Vec<Vec<f64>>, RunError> {
    let mut cl = closed_loop(s, model, 1.0 / s.sample_rate)?;
    cl.kick = kick;
    Ok(cl.model_path())
}

/// Plant, sensors and controller of `s`, at their initial state.
fn closed_loop(s: &Scenario, model: &Model, dt: f64) -> Result<ClosedLoop, RunError> {
    let rig = build_rig(s, model)?;
    let controller = s
        .controller
        .build(model, dt)
        .map_err(|source| RunError::Controller {
            file: s.file.clone(),
            source,
        })?;
    let sensors = build_sensors(s, model, dt)?;
    let (x, xm) = rig
        .initial_states(s, model)
        .map_err(|source| RunError::Plant {
            file: s.file.clone(),
            source,
        })?;
    let pm = &rig.plant_model;
    let peaks = PlantSummary::new(
        pm.states.iter().map(|s| s.name.as_str()),
        pm.inputs.iter().map(|s| s.name.as_str()),
    );
    let row = Row::new(
        pm.n(),
        model.p(),
        model.signals.len(),
        model.inputs.len(),
        pm.inputs.len(),
        model.n(),
        model.faults.len(),
    );
    Ok(ClosedLoop {
        kick: None,
        sub: ((dt / s.plant_step).round() as usize).max(1),
        samples: (s.duration * s.sample_rate).round() as usize,
        rig,
        controller,
        sensors,
        true_outputs: match s.controller_inputs {
            crate::run::scenario::ControllerInputs::True => vec![0.0; model.p()],
            crate::run::scenario::ControllerInputs::Measured => Vec::new(),
        },
        peaks,
        dt,
        x,
        xm,
        row,
    })
}

/// Every observer of `banks` gets its fault's alarm, where the scenario has detection:
/// every name of `$.detection.thresholds` a fault of the model, every observed fault a
/// threshold > 0.
fn set_alarms(s: &Scenario, model: &Model, banks: &mut [VariantBank]) -> Result<(), RunError> {
    let Some(d) = &s.detection else {
        return Ok(());
    };
    let faults = || model.faults.iter().map(|f| f.name.as_str());
    if let Some(name) = d.thresholds.keys().find(|n| !faults().any(|f| f == *n)) {
        let hint = lda_synth::model::suggestion(name, faults());
        return Err(name_error(
            s,
            format!("$.detection.thresholds.{name}"),
            format!("`{name}` is not a fault of the model{hint}"),
        ));
    }
    for b in banks {
        for i in 0..b.bank.shape().observers {
            let alarm = alarm_of(s, d, b.bank.fault(i).unwrap_or(""))?;
            b.bank
                .set_alarm(i, alarm)
                .map_err(|source| RunError::Alarm {
                    file: s.file.clone(),
                    source,
                })?;
        }
    }
    Ok(())
}

/// The alarm of the observer of `fault`, or why it has none.
fn alarm_of(s: &Scenario, d: &Detection, fault: &str) -> Result<Alarm<f64>, RunError> {
    let refuse = |path: String, message: String| RunError::Threshold {
        file: s.file.clone(),
        path,
        fault: fault.to_string(),
        message,
    };
    let Some(alarm) = d.alarm(fault) else {
        let why = match d.false_alarm {
            Some(a) => format!(
                "; this run does not turn false_alarm = {a} into thresholds (give one here)"
            ),
            None => String::new(),
        };
        return Err(refuse(
            "$.detection.thresholds".into(),
            format!("no threshold for fault `{fault}`{why}"),
        ));
    };
    // The caller may have filled it: ∞ is allowed (no alarm), NaN and ≤ 0 are not.
    if alarm.threshold.is_nan() || alarm.threshold <= 0.0 {
        return Err(refuse(
            format!("$.detection.thresholds.{fault}"),
            format!(
                "the threshold of fault `{fault}` is {}; it must be > 0 (∞: no alarm)",
                alarm.threshold
            ),
        ));
    }
    Ok(alarm)
}

fn build_rig(s: &Scenario, model: &Model) -> Result<Rig, RunError> {
    let other = match &s.plant.model {
        None => None,
        Some(path) => Some(
            Model::from_file(path).map_err(|source| RunError::PlantModel {
                scenario: s.file.clone(),
                source,
            })?,
        ),
    };
    Rig::new(s, model, other).map_err(|source| RunError::Plant {
        file: s.file.clone(),
        source,
    })
}

fn build_sensors(s: &Scenario, model: &Model, dt: f64) -> Result<Sensors, RunError> {
    for name in s.sensors.keys() {
        if !model.outputs.contains(name) {
            let hint = lda_synth::model::suggestion(name, model.outputs.iter().map(String::as_str));
            return Err(name_error(
                s,
                format!("$.sensors.{name}"),
                format!("`{name}` is not an output of the model{hint}"),
            ));
        }
    }
    let each: Vec<Sensor> = model
        .outputs
        .iter()
        .map(|o| s.sensors.get(o).cloned().unwrap_or_default())
        .collect();
    Ok(Sensors::new(&each, dt, s.seed))
}

fn metrics_of(s: &Scenario, tr: &Trace) -> IndexMap<String, IndexMap<String, FaultMetrics>> {
    let windows = |name: &str| -> Vec<Window> {
        s.faults
            .iter()
            .filter(|f| f.fault == name)
            .map(|f| Window {
                start: f.start,
                end: f.end,
            })
            .collect()
    };
    let mut out = IndexMap::new();
    for &v in &s.variants {
        // Each observer of the variant with the row of its fault's true size.
        let runs: Vec<(&ObserverTrace, usize)> = tr
            .observers
            .iter()
            .filter(|o| o.variant == v)
            .filter_map(|o| Some((o, tr.faults.iter().position(|f| *f == o.fault)?)))
            .collect();
        let traces: Vec<FaultTrace> = runs
            .iter()
            .map(|&(o, j)| FaultTrace {
                name: &o.fault,
                windows: windows(&o.fault),
                truth: &tr.truth[j],
                estimate: &o.size,
                excited: &o.excited,
            })
            .collect();
        let m = fault_metrics(&tr.t, &traces, &MetricOptions::default());
        let per: IndexMap<String, FaultMetrics> = runs
            .iter()
            .zip(&traces)
            .zip(m)
            .map(|((&(o, _), ft), mut m)| {
                m.detection = detection_of(s, tr, o, &ft.windows);
                (o.fault.clone(), m)
            })
            .collect();
        out.insert(v.name().to_string(), per);
    }
    out
}

/// The detection metrics of observer `o`, where the run decided alarms.
fn detection_of(
    s: &Scenario,
    tr: &Trace,
    o: &ObserverTrace,
    windows: &[Window],
) -> Option<crate::assess::metrics::DetectionMetrics> {
    let d = s.detection.as_ref().filter(|_| tr.alarms)?;
    // Every observed fault had a threshold when the run started (`set_alarms`).
    let alarm = d.alarm(&o.fault).unwrap_or_else(Alarm::off);
    Some(detection_metrics(&tr.t, windows, &o.alarm, alarm))
}

/// The first size estimate, d̂ or residual of `estimates` (one per observer of
/// `observers`) that is not finite, named (`the exact d1 observer's residual`), and its value.
pub(crate) fn non_finite_estimate<'a>(
    estimates: impl Iterator<Item = &'a Estimate<f64>>,
    observers: &[ObserverTrace],
) -> Option<(String, f64)> {
    const WHAT: [&str; 3] = ["size estimate", "additive estimate d̂", "residual"];
    for (e, o) in estimates.zip(observers) {
        let values = [e.size, e.additive, e.residual];
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            let what = format!("the {} {} observer's {}", o.variant, o.fault, WHAT[i]);
            return Some((what, values[i]));
        }
    }
    None
}
