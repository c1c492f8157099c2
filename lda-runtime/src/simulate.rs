//! One scenario run: plant, sampled sensors, digital controller and observers, step by step.
//!
//! At each sample $t_k = k/f_s$: the sensors measure y, the controller computes u (held
//! until $t_{k+1}$), every observer advances from $t_{k-1}$ to $t_k$ and estimates, and the
//! plant integrates to $t_{k+1}$ by RK4 with the scenario's plant step (rounded so that a
//! whole number of steps fills the sample interval).

use crate::bank::VariantBank;
use crate::controller::{ControllerError, PlantSummary};
use crate::metrics::{fault_metrics, FaultMetrics, FaultTrace, MetricOptions, Window};
use crate::observer::{ObserverError, RuntimeBank};
use crate::plant::{FaultInjection, Plant, PlantError};
use crate::scenario::Scenario;
use crate::sensors::Sensors;
use crate::trace::{ObserverTrace, Trace};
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

/// Run `scenario` on `model` with the observer `banks` (none: plant and controller only).
pub fn run_with(
    scenario: &Scenario,
    model: &Model,
    banks: &mut [VariantBank],
    progress: &mut dyn FnMut(f64),
) -> Result<Outcome, RunError> {
    let started = Instant::now();
    let file = scenario.file.clone();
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
    let mut estimates: Vec<Vec<Estimate<f64>>> = banks
        .iter()
        .map(|b| vec![Estimate::default(); b.bank.shape().observers])
        .collect();
    let mut observer_time = std::time::Duration::ZERO;
    let dt = 1.0 / scenario.sample_rate;
    let sub = ((dt / scenario.plant_step).round() as usize).max(1);
    let h = dt / sub as f64;
    let samples = (scenario.duration * scenario.sample_rate).round() as usize;
    let mut x = initial_state(scenario, model)?;
    let (p, m, nf) = (model.p(), model.inputs.len(), model.faults.len());
    let mut trace = Trace {
        states: model.states.iter().map(|s| s.name.clone()).collect(),
        outputs: model.outputs.clone(),
        inputs: model.inputs.iter().map(|s| s.name.clone()).collect(),
        faults: model.faults.iter().map(|f| f.name.clone()).collect(),
        truth: vec![Vec::with_capacity(samples + 1); nf],
        observers: banks
            .iter()
            .flat_map(|b| {
                (0..b.bank.shape().observers)
                    .map(|i| ObserverTrace::new(b.bank.fault(i).unwrap_or(""), b.variant))
            })
            .collect(),
        ..Default::default()
    };
    let (mut y, mut rho, mut sizes) = (vec![0.0; p], vec![0.0; model.signals.len()], vec![0.0; nf]);
    let mut u = vec![0.0; m];
    for k in 0..=samples {
        let t = k as f64 * dt;
        plant.outputs(&x, &mut y);
        sensors.measure(&mut y);
        plant.signals_at(t, &mut rho);
        controller.control(t, &y, &rho, &mut u);
        // Each row holds what the observer has *available* at t_k: after the start its
        // initial state, later the estimate of t_{k-3}, which the interpolation needs y(t_k)
        // for.
        let clock = Instant::now();
        for (b, out) in banks.iter_mut().zip(&mut estimates) {
            if k == 0 {
                b.bank.restart(t, &y, &u, &rho, &x).map_err(bank_error)?;
                out.fill(Estimate::default());
            } else {
                b.bank.step(&y, &u, &rho, dt, out).map_err(bank_error)?;
            }
        }
        observer_time += clock.elapsed();
        for (tr, e) in trace.observers.iter_mut().zip(estimates.iter().flatten()) {
            tr.record(e);
        }
        plant.fault_sizes(t, &mut sizes);
        for (row, s) in trace.truth.iter_mut().zip(&sizes) {
            row.push(*s);
        }
        trace.t.push(t);
        trace.x.push(x.clone());
        trace.y.push(y.clone());
        trace.u.push(u.clone());
        if k < samples {
            for i in 0..sub {
                plant.rk4_step(t + i as f64 * h, &mut x, &u, h);
            }
        }
        if k % 1000 == 0 {
            progress(k as f64 / samples.max(1) as f64);
        }
    }
    let metrics = ScenarioMetrics {
        scenario: scenario.name.clone(),
        variants: metrics_of(scenario, &trace),
        plant: controller.summary(&trace),
        run_time_s: started.elapsed().as_secs_f64(),
        observer_time_s: observer_time.as_secs_f64(),
        plant_step: h,
        sample_rate: scenario.sample_rate,
    };
    progress(1.0);
    Ok(Outcome { trace, metrics })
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
