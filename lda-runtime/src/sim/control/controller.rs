//! The controller trait the run loop knows, the summaries a run reports, and
//! `$.controller` as written (every kind's fields, read by [`super::spec`]).

use indexmap::IndexMap;
use serde::{Deserialize, Serialize};
/// A digital controller at the sample rate, with zero-order hold.
pub trait Controller: Send {
    /// u at time `t` from the measured outputs `y` and the signals (model order).
    fn control(&mut self, t: f64, y: &[f64], signals: &[f64], u: &mut [f64]);
    /// Take note of the plant at one sample (the model's states `x`, controls `u`).
    fn observe(&mut self, _t: f64, _x: &[f64], _u: &[f64]) {}
    /// What the observed samples say of a servo's closed loop, if this is one.
    fn servo_summary(&self) -> Option<ServoSummary> {
        None
    }
}

/// Peak values of the plant, for plausibility.
#[derive(Debug, Clone, Serialize, Default)]
pub struct PlantSummary {
    /// max |x_i| over the run, per state of the plant.
    pub peak_states: IndexMap<String, f64>,
    /// max |u_j| over the run, per input.
    pub peak_inputs: IndexMap<String, f64>,
    /// The servo controller's own account (servo scenarios only).
    #[serde(flatten)]
    pub servo: Option<ServoSummary>,
}

/// Peak current and voltage and the tracking of the servo's closed loop.
#[derive(Debug, Clone, Serialize)]
pub struct ServoSummary {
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

impl PlantSummary {
    /// Empty peaks for the named states and inputs.
    pub fn new<'a>(
        states: impl IntoIterator<Item = &'a str>,
        inputs: impl IntoIterator<Item = &'a str>,
    ) -> Self {
        let zero = |n: &str| (n.to_string(), 0.0);
        PlantSummary {
            peak_states: states.into_iter().map(zero).collect(),
            peak_inputs: inputs.into_iter().map(zero).collect(),
            servo: None,
        }
    }

    /// Take the peaks of one sample.
    pub fn observe(&mut self, x: &[f64], u: &[f64]) {
        for (p, v) in self.peak_states.values_mut().zip(x) {
            *p = p.max(v.abs());
        }
        for (p, v) in self.peak_inputs.values_mut().zip(u) {
            *p = p.max(v.abs());
        }
    }
}

/// Why a controller cannot be built for a model.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControllerError {
    /// The model lacks a name the servo controller uses.
    #[error("$.controller: the servo controller needs `{0}` in the model (it is the cascade of a joint servo with a_g, a_m_dot, I, H, h, M_E, …); for another model write a controller of `\"kind\": \"expressions\"` (models/scenarios/README.md)")]
    Missing(String),
    /// An expression or name of the controller does not fit the model.
    #[error("{path}{}: {message}", column.map_or(String::new(), |c| format!(": column {c}")))]
    Invalid {
        /// JSON path, e.g. `$.controller.u.u`.
        path: String,
        /// Column in the expression, where one is at fault.
        column: Option<usize>,
        /// What is wrong.
        message: String,
    },
}

/// The kinds of controller a scenario may name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    /// The section-5 cascade.
    Servo,
    /// u(t).
    OpenLoop,
    /// u from expressions of the samples.
    Expressions,
}

impl Kind {
    /// The name in files.
    pub fn name(self) -> &'static str {
        match self {
            Kind::Servo => "servo",
            Kind::OpenLoop => "open_loop",
            Kind::Expressions => "expressions",
        }
    }
}

/// `$.controller` as written: the fields of every kind, checked against the kind given.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawController {
    /// The kind (default `servo`).
    #[serde(default)]
    pub kind: Option<Kind>,
    /// Servo: q_r(t).
    #[serde(default)]
    pub reference: Option<String>,
    /// Servo: q̇_r(t).
    #[serde(default)]
    pub reference_dot: Option<String>,
    /// Servo: q̈_r(t).
    #[serde(default)]
    pub reference_ddot: Option<String>,
    /// Servo: position gain.
    #[serde(default)]
    pub kp: Option<f64>,
    /// Servo: speed gain.
    #[serde(default)]
    pub kd: Option<f64>,
    /// Servo: current-loop gain.
    #[serde(default)]
    pub kc: Option<f64>,
    /// Named numbers.
    #[serde(default)]
    pub constants: IndexMap<String, f64>,
    /// Named expressions of t, in order.
    #[serde(default)]
    pub references: IndexMap<String, String>,
    /// Controller states: initial value and update.
    #[serde(default)]
    pub states: IndexMap<String, RawState>,
    /// Named intermediate expressions, in order.
    #[serde(default)]
    pub values: IndexMap<String, String>,
    /// One expression per input of the model.
    #[serde(default)]
    pub u: IndexMap<String, String>,
}

/// A controller state as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawState {
    /// Its value at t = 0.
    #[serde(default)]
    pub initial: f64,
    /// Its value at the next sample, from the values at this one.
    pub update: String,
}

/// A reading error of `$.controller`: (path below `$.controller`, message, column).
pub type SpecError = (String, String, Option<usize>);
