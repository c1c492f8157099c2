//! One scenario run: plant, sampled sensors, digital controller and observers, step by step.
//!
//! At each sample $t_k = k/f_s$: the sensors measure y, the controller computes u (held
//! until $t_{k+1}$), every observer advances from $t_{k-1}$ to $t_k$ and estimates, and the
//! plant integrates to $t_{k+1}$ by RK4 with the scenario's plant step (rounded so that a
//! whole number of steps fills the sample interval).

use crate::bank::VariantBank;
use crate::budget::{BudgetError, Cost, Limits};
use crate::controller::{ControllerError, PlantSummary};
use crate::metrics::{fault_metrics, FaultMetrics, FaultTrace, MetricOptions, Window};
use crate::observer::{ObserverError, RuntimeBank};
use crate::plant::{FaultInjection, Plant, PlantError};
use crate::scenario::Scenario;
use crate::sensors::Sensors;
use crate::trace::{ObserverTrace, Recorder, Sample, Trace};
use indexmap::IndexMap;
use lda_kernel::{Estimate, ShapeError};
use lda_synth::design::Design;
use lda_synth::Model;
use serde::Serialize;
use std::time::Instant;

/// Why a run could not start.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The plant could not be built.
    #[error("{file}: {source}")]
    Plant {
        /// Scenario file.
        file: String,
        /// Cause.
        source: PlantError,
    },
    /// An observer could not be compiled.
    #[error(transparent)]
    Observer(#[from] ObserverError),
    /// The controller does not fit the model.
    #[error("{file}: $.controller: {source}")]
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
    /// Plant peaks.
    pub plant: PlantSummary,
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
    let plant = build_plant(scenario, model)?;
    let mut controller =
        scenario
            .controller
            .build(model)
            .map_err(|source| RunError::Controller {
                file: file.clone(),
                source,
            })?;
    let mut sensors = build_sensors(scenario, model)?;
    let bank_error = |source| RunError::Bank {
        file: file.clone(),
        source,
    };
    let dt = 1.0 / scenario.sample_rate;
    let sub = ((dt / scenario.plant_step).round() as usize).max(1);
    let h = dt / sub as f64;
    let samples = (scenario.duration * scenario.sample_rate).round() as usize;
    let mut x = initial_state(scenario, model)?;
    let mut run = Run::new(scenario, model, banks, samples / decimate + 1);
    let mut recorder = options.recorder;
    if let Some(r) = recorder.as_mut() {
        r.start(&run.trace).map_err(RunError::Record)?;
    }
    let (p, m, nf) = (model.p(), model.inputs.len(), model.faults.len());
    let (mut y, mut rho, mut sizes) = (vec![0.0; p], vec![0.0; model.signals.len()], vec![0.0; nf]);
    let mut u = vec![0.0; m];
    for k in 0..=samples {
        let t = k as f64 * dt;
        run.finite(t, &x, |i| format!("state {}", model.states[i].name))?;
        plant.outputs(&x, &mut y);
        sensors.measure(&mut y);
        run.finite(t, &y, |i| format!("output {}", model.outputs[i]))?;
        plant.signals_at(t, &mut rho);
        run.finite(t, &rho, |i| format!("signal {}", model.signals[i].name))?;
        controller.control(t, &y, &rho, &mut u);
        run.finite(t, &u, |i| format!("input {}", model.inputs[i].name))?;
        controller.observe(t, &x, &u);
        // Each row holds what the observer has *available* at t_k: after the start its
        // initial state, later the estimate of t_{k-3}, which the interpolation needs y(t_k)
        // for.
        let clock = Instant::now();
        for (b, out) in banks.iter_mut().zip(&mut run.estimates) {
            if k == 0 {
                b.bank.restart(t, &y, &u, &rho, &x).map_err(bank_error)?;
                out.fill(Estimate::default());
            } else {
                b.bank.step(&y, &u, &rho, dt, out).map_err(bank_error)?;
            }
        }
        run.observer_time += clock.elapsed();
        run.estimates_finite(t)?;
        plant.fault_sizes(t, &mut sizes);
        run.finite(t, &sizes, |i| {
            format!("the true size of {}", model.faults[i].name)
        })?;
        if k % decimate == 0 {
            run.keep(t, &sizes);
            if let Some(r) = recorder.as_mut() {
                run.flat.clear();
                run.flat.extend(run.estimates.iter().flatten());
                let sample = Sample {
                    t,
                    x: &x,
                    y: &y,
                    u: &u,
                    truth: &sizes,
                    estimates: &run.flat,
                };
                r.sample(&sample).map_err(RunError::Record)?;
            }
        }
        if k < samples {
            for i in 0..sub {
                plant.rk4_step(t + i as f64 * h, &mut x, &u, h);
            }
        }
        if k % 1000 == 0 && !(options.progress)(k as f64 / samples.max(1) as f64) {
            return Err(RunError::Stopped);
        }
    }
    if let Some(r) = recorder.as_mut() {
        r.finish().map_err(RunError::Record)?;
    }
    let metrics = ScenarioMetrics {
        scenario: scenario.name.clone(),
        variants: metrics_of(scenario, &run.trace),
        plant: controller.summary(),
        run_time_s: started.elapsed().as_secs_f64(),
        observer_time_s: run.observer_time.as_secs_f64(),
        plant_step: h,
        sample_rate: scenario.sample_rate,
        decimate,
    };
    (options.progress)(1.0);
    Ok(Outcome {
        trace: run.trace,
        metrics,
    })
}

impl<'a> Run<'a> {
    fn new(scenario: &'a Scenario, model: &Model, banks: &[VariantBank], kept: usize) -> Self {
        let trace = Trace {
            states: model.states.iter().map(|s| s.name.clone()).collect(),
            outputs: model.outputs.clone(),
            inputs: model.inputs.iter().map(|s| s.name.clone()).collect(),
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
        let all = self.estimates.iter().flatten().zip(&self.trace.observers);
        for (e, o) in all {
            let values = [e.size, e.additive, e.residual];
            self.finite(t, &values, |i| {
                let what = ["size estimate", "additive estimate d̂", "residual"][i];
                format!("the {} {} observer's {what}", o.variant, o.fault)
            })?;
        }
        Ok(())
    }

    fn keep(&mut self, t: f64, sizes: &[f64]) {
        for (tr, e) in self
            .trace
            .observers
            .iter_mut()
            .zip(self.estimates.iter().flatten())
        {
            tr.record(e);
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

fn build_plant(s: &Scenario, model: &Model) -> Result<Plant, RunError> {
    let mut faults = Vec::new();
    for (i, f) in s.faults.iter().enumerate() {
        let Some(idx) = model.faults.iter().position(|m| m.name == f.fault) else {
            let hint = lda_synth::model::suggestion(
                &f.fault,
                model.faults.iter().map(|m| m.name.as_str()),
            );
            return Err(name_error(
                s,
                format!("$.faults[{i}].fault"),
                format!("unknown fault `{}`{hint}", f.fault),
            ));
        };
        faults.push(FaultInjection {
            fault: idx,
            start: f.start,
            end: f.end,
            size: f.size.clone(),
        });
    }
    Plant::new(model, &s.signals, faults).map_err(|source| RunError::Plant {
        file: s.file.clone(),
        source,
    })
}

fn build_sensors(s: &Scenario, model: &Model) -> Result<Sensors, RunError> {
    for name in s.sensors.keys() {
        if !model.outputs.contains(name) {
            return Err(name_error(
                s,
                format!("$.sensors.{name}"),
                format!("`{name}` is not an output of the model"),
            ));
        }
    }
    let each = model
        .outputs
        .iter()
        .map(|o| s.sensors.get(o).copied().unwrap_or_default())
        .collect();
    Ok(Sensors::new(each, 1))
}

fn initial_state(s: &Scenario, model: &Model) -> Result<Vec<f64>, RunError> {
    let mut x: Vec<f64> = model.states.iter().map(|v| v.value).collect();
    for (name, v) in &s.initial_state {
        let Some(i) = model.states.iter().position(|st| &st.name == name) else {
            return Err(name_error(
                s,
                format!("$.initial_state.{name}"),
                format!("`{name}` is not a state of the model"),
            ));
        };
        x[i] = *v;
    }
    Ok(x)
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
        let vname = v.name();
        let runs: Vec<&ObserverTrace> = tr.observers.iter().filter(|o| o.variant == v).collect();
        let traces: Vec<FaultTrace> = runs
            .iter()
            .filter_map(|o| {
                let j = tr.faults.iter().position(|f| *f == o.fault)?;
                Some(FaultTrace {
                    name: &o.fault,
                    windows: windows(&o.fault),
                    truth: &tr.truth[j],
                    estimate: &o.size,
                    excited: &o.excited,
                })
            })
            .collect();
        let m = fault_metrics(&tr.t, &traces, &MetricOptions::default());
        let per: IndexMap<String, FaultMetrics> = traces
            .iter()
            .zip(m)
            .map(|(t, m)| (t.name.to_string(), m))
            .collect();
        out.insert(vname.to_string(), per);
    }
    out
}
