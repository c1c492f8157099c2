//! `lda check`: derived observers against reference observers written as expressions
//! (e.g. the paper's printed ones); exit status 1 where a difference is no recorded erratum.

use super::{json, Format};
use crate::console::check::check;
use crate::failure::Failure;
use lda_synth::diagnose::check::{self, Reference};
use lda_synth::input::is_stdin;
use lda_synth::Model;
use std::path::Path;
use std::process::ExitCode;

/// `lda check MODEL --reference FILE`.
pub fn run(model: &Path, reference: &Path, format: Format) -> Result<ExitCode, Failure> {
    if is_stdin(model) && is_stdin(reference) {
        return Err(Failure::Input(
            "the model and the --reference file cannot both be `-` (standard input)".into(),
        ));
    }
    let model = Model::from_file(model).map_err(Failure::input)?;
    let reference = Reference::from_file(reference, &model).map_err(Failure::input)?;
    let outcome = check::run(&model, &reference).map_err(Failure::input)?;
    match format {
        Format::Json => println!("{}", json(&outcome)?),
        Format::Text => print!("{}", check(&outcome)),
    }
    Ok(if outcome.passed {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
