//! What computes u from the sampled outputs. The run loop knows only [`Controller`]; each
//! kind of controller is its own module, and a scenario's `controller` names the one it runs
//! ([`ControllerSpec`], the one place that names the kinds):
//!
//! - `"kind": "servo"` (or no `kind`): the joint servo of the paper's section 5
//!   ([`servo`]), for the servo model;
//! - `"kind": "open_loop"`: u as expressions of t ([`expressions`]);
//! - `"kind": "expressions"`: u from the sampled outputs, signals, references and controller
//!   states with their own updates, for any model ([`expressions`]).

mod controller;
pub mod expressions;
pub mod servo;
mod spec;

pub use controller::{
    Controller, ControllerError, Kind, PlantSummary, RawController, RawState, ServoSummary,
    SpecError,
};
pub use spec::ControllerSpec;
