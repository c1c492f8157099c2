//! One scenario run: plant, sampled sensors, digital controller and observers, step by step.
//!
//! At each sample $t_k = k/f_s$: the sensors measure y, the controller computes u (held
//! until $t_{k+1}$), every observer advances from $t_{k-1}$ to $t_k$ and estimates, and the
//! plant integrates to $t_{k+1}$ by RK4 with the scenario's plant step (rounded so that a
//! whole number of steps fills the sample interval).

use crate::bank::ObserverBank;
use crate::controller::{ControllerError, Servo};
use crate::metrics::{fault_metrics, FaultMetrics, FaultTrace, MetricOptions, Window};
use crate::observer::{Estimate, ObserverError, RuntimeObserver, Sample, Variant};
use crate::plant::{FaultInjection, Plant, PlantError};
use crate::scenario::Scenario;
use crate::sensors::Sensors;
use indexmap::IndexMap;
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

/// The estimates of one observer over a run.
#[derive(Debug, Clone, Default)]
pub struct ObserverTrace {
    /// Fault name.
    pub fault: String,
    /// Variant.
    pub variant: String,
    /// Physical size estimate.
    pub size: Vec<f64>,
    /// Additive estimate d̂.
    pub additive: Vec<f64>,
    /// Residual.
    pub residual: Vec<f64>,
    /// Excited flag.
    pub excited: Vec<bool>,
}

/// Everything recorded at the samples.
#[derive(Debug, Clone, Default)]
pub struct Trace {
    /// Sample times.
    pub t: Vec<f64>,
    /// State names.
    pub states: Vec<String>,
    /// States, one row per sample.
    pub x: Vec<Vec<f64>>,
    /// Output names.
    pub outputs: Vec<String>,
    /// Measured outputs, one row per sample.
    pub y: Vec<Vec<f64>>,
    /// Controller output u.
    pub u: Vec<f64>,
    /// Fault names (model order).
    pub faults: Vec<String>,
    /// True physical size of each fault, one row per fault.
    pub truth: Vec<Vec<f64>>,
    /// One trace per observer run.
    pub observers: Vec<ObserverTrace>,
}

/// Peak values of the plant, for plausibility.
#[derive(Debug, Clone, Serialize)]
pub struct PlantSummary {
    /// max |I| (A).
    pub peak_current: f64,
    /// max |k_u·u| (V), the amplifier output.
    pub peak_voltage: f64,
    /// max |u| (V), the amplifier input.
    pub peak_u: f64,
    /// RMS of q₂_ref − a_g after the first second (rad).
    pub tracking_rms: f64,
    /// max |q₂_ref − a_g| after the first second (rad).
    pub tracking_max: f64,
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

/// The generic runtime observers of `design` for the scenario's variants, one bank each.
pub fn runtime_banks(
    scenario: &Scenario,
    design: &Design,
) -> Result<Vec<Box<dyn ObserverBank>>, RunError> {
    Ok(build_observers(scenario, design)?
        .into_iter()
        .map(|o| Box::new(o) as Box<dyn ObserverBank>)
        .collect())
}

/// Run `scenario` on `model` with the observer `banks` (none: plant and controller only).
pub fn run_with(
    scenario: &Scenario,
    model: &Model,
    banks: &mut [Box<dyn ObserverBank>],
    progress: &mut dyn FnMut(f64),
) -> Result<Outcome, RunError> {
    let started = Instant::now();
    let file = scenario.file.clone();
    let plant = build_plant(scenario, model)?;
    let mut servo =
        Servo::new(model, &scenario.controller).map_err(|source| RunError::Controller {
            file: file.clone(),
            source,
        })?;
    let mut sensors = build_sensors(scenario, model)?;
    let labels: Vec<Vec<(String, Variant)>> = banks.iter().map(|b| b.labels()).collect();
    let mut estimates: Vec<Vec<Estimate>> = labels
        .iter()
        .map(|l| vec![Estimate::default(); l.len()])
        .collect();
    let mut observer_time = std::time::Duration::ZERO;
    let dt = 1.0 / scenario.sample_rate;
    let sub = ((dt / scenario.plant_step).round() as usize).max(1);
    let h = dt / sub as f64;
    let samples = (scenario.duration * scenario.sample_rate).round() as usize;
    let mut x = initial_state(scenario, model)?;
    let (p, nf) = (model.p(), model.faults.len());
    let mut trace = Trace {
        states: model.states.iter().map(|s| s.name.clone()).collect(),
        outputs: model.outputs.clone(),
        faults: model.faults.iter().map(|f| f.name.clone()).collect(),
        truth: vec![Vec::with_capacity(samples + 1); nf],
        observers: labels
            .iter()
            .flatten()
            .map(|(fault, v)| ObserverTrace {
                fault: fault.clone(),
                variant: variant_name(*v).into(),
                ..Default::default()
            })
            .collect(),
        ..Default::default()
    };
    let (mut y, mut rho, mut sizes) = (vec![0.0; p], vec![0.0; model.signals.len()], vec![0.0; nf]);
    for k in 0..=samples {
        let t = k as f64 * dt;
        plant.outputs(&x, &mut y);
        sensors.measure(&mut y);
        plant.signals_at(t, &mut rho);
        let u = servo.control(t, &y, &rho);
        let sample = Sample {
            t,
            y: y.clone(),
            u: vec![u],
            signals: rho.clone(),
        };
        // Each row holds what the observer has *available* at t_k: after init its initial
        // state, later the estimate of t_{k-1}, which the interpolation needs y(t_k) for.
        let clock = Instant::now();
        for (b, out) in banks.iter_mut().zip(&mut estimates) {
            if k == 0 {
                b.init(&sample, &x);
                out.fill(Estimate::default());
            } else {
                b.step(&sample, out);
            }
        }
        observer_time += clock.elapsed();
        for (tr, e) in trace.observers.iter_mut().zip(estimates.iter().flatten()) {
            record(tr, e);
        }
        plant.fault_sizes(t, &mut sizes);
        for (row, s) in trace.truth.iter_mut().zip(&sizes) {
            row.push(*s);
        }
        trace.t.push(t);
        trace.x.push(x.clone());
        trace.y.push(y.clone());
        trace.u.push(u);
        if k < samples {
            for i in 0..sub {
                plant.rk4_step(t + i as f64 * h, &mut x, &[u], h);
            }
        }
        if k % 1000 == 0 {
            progress(k as f64 / samples.max(1) as f64);
        }
    }
    let summary = plant_summary(scenario, model, &trace);
    let metrics = ScenarioMetrics {
        scenario: scenario.name.clone(),
        variants: metrics_of(scenario, &trace),
        plant: summary,
        run_time_s: started.elapsed().as_secs_f64(),
        observer_time_s: observer_time.as_secs_f64(),
        plant_step: h,
        sample_rate: scenario.sample_rate,
    };
    progress(1.0);
    Ok(Outcome { trace, metrics })
}

/// Append one estimate.
fn record(tr: &mut ObserverTrace, e: &Estimate) {
    tr.size.push(e.size);
    tr.additive.push(e.additive);
    tr.residual.push(e.residual);
    tr.excited.push(e.excited);
}

/// The name of a variant in files.
pub fn variant_name(v: Variant) -> &'static str {
    match v {
        Variant::Exact => "exact",
        Variant::Frozen => "frozen",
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

fn build_observers(s: &Scenario, design: &Design) -> Result<Vec<RuntimeObserver>, RunError> {
    let mut out = Vec::new();
    for &v in &s.variants {
        for i in 0..design.observers.len() {
            out.push(RuntimeObserver::new(design, i, v, s.observer_substeps)?);
        }
    }
    Ok(out)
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

fn plant_summary(s: &Scenario, model: &Model, tr: &Trace) -> PlantSummary {
    let idx = |n: &str| model.states.iter().position(|st| st.name == n);
    let k_u = model
        .parameters
        .iter()
        .find(|q| q.name == "k_u")
        .map_or(1.0, |q| q.value);
    let peak =
        |f: &dyn Fn(usize) -> f64| (0..tr.t.len()).map(f).fold(0.0f64, |a, v| a.max(v.abs()));
    let current = idx("I").map_or(f64::NAN, |i| peak(&|k| tr.x[k][i]));
    let peak_u = peak(&|k| tr.u[k]);
    let reference = lda_synth::expr::Expr::parse(&s.controller.reference).ok();
    let errs: Vec<f64> = match (reference, idx("a_g")) {
        (Some(r), Some(i)) => (0..tr.t.len())
            .filter(|&k| tr.t[k] >= 1.0)
            .map(|k| {
                r.eval(&|n| (n == "t").then_some(tr.t[k]))
                    .unwrap_or(f64::NAN)
                    - tr.x[k][i]
            })
            .collect(),
        _ => Vec::new(),
    };
    let rms = (errs.iter().map(|e| e * e).sum::<f64>() / errs.len().max(1) as f64).sqrt();
    PlantSummary {
        peak_current: current,
        peak_voltage: peak_u * k_u,
        peak_u,
        tracking_rms: rms,
        tracking_max: errs.iter().fold(0.0f64, |a, e| a.max(e.abs())),
    }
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
        let vname = variant_name(v);
        let runs: Vec<&ObserverTrace> =
            tr.observers.iter().filter(|o| o.variant == vname).collect();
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
