//! What computes u from the sampled outputs. The run loop knows only [`Controller`]; each
//! kind of controller is its own module ([`crate::servo`]: the joint servo of the paper's
//! section 5), and a scenario names the one it runs ([`crate::scenario::ControllerSpec`]).

use serde::Serialize;

/// A digital controller at the sample rate, with zero-order hold.
pub trait Controller {
    /// u at time `t` from the measured outputs `y` and the signals (model order).
    fn control(&mut self, t: f64, y: &[f64], signals: &[f64], u: &mut [f64]);
    /// Take note of the plant at one sample (states `x`, controls `u`), for the summary.
    fn observe(&mut self, t: f64, x: &[f64], u: &[f64]);
    /// What the observed samples say of the closed loop, for the run's metrics.
    fn summary(&self) -> PlantSummary;
}

/// Peak values of the plant and the tracking of the closed loop, for plausibility.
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

/// Why a controller cannot be built for a model.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControllerError {
    /// The model lacks a name the servo controller uses.
    #[error("the servo controller needs `{0}` in the model (a joint servo with a_g, a_m_dot, I, H, h, M_E, …)")]
    Missing(String),
}
