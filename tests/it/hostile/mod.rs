//! Hostile input to every command, and hostile runs (limits, non-finite values, interrupted
//! runs, output folders that are not lda's).

mod input;
mod logs;
mod replay;
mod outputs;
mod runs;
mod sensors;
