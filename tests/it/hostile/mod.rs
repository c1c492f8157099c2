//! Hostile input to every command, and hostile runs (limits, non-finite values, interrupted
//! runs, output folders that are not lda's).

mod input;
mod logs;
mod outputs;
mod replay;
mod runs;
mod sensors;
