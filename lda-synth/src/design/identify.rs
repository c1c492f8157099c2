//! The identification law of one observer: from the residual feedback to the size of the
//! fault (eq. 21, 25).
//!
//! With the integral scheme the residual settles at zero and $z = \int r\ dt$ carries the
//! fault, $\hat d = z/(f_v T_0)$ (eq. 21); with the proportional scheme of a first-order
//! observer the residual itself does, $\hat d = T r/f_v$. The fault is a known regressor times
//! an unknown change, $d = \psi(x, \rho)\ \Delta$ (eq. 3), so $\hat\Delta = \hat d/\psi$, with ψ
//! passed through the closed loop's own lag and the division guarded where the excitation
//! vanishes. The law itself runs in [`lda_kernel::law`]; here it is designed: ψ and the
//! excitation in the observer's variables $(x^{\ast}, y, u, \rho)$ (a gain fault's regressor
//! holds the input, $d = \Delta k\ u/L$), and the guard.

use crate::design::feedback::{FeedbackDesign, Scheme};
use crate::lang::expr::Expr;
use crate::model::{Evaluated, Fault, Law, Model};
use crate::synth::closed::substitute_states;
use serde::Serialize;

/// Where the additive estimate comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Source {
    /// $\hat d = z/(f_v T_0)$, the integral of the residual (eq. 21).
    Integral,
    /// $\hat d = T r/f_v$, the residual itself (eq. 24).
    Residual,
}

impl Source {
    /// The name in the design JSON: `integral`, `residual`.
    pub fn as_str(self) -> &'static str {
        match self {
            Source::Integral => "integral",
            Source::Residual => "residual",
        }
    }
}

/// The identification law of one fault.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct IdentificationDesign {
    /// Name of the physical change.
    pub size: String,
    /// Its unit.
    pub unit: String,
    /// The integral or the residual.
    pub from: Source,
    /// ψ with d = ψ·size, in x*, y, u, ρ.
    pub regressor: Expr,
    /// The quantity whose magnitude gates the division, in x*, y, u, ρ.
    pub excitation: Expr,
    /// Below this |excitation| the estimate is held.
    pub min_excitation: f64,
    /// Hold time after the excitation returns (s).
    pub hold_s: f64,
    /// The law the model file chose: `divide` or `drift_free` ([`crate::design::nuisance`]).
    pub law: Law,
    /// The drift-free law's τ: the time scale on which the size may change (s).
    pub tracking_s: f64,
    /// |ψ| at the operating point: the scale of the size's random walk in the drift-free law.
    pub psi_ref: f64,
}

impl IdentificationDesign {
    /// The law of `fault` for an observer that reconstructs the states `reconstruction`
    /// (in x* and y) and has the feedback `feedback` (the integral scheme where none is
    /// given yet). The default threshold is 10⁻³ of |excitation| at the point `ev`.
    pub fn new(
        model: &Model,
        fault: &Fault,
        ev: &Evaluated,
        reconstruction: &[(usize, Expr)],
        feedback: Option<&FeedbackDesign>,
    ) -> IdentificationDesign {
        let integral = feedback.is_none_or(|f| f.scheme == Scheme::Integral);
        IdentificationDesign {
            size: fault.size.clone(),
            unit: fault.unit.clone(),
            from: if integral {
                Source::Integral
            } else {
                Source::Residual
            },
            regressor: substitute_states(model, &fault.regressor.expr, reconstruction),
            excitation: substitute_states(model, &fault.excitation.expr, reconstruction),
            min_excitation: fault
                .min_excitation
                .unwrap_or_else(|| 1e-3 * excitation_scale(model, ev, &fault.excitation.expr)),
            hold_s: fault.hold_s,
            law: fault.law,
            tracking_s: fault
                .tracking_s
                .unwrap_or_else(|| default_tracking(feedback)),
            psi_ref: excitation_scale(model, ev, &fault.regressor.expr),
        }
    }

    /// For the regressor and the excitation: the first state it still needs but the observer
    /// cannot reconstruct.
    pub fn unreconstructed(&self, model: &Model) -> Vec<(&'static str, String)> {
        [
            ("regressor", &self.regressor),
            ("excitation", &self.excitation),
        ]
        .into_iter()
        .filter_map(|(what, e)| {
            let names = e.names();
            model
                .states
                .iter()
                .find(|s| names.contains(&s.name) && !model.outputs.contains(&s.name))
                .map(|s| (what, s.name.clone()))
        })
        .collect()
    }
}

/// τ by default: a hundredth of the closed loop's mean lag P'(0) (T_v for the integral
/// scheme, 1/T for the proportional one), so that the size follows its own steps much faster
/// than the loop shows them and a step is not taken for a nuisance (on the servo's
/// `paper-constant`, d1's RMS error is 0.86, 0.10, 0.009 and 0.001 % with T_v, T_v/10,
/// T_v/100, T_v/1000, the divide law's 0.001 %); 1 ms without feedback.
fn default_tracking(feedback: Option<&FeedbackDesign>) -> f64 {
    let lag = feedback
        .and_then(|f| f.polynomial().get(1).copied())
        .filter(|v| v.is_finite() && *v > 0.0);
    lag.map_or(1e-3, |l| 0.01 * l)
}

/// |excitation| at the operating point, the inputs at their `value` (1 where it is zero or
/// cannot be evaluated).
fn excitation_scale(model: &Model, ev: &Evaluated, e: &Expr) -> f64 {
    let input = |n: &str| model.inputs.iter().find(|u| u.name == n).map(|u| u.value);
    let at = |n: &str| ev.values.get(n).copied().or_else(|| input(n));
    let v = e.eval(&at).unwrap_or(0.0).abs();
    if v.is_finite() && v > 0.0 {
        v
    } else {
        1.0
    }
}
