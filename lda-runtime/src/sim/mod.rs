//! The simulated actuator: the plant ([`plant`]), its sampled sensors ([`sensors`]) and the
//! controllers that close the loop ([`control`]).

pub mod control;
pub mod plant;
pub mod sensors;
