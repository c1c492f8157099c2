//! What a sensor spec will do to each estimate before a run: the linear analysis along a
//! point or a scenario's trajectory ([`prediction`]), and which sensors to fit
//! ([`sensor_sets`]); quantisation as the coloured error it is on a slow signal
//! ([`quantise`]).

pub mod closed;
pub mod prediction;
pub mod quantise;
pub mod sensor_sets;
