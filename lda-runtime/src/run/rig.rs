//! The test rig of a run: which plant is simulated, and how it is wired to the observers'
//! model by name.
//!
//! The observers and the controller always use the scenario's `model`. The plant is that
//! model unless the scenario's `plant` says otherwise: other `parameters` (a plant 10 %
//! stiffer than the model), or another `model` file (unmodelled dynamics), or both. The
//! plant's outputs, inputs, signals and faults are then matched to the model's by name:
//! every output and input of the model must be one of the plant, the faults injected must be
//! the plant's (a fault the observers' model lacks is allowed: it is unmodelled), and the
//! observers start from the plant's initial state mapped onto the model's states (a model
//! state the plant lacks keeps its value from the scenario or the model file).
//!
//! What differs is reported ([`Mismatch`]), so a run with a mismatched plant says so.

use crate::eval::{compile, Program, Slots};
use crate::run::scenario::Scenario;
use crate::sim::plant::{FaultInjection, Plant, PlantError};
use lda_synth::Model;
use serde::Serialize;

/// Why the rig cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RigError {
    /// A name of the scenario does not fit the plant or the model.
    #[error("{path}: {message}")]
    Name {
        /// JSON path in the scenario.
        path: String,
        /// What is wrong.
        message: String,
    },
    /// The plant could not be built.
    #[error(transparent)]
    Plant(#[from] PlantError),
}

/// One parameter whose plant value is not the model's.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ParameterChange {
    /// The parameter.
    pub name: String,
    /// Its value in the observers' model.
    pub model: f64,
    /// Its value in the plant.
    pub plant: f64,
    /// (plant − model)/|model| (infinite for a zero model value).
    pub relative: f64,
}

/// How the simulated plant differs from the observers' model.
#[derive(Debug, Clone, Serialize, PartialEq, Default)]
pub struct Mismatch {
    /// The plant's model file, where it is another one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub plant_model: Option<String>,
    /// Parameters of both with other values in the plant.
    pub parameters: Vec<ParameterChange>,
    /// States of the plant the model does not have.
    pub unmodelled_states: Vec<String>,
    /// Faults injected into the plant that the model does not have.
    pub unmodelled_faults: Vec<String>,
}

impl Mismatch {
    /// Whether the plant is the model.
    pub fn is_none(&self) -> bool {
        *self == Mismatch::default()
    }

    /// One sentence for people, empty when the plant is the model.
    pub fn describe(&self) -> String {
        if self.is_none() {
            return String::new();
        }
        let mut parts = Vec::new();
        if let Some(f) = &self.plant_model {
            parts.push(format!("the plant is another model ({f})"));
        }
        for c in &self.parameters {
            parts.push(format!(
                "{} = {} in the plant, {} in the model ({:+.1} %)",
                c.name,
                c.plant,
                c.model,
                100.0 * c.relative
            ));
        }
        if !self.unmodelled_states.is_empty() {
            parts.push(format!(
                "unmodelled states {}",
                self.unmodelled_states.join(", ")
            ));
        }
        if !self.unmodelled_faults.is_empty() {
            parts.push(format!(
                "unmodelled faults {}",
                self.unmodelled_faults.join(", ")
            ));
        }
        format!(
            "PLANT–MODEL MISMATCH: {}; the estimates include its effect",
            parts.join("; ")
        )
    }
}

/// The plant and its wiring.
pub struct Rig {
    /// The simulated plant.
    pub plant: Plant,
    /// Its model (the observers' model with the scenario's parameters, or another file).
    pub plant_model: Model,
    /// What differs.
    pub mismatch: Mismatch,
    /// Plant output index of each model output.
    outputs: Vec<usize>,
    /// Model input index of each plant input.
    inputs: Vec<usize>,
    /// Plant state index of each model state (None: not in the plant).
    states: Vec<Option<usize>>,
    /// Plant fault index of each model fault (None: not in the plant).
    faults: Vec<Option<usize>>,
    /// The model's signals where the plant is another model (None: the plant is the model,
    /// its states, inputs and signals in the model's order).
    signals: Option<Vec<Program>>,
    y_plant: Vec<f64>,
    sizes: Vec<f64>,
}

fn name_error(path: impl Into<String>, message: String) -> RigError {
    RigError::Name {
        path: path.into(),
        message,
    }
}

impl Rig {
    /// The plant of `scenario` for the observers' `model`; `plant_file` is the plant's
    /// model, read by the caller where the scenario names one.
    ///
    /// # Errors
    /// A parameter, state, fault, output or input does not match.
    pub fn new(
        scenario: &Scenario,
        model: &Model,
        plant_file: Option<Model>,
    ) -> Result<Rig, RigError> {
        let other = plant_file.is_some();
        let mut pm = plant_file.unwrap_or_else(|| model.clone());
        for (name, v) in &scenario.plant.parameters {
            let Some(q) = pm.parameters.iter_mut().find(|q| &q.name == name) else {
                let hint = lda_synth::model::suggestion(
                    name,
                    pm.parameters.iter().map(|q| q.name.as_str()),
                );
                return Err(name_error(
                    format!("$.plant.parameters.{name}"),
                    format!("`{name}` is not a parameter of the plant's model{hint}"),
                ));
            };
            q.value = *v;
        }
        let index = |names: &[String], n: &str| names.iter().position(|m| m == n);
        let plant_outputs = &pm.outputs;
        let outputs = model
            .outputs
            .iter()
            .map(|o| {
                index(plant_outputs, o).ok_or_else(|| {
                    name_error(
                        "$.plant.model",
                        format!(
                            "the plant has no output `{o}`, which the observers' model measures"
                        ),
                    )
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        let model_inputs: Vec<String> = model.inputs.iter().map(|i| i.name.clone()).collect();
        let inputs = pm
            .inputs
            .iter()
            .map(|i| {
                index(&model_inputs, &i.name).ok_or_else(|| {
                    name_error("$.plant.model", format!("the plant's input `{}` is not an input of the observers' model, so no controller drives it", i.name))
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        let plant_states: Vec<String> = pm.states.iter().map(|s| s.name.clone()).collect();
        let states = model
            .states
            .iter()
            .map(|s| index(&plant_states, &s.name))
            .collect();
        let plant_faults: Vec<String> = pm.faults.iter().map(|f| f.name.clone()).collect();
        let faults = model
            .faults
            .iter()
            .map(|f| index(&plant_faults, &f.name))
            .collect();
        let plant = build_plant(scenario, model, &pm)?;
        let signals = other.then(|| model_signals(scenario, model)).transpose()?;
        let mismatch = mismatch(scenario, model, &pm, other);
        Ok(Rig {
            y_plant: vec![0.0; pm.p()],
            sizes: vec![0.0; pm.faults.len()],
            plant,
            plant_model: pm,
            mismatch,
            outputs,
            inputs,
            states,
            faults,
            signals,
        })
    }

    /// The outputs of the model from the plant's state at `t`: $Cx$ plus the sensor faults
    /// that are on ($y_j = C_j x + r_j s_j(t)$), before the sensors' own bias and noise.
    pub fn outputs(&mut self, t: f64, x: &[f64], y: &mut [f64]) {
        self.plant.outputs(x, &mut self.y_plant);
        if self.plant_model.faults.iter().any(|f| f.sensor.is_some()) {
            self.plant.additive_faults(t, x, &mut self.sizes);
            for (f, d) in self.plant_model.faults.iter().zip(&self.sizes) {
                if let Some(j) = f.sensor {
                    self.y_plant[j] += d;
                }
            }
        }
        if self.is_identity() {
            y.copy_from_slice(&self.y_plant[..y.len().min(self.y_plant.len())]);
            return;
        }
        for (v, &i) in y.iter_mut().zip(&self.outputs) {
            *v = self.y_plant[i];
        }
    }

    /// The model's signals at `t`.
    pub fn signals(&self, t: f64, rho: &mut [f64]) {
        match &self.signals {
            None => self.plant.signals_at(t, rho),
            Some(progs) => {
                for (r, p) in rho.iter_mut().zip(progs) {
                    *r = p.eval(&[t]);
                }
            }
        }
    }

    /// The plant's inputs from the controller's (model order).
    pub fn plant_inputs(&self, u: &[f64], out: &mut [f64]) {
        for (o, &j) in out.iter_mut().zip(&self.inputs) {
            *o = u[j];
        }
    }

    /// Whether the plant's inputs, states and signals are the model's, in order.
    pub fn is_identity(&self) -> bool {
        self.signals.is_none()
    }

    /// The model's states from the plant's; a state the plant lacks keeps its value in `xm`.
    pub fn model_states(&self, x: &[f64], xm: &mut [f64]) {
        for (v, i) in xm.iter_mut().zip(&self.states) {
            if let Some(i) = i {
                *v = x[*i];
            }
        }
    }

    /// The true fault sizes at `t`, in the model's order (0 for a fault the plant lacks).
    pub fn fault_sizes(&mut self, t: f64, out: &mut [f64]) {
        if self.is_identity() {
            return self.plant.fault_sizes(t, out);
        }
        self.plant.fault_sizes(t, &mut self.sizes);
        for (o, i) in out.iter_mut().zip(&self.faults) {
            *o = i.map_or(0.0, |i| self.sizes[i]);
        }
    }

    /// The initial states: the plant's (from its model file and the scenario) and the
    /// model's (from the plant's where it has them, else the scenario or the model file).
    ///
    /// # Errors
    /// A name of `initial_state` is a state of neither.
    pub fn initial_states(
        &self,
        s: &Scenario,
        model: &Model,
    ) -> Result<(Vec<f64>, Vec<f64>), RigError> {
        let mut x: Vec<f64> = self.plant_model.states.iter().map(|v| v.value).collect();
        let mut xm: Vec<f64> = model.states.iter().map(|v| v.value).collect();
        for (name, v) in &s.initial_state {
            let p = self
                .plant_model
                .states
                .iter()
                .position(|st| &st.name == name);
            let m = model.states.iter().position(|st| &st.name == name);
            if p.is_none() && m.is_none() {
                let known = self
                    .plant_model
                    .states
                    .iter()
                    .chain(&model.states)
                    .map(|s| s.name.as_str());
                let hint = lda_synth::model::suggestion(name, known);
                return Err(name_error(
                    format!("$.initial_state.{name}"),
                    format!("`{name}` is not a state of the model{hint}"),
                ));
            }
            if let Some(i) = p {
                x[i] = *v;
            }
            if let Some(i) = m {
                xm[i] = *v;
            }
        }
        self.model_states(&x, &mut xm);
        Ok((x, xm))
    }
}

/// The plant with the scenario's faults injected, by name in the plant's model.
fn build_plant(s: &Scenario, model: &Model, pm: &Model) -> Result<Plant, RigError> {
    let mut faults = Vec::new();
    for (i, f) in s.faults.iter().enumerate() {
        let Some(idx) = pm.faults.iter().position(|m| m.name == f.fault) else {
            let hint =
                lda_synth::model::suggestion(&f.fault, pm.faults.iter().map(|m| m.name.as_str()));
            return Err(name_error(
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
    // A signal of the observers' model only is not one of the plant's.
    let known = |n: &str| pm.signals.iter().chain(&model.signals).any(|q| q.name == n);
    for (n, _) in &s.signals {
        if !known(n) {
            let names = model.signals.iter().map(|q| q.name.as_str());
            let hint = lda_synth::model::suggestion(n, names);
            return Err(name_error(
                format!("$.signals.{n}"),
                format!("`{n}` is not a signal of the model{hint}"),
            ));
        }
    }
    let signals: Vec<_> = s
        .signals
        .iter()
        .filter(|(n, _)| pm.signals.iter().any(|q| &q.name == n))
        .cloned()
        .collect();
    Ok(Plant::new(pm, &signals, faults)?)
}

/// The model's signals as programs of t.
fn model_signals(s: &Scenario, model: &Model) -> Result<Vec<Program>, RigError> {
    let mut slots = Slots::new();
    slots.add("t");
    model
        .signals
        .iter()
        .map(|q| {
            let (_, e) = s
                .signals
                .iter()
                .find(|(n, _)| *n == q.name)
                .ok_or_else(|| {
                    name_error(
                        "$.signals",
                        format!("no expression given for signal `{}`", q.name),
                    )
                })?;
            compile(e, &slots)
                .map_err(|u| name_error(format!("$.signals.{}", q.name), u.to_string()))
        })
        .collect()
}

fn mismatch(s: &Scenario, model: &Model, pm: &Model, other: bool) -> Mismatch {
    let parameters = pm
        .parameters
        .iter()
        .filter_map(|p| {
            let m = model.parameters.iter().find(|q| q.name == p.name)?;
            (m.value != p.value).then(|| ParameterChange {
                name: p.name.clone(),
                model: m.value,
                plant: p.value,
                relative: (p.value - m.value) / m.value.abs(),
            })
        })
        .collect();
    let unmodelled_states = pm
        .states
        .iter()
        .filter(|p| !model.states.iter().any(|m| m.name == p.name))
        .map(|p| p.name.clone())
        .collect();
    let mut unmodelled_faults: Vec<String> = s
        .faults
        .iter()
        .filter(|f| !model.faults.iter().any(|m| m.name == f.fault))
        .map(|f| f.fault.clone())
        .collect();
    unmodelled_faults.dedup();
    Mismatch {
        plant_model: other.then(|| pm.file.clone()),
        parameters,
        unmodelled_states,
        unmodelled_faults,
    }
}
