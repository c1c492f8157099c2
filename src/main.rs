//! `lda`: derive, check and run diagnostic observers of actuator models by the
//! logic-dynamic approach. Errors print as one line; the exit status says what failed
//! (see [`failure`]).

mod campaign;
mod cli;
mod drift_free;
mod failure;
mod generated;
mod isolability;
mod real_sensors;
mod replay;
mod report;
mod robustness;
mod run;
mod sensor_sets;
mod text;

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args = cli::Cli::parse();
    failure::handle_signals();
    match cli::run(args) {
        Ok(code) => code,
        Err(failure) => {
            eprintln!("lda: {failure}");
            ExitCode::from(failure.status())
        }
    }
}
