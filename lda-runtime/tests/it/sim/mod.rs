//! The simulated actuator: plant, sensors, controllers.

mod controllers;
mod plant;
mod sensors;
