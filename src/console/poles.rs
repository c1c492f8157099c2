//! Where a closed-loop pole lies (stable, on the imaginary axis, unstable), and a pole in
//! text with a note where it is not stable.

use lda_runtime::out::format;
use lda_synth::design::feedback::Complex64;

/// A pole `p` is on the imaginary axis (marginal) when |Re p| ≤ `MARGINAL_RTOL`·max(1, |p|):
/// the rounding of a root finder leaves ≈ 1e-16·|p| there, a decaying pole is far off it.
pub const MARGINAL_RTOL: f64 = 1e-9;

/// Where a closed-loop pole lies.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum PoleStatus {
    /// Re p < −tolerance: its mode decays.
    Stable,
    /// |Re p| ≤ tolerance ([`MARGINAL_RTOL`]): on the imaginary axis, its mode never decays.
    Marginal,
    /// Re p > tolerance (or not finite): its mode grows.
    Unstable,
}

impl PoleStatus {
    /// Where `p` lies: see [`MARGINAL_RTOL`].
    pub fn of(p: Complex64) -> PoleStatus {
        if !(p.re.is_finite() && p.im.is_finite()) {
            return PoleStatus::Unstable;
        }
        let tolerance = MARGINAL_RTOL * p.norm().max(1.0);
        if p.re.abs() <= tolerance {
            PoleStatus::Marginal
        } else if p.re > 0.0 {
            PoleStatus::Unstable
        } else {
            PoleStatus::Stable
        }
    }

    /// `stable`, `marginal` or `unstable` (the JSON's word).
    pub fn name(self) -> &'static str {
        match self {
            PoleStatus::Stable => "stable",
            PoleStatus::Marginal => "marginal",
            PoleStatus::Unstable => "unstable",
        }
    }
}

/// The poles of a feedback as text: each conjugate pair once ([`format::pole`]), followed by
/// `(marginal: on the imaginary axis)` or `(unstable)` where a pole is not stable.
pub fn poles_text(poles: &[Complex64]) -> Vec<String> {
    poles
        .iter()
        .filter(|p| p.im >= 0.0)
        .map(|&p| {
            let at = format::pole(p);
            match PoleStatus::of(p) {
                PoleStatus::Stable => at,
                PoleStatus::Marginal => format!("{at} (marginal: on the imaginary axis)"),
                PoleStatus::Unstable => format!("{at} (unstable: positive real part)"),
            }
        })
        .collect()
}

/// After an observer's heading: ` — UNSTABLE` or ` — MARGINAL …` where a pole is not stable.
pub fn stability_note(poles: &[Complex64], stable: bool) -> String {
    let status: Vec<PoleStatus> = poles.iter().map(|p| PoleStatus::of(*p)).collect();
    if !stable || status.contains(&PoleStatus::Unstable) {
        " — UNSTABLE".into()
    } else if status.contains(&PoleStatus::Marginal) {
        format!(
            " — MARGINAL (a pole on the imaginary axis, |Re p| ≤ {MARGINAL_RTOL:e}·max(1, |p|): the error does not decay)"
        )
    } else {
        String::new()
    }
}
