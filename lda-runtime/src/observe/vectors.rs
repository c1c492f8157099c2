//! nalgebra interop (feature `nalgebra`): every bank of `f64` observers — the generic
//! [`RuntimeBank`](crate::observe::observer::RuntimeBank) or a generated one — fed with `DVector`s
//! and read as `DVector`s, for sizes known only at run time (`SVector`s:
//! [`lda_kernel::vectors`]).

use lda_kernel::{Estimate, ObserverBank, ShapeError};
use nalgebra::DVector;

/// One estimate per observer, as vectors in the order of the bank's faults.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimates {
    /// The physical sizes (held while unexcited).
    pub size: DVector<f64>,
    /// The additive estimates d̂.
    pub additive: DVector<f64>,
    /// The residuals r.
    pub residual: DVector<f64>,
    /// Whether each size was computed at this sample.
    pub excited: Vec<bool>,
}

impl From<&[Estimate<f64>]> for Estimates {
    fn from(e: &[Estimate<f64>]) -> Self {
        Estimates {
            size: DVector::from_iterator(e.len(), e.iter().map(|e| e.size)),
            additive: DVector::from_iterator(e.len(), e.iter().map(|e| e.additive)),
            residual: DVector::from_iterator(e.len(), e.iter().map(|e| e.residual)),
            excited: e.iter().map(|e| e.excited).collect(),
        }
    }
}

/// [`ObserverBank`] with `DVector`s: the lengths are checked as for slices.
pub trait DVectorBank: ObserverBank<Real = f64> {
    /// [`ObserverBank::restart`] from vectors.
    ///
    /// # Errors
    /// A vector of the wrong length.
    fn restart_dvector(
        &mut self,
        t0: f64,
        y: &DVector<f64>,
        u: &DVector<f64>,
        signals: &DVector<f64>,
        x0: &DVector<f64>,
    ) -> Result<(), ShapeError> {
        self.restart(
            t0,
            y.as_slice(),
            u.as_slice(),
            signals.as_slice(),
            x0.as_slice(),
        )
    }

    /// [`ObserverBank::step`] from vectors, the estimates as vectors.
    ///
    /// # Errors
    /// A vector of the wrong length.
    fn step_dvector(
        &mut self,
        y: &DVector<f64>,
        u: &DVector<f64>,
        signals: &DVector<f64>,
        dt: f64,
    ) -> Result<Estimates, ShapeError> {
        let mut out = vec![Estimate::default(); self.shape().observers];
        self.step(y.as_slice(), u.as_slice(), signals.as_slice(), dt, &mut out)?;
        Ok(Estimates::from(out.as_slice()))
    }
}

impl<B: ObserverBank<Real = f64> + ?Sized> DVectorBank for B {}
