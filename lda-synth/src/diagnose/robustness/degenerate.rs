//! A point where a fault's robustness means nothing: its regressor ψ is zero (the size is
//! d̂/ψ, so every result would be NaN or ∞) or its excitation is below the threshold (the
//! estimate would be held). Both usually mean states left at their default 0; the message
//! names the states the expression reads and where to set them.

use super::{Bias, FaultRobustness, Noise};
use crate::design::ObserverDesign;
use crate::input::number::Num;
use crate::model::{Entry, Model, Symbol};

/// The fault of `od` at the point `at` of `model`.
pub(super) struct Spot<'a> {
    pub(super) model: &'a Model,
    pub(super) at: &'a super::At,
    pub(super) od: &'a ObserverDesign,
}

impl Spot<'_> {
    /// Why `fr` cannot be given as a result, if it cannot.
    pub(super) fn not_computable(&self, fr: &FaultRobustness) -> Option<String> {
        let psi = fr.regressor;
        if !(psi.is_finite() && psi != 0.0) {
            let fault = self.model.fault(&self.od.fault);
            let what = fault.map_or(String::new(), |f| format!(" `{}`", f.regressor.src));
            return Some(format!(
                "regressor ψ{what} = {} at the operating point, so the size d̂/ψ is not defined; {}",
                Num(psi + 0.0),
                self.hint(fault.map(|f| &f.regressor))
            ));
        }
        (!finite(fr)).then(|| {
            format!(
                "a response is not finite at the operating point (ψ = {}); {}",
                Num(psi),
                self.hint(self.model.fault(&self.od.fault).map(|f| &f.regressor))
            )
        })
    }

    /// A warning where |excitation| is below the observer's threshold at the point.
    pub(super) fn low_excitation(&self, excitation: f64) -> Option<String> {
        let law = &self.od.identification;
        if excitation.abs() >= law.min_excitation {
            return None;
        }
        let fault = self.model.fault(&self.od.fault);
        let what = fault.map_or(String::new(), |f| format!(" `{}`", f.excitation.src));
        Some(format!(
            "{}: excitation{what} = {} at the operating point is below its min_excitation {}: the estimate would be held there; {}",
            self.od.fault,
            Num(excitation),
            Num(law.min_excitation),
            self.hint(fault.map(|f| &f.excitation))
        ))
    }

    /// "set `value` of state w (now 0, $.states[1].value) in FILE".
    fn hint(&self, e: Option<&Entry>) -> String {
        let m = self.model;
        let states: Vec<String> = e
            .map(|e| e.expr.names())
            .unwrap_or_default()
            .iter()
            .filter_map(|n| match m.symbol(n) {
                Some(Symbol::State(i)) => Some(format!(
                    "{n} (now {}, $.states[{i}].value)",
                    Num(self.at.point.get(n).unwrap_or(f64::NAN))
                )),
                _ => None,
            })
            .collect();
        if states.is_empty() {
            return format!("choose an operating point where it is not (the parameters, signals and inputs of {})", m.file);
        }
        format!(
            "set `value` of state {} in {} to a typical operating value",
            states.join(", "),
            m.file
        )
    }
}

/// Whether every number of `fr` is finite (an unbounded response is a word, not ∞).
fn finite(fr: &FaultRobustness) -> bool {
    let bias = |b: &Bias| match b {
        Bias::Offset { gain } => gain.is_finite(),
        Bias::Drift { rate, .. } => rate.is_finite(),
        Bias::Unbounded => true,
    };
    let noise = |n: &Noise| match n {
        Noise::Stationary { rms } => rms.is_finite(),
        Noise::RandomWalk { rms_per_sqrt_s } => rms_per_sqrt_s.is_finite(),
        Noise::Unbounded => true,
    };
    fr.outputs
        .values()
        .all(|e| bias(&e.bias) && bias(&e.delay_per_sample) && noise(&e.noise))
        && fr.parameters.values().all(bias)
}
