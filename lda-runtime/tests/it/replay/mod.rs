//! Replay: a simulation replayed from its trace, and the log formats.

mod formats;
mod simulation;
