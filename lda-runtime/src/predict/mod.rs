//! What a sensor spec will do to each estimate before a run: the linear analysis along a
//! point or a scenario's trajectory ([`prediction`]), and which sensors to fit
//! ([`sensor_sets`]).

pub mod prediction;
pub mod sensor_sets;
