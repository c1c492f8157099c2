//! # lda-kernel
//!
//! The model-independent part of an LDA identification observer run on samples, shared by the
//! code `lda-macros` generates and by `lda-runtime`'s generic observers, so that both compute
//! the same operations and agree bit for bit:
//!
//! - [`window`]: the last samples of every channel, their clock, and the essentially
//!   non-oscillatory cubic interpolation of the measured channels between samples;
//! - [`rk4`]: classical Runge–Kutta over one sample interval;
//! - [`law`]: the closed-loop polynomial P(s), the lag-matched regressor filter ψ/P(s), the
//!   additive estimate (eq. 21, 24), the guarded division by the regressor (eq. 25) and the
//!   alarm decision on the additive estimate ([`Alarm`]);
//! - [`drift`]: the drift-free law ([`DriftFree`]), the size jointly with the constant
//!   offsets of open-loop rows and sensor biases;
//! - [`math`]: the functions of the model expression language (`a^b`, `sign`, `sat`, libm);
//! - [`bank`]: [`ObserverBank`], the interface every observer bank implements, and [`Bank`],
//!   the bank of generated observers.
//!
//! `#![no_std]`, no heap (the `alloc` feature adds `Vec` storage for sizes known only at run
//! time), no panics on any input; generic over [`Real`] (`f64`, `f32`).
//!
//! ```
//! use lda_kernel::{law, Estimator};
//! // Eq. 21 with T₀ = 1/90³ and f_v = 1, then the guarded division by the regressor.
//! let d: f64 = law::additive(true, 1.0 / 729_000.0, 1.0, 0.0, 2e-8);
//! let mut est = Estimator::new(0.02, 0.1);
//! let (size, excited) = est.update(1.0, d, -0.5, 0.3);
//! assert!(excited && (size - d / -0.5).abs() < 1e-15);
//! ```
#![cfg_attr(not(test), no_std)]
#![deny(missing_docs)]

#[cfg(feature = "alloc")]
extern crate alloc;

pub mod bank;
mod buffer;
pub mod drift;
pub mod law;
pub mod math;
mod real;
pub mod rk4;
#[cfg(feature = "nalgebra")]
pub mod vectors;
pub mod window;

pub use bank::{
    AlarmError, Bank, Estimate, Frame, ObserverBank, Observers, Shape, ShapeError, Slot,
};
pub use buffer::Buffer;
pub use drift::DriftFree;
pub use law::{Alarm, Estimator};
pub use real::Real;
pub use window::{Period, Piece, Pieces, Window, LATENCY, WINDOW};
