//! What the tests and benches of every crate of the workspace share, in one place.
#![deny(missing_docs)]

pub mod layers;
