//! `lda isolability`: which faults a bank of residual generators detects and isolates, at
//! the operating point (with `--set` overrides), as text or JSON.

use super::{json, point_with, Format};
use crate::console::isolability;
use crate::failure::Failure;
use lda_synth::diagnose::isolation::isolability as analyse;
use lda_synth::{Model, Tolerances};
use std::path::Path;
use std::process::ExitCode;

/// `lda isolability MODEL`.
pub fn run(path: &Path, set: &[String], format: Format) -> Result<ExitCode, Failure> {
    let model = Model::from_file(path).map_err(Failure::input)?;
    let point = point_with(&model, set)?;
    let ev = model.evaluate(&point).map_err(Failure::input)?;
    let iso = analyse(&model, &ev, &Tolerances::default());
    let out = match format {
        Format::Json => json(&isolability::json(&model, &iso))?,
        Format::Text => isolability::text(&model, &iso),
    };
    println!("{}", out.trim_end());
    Ok(ExitCode::SUCCESS)
}
