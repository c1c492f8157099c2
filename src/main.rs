//! `lda`: derive, check and run diagnostic observers of actuator models by the
//! logic-dynamic approach. Errors print as one line; the exit status says what failed
//! (see [`failure`]).
//!
//! Bottom to top:
//!
//! - [`failure`]: how a command fails and the exit status of each kind, and the stop a
//!   signal asks for;
//! - [`console`]: what people see: the progress of runs and the text view of every
//!   command (the numbers by `lda_runtime::out::format`);
//! - [`runs`]: a scenario run from the command line: its options, observers (the runtime's
//!   or those compiled in), folder and progress;
//! - [`paper`]: the section-5 study of `lda paper` and its `report.md`;
//! - [`commands`]: one module per subcommand;
//! - [`cli`]: the arguments and the dispatch to the commands.

mod cli;
mod commands;
mod console;
mod failure;
mod paper;
mod runs;

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args = cli::Cli::parse();
    failure::handle_signals(args.checks_for_a_stop());
    match cli::run(args) {
        Ok(code) => code,
        Err(failure) => {
            eprintln!("lda: {failure}");
            ExitCode::from(failure.status())
        }
    }
}
