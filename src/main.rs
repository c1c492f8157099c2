//! `lda`: derive, check and run diagnostic observers of actuator models by the
//! logic-dynamic approach. Errors print as one line and exit with status 2.

mod cli;
mod generated;
mod report;
mod run;
mod text;

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args = cli::Cli::parse();
    match cli::run(args) {
        Ok(code) => code,
        Err(msg) => {
            eprintln!("lda: {msg}");
            ExitCode::from(2)
        }
    }
}
