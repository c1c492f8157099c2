//! The observers: the drift-free law on the section-5 servo.

mod drift_free;
