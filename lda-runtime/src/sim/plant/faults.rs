//! Fault injection: a fault j switched on during `[start, end)` with a physical size s_j(t)
//! given as an expression of t and the parameters, compiled against `[t, parameters]`. The
//! plant adds `E_j r_j(x, ρ) · s_j(t)` to ẋ, s_j the sum of the sizes of j's injections
//! that are on at t.

use super::error::PlantError;
use crate::eval::{compile, Program, Slots};
use lda_synth::lang::expr::Expr;
use lda_synth::Model;

/// A fault switched on during `[start, end)` with a physical size given as an expression
/// of `t` (and the model's parameters).
#[derive(Debug, Clone, PartialEq)]
pub struct FaultInjection {
    /// Index of the fault in `model.faults`.
    pub fault: usize,
    /// Time it switches on (s).
    pub start: f64,
    /// Time it switches off (s); `f64::INFINITY` for never.
    pub end: f64,
    /// Physical size, e.g. `0.02` or `0.02*sin(0.5*t)`.
    pub size: Expr,
}

/// An injection, compiled.
#[derive(Debug, Clone)]
pub(super) struct Injection {
    pub(super) fault: usize,
    pub(super) start: f64,
    pub(super) end: f64,
    pub(super) size: Program,
}

impl Injection {
    pub(super) fn on(&self, t: f64) -> bool {
        self.start <= t && t < self.end
    }
}

/// Compiles the injections against the slots `[t, parameters]`.
pub(super) fn injections(
    model: &Model,
    base: &Slots,
    faults: Vec<FaultInjection>,
) -> Result<Vec<Injection>, PlantError> {
    let count = model.faults.len();
    let one = |(injection, f): (usize, FaultInjection)| {
        if f.fault >= count {
            let fault = f.fault;
            return Err(PlantError::UnknownFault {
                injection,
                fault,
                count,
            });
        }
        if f.start.is_nan() || f.end.is_nan() || f.start > f.end {
            let (start, end) = (f.start, f.end);
            return Err(PlantError::Window {
                injection,
                start,
                end,
            });
        }
        let size =
            compile(&f.size, base).map_err(|source| PlantError::Size { injection, source })?;
        Ok(Injection {
            fault: f.fault,
            start: f.start,
            end: f.end,
            size,
        })
    };
    faults.into_iter().enumerate().map(one).collect()
}
