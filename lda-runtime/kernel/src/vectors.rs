//! nalgebra interop (feature `nalgebra`): every [`ObserverBank`] fed with `SVector`s and read
//! as `SVector`s, the vector type of the Rust robotics crates. `no_std`, no heap.
//!
//! ```
//! use lda_kernel::vectors::SVectorBank;
//! # fn step<B: lda_kernel::ObserverBank<Real = f64>>(bank: &mut B) -> Result<(), lda_kernel::ShapeError> {
//! let (y, u, rho) = (nalgebra::Vector3::new(0.1, 2.0, 0.5), nalgebra::Vector1::new(0.2),
//!                    nalgebra::SVector::<f64, 5>::zeros());
//! let e = bank.step_svector::<3, 1, 5, 3>(&y, &u, &rho, 5e-5)?;
//! let sizes: nalgebra::Vector3<f64> = e.size;
//! # Ok(()) }
//! ```

use crate::{Estimate, ObserverBank, Real, ShapeError};
use nalgebra::SVector;

/// One estimate per observer, as vectors in the order of the bank's faults.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimates<R: Real, const NF: usize> {
    /// The physical sizes (held while unexcited).
    pub size: SVector<R, NF>,
    /// The additive estimates d̂.
    pub additive: SVector<R, NF>,
    /// The residuals r.
    pub residual: SVector<R, NF>,
    /// Whether each size was computed at this sample.
    pub excited: [bool; NF],
}

impl<R: Real, const NF: usize> From<[Estimate<R>; NF]> for Estimates<R, NF> {
    fn from(e: [Estimate<R>; NF]) -> Self {
        Estimates {
            size: SVector::from_fn(|i, _| e[i].size),
            additive: SVector::from_fn(|i, _| e[i].additive),
            residual: SVector::from_fn(|i, _| e[i].residual),
            excited: e.map(|e| e.excited),
        }
    }
}

/// [`ObserverBank`] with `SVector`s: the lengths are checked as for slices.
pub trait SVectorBank: ObserverBank {
    /// [`ObserverBank::restart`] from vectors.
    ///
    /// # Errors
    /// A vector of the wrong length.
    fn restart_svector<const NY: usize, const NU: usize, const NR: usize, const NX: usize>(
        &mut self,
        t0: Self::Real,
        y: &SVector<Self::Real, NY>,
        u: &SVector<Self::Real, NU>,
        signals: &SVector<Self::Real, NR>,
        x0: &SVector<Self::Real, NX>,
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
    /// A vector of the wrong length, or `NF` not the bank's number of observers.
    fn step_svector<const NY: usize, const NU: usize, const NR: usize, const NF: usize>(
        &mut self,
        y: &SVector<Self::Real, NY>,
        u: &SVector<Self::Real, NU>,
        signals: &SVector<Self::Real, NR>,
        dt: Self::Real,
    ) -> Result<Estimates<Self::Real, NF>, ShapeError> {
        let mut out = [Estimate::default(); NF];
        self.step(y.as_slice(), u.as_slice(), signals.as_slice(), dt, &mut out)?;
        Ok(out.into())
    }
}

impl<B: ObserverBank + ?Sized> SVectorBank for B {}
