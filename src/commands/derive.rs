//! `lda derive`: the least-order observer of every fault at the model's operating point
//! (text or JSON, with closed forms on request), or with `--emit rust` the module
//! `lda_macros::observers!` expands to.

use super::{json, point_with, Format};
use crate::console::{derive, robustness};
use crate::failure::Failure;
use lda_synth::diagnose::robustness::{At, RobustnessOptions};
use lda_synth::report::{DeriveJson, DeriveReport};
use lda_synth::{Analysis, Design, Model, Options};
use std::path::Path;
use std::process::ExitCode;

/// `lda derive MODEL`: the observers at the point `set` moves the operating point to.
pub fn run(
    path: &Path,
    set: &[String],
    format: Format,
    symbolic: bool,
) -> Result<ExitCode, Failure> {
    let model = Model::from_file(path).map_err(Failure::input)?;
    let point = point_with(&model, set)?;
    let analysis = Analysis::new(&model, point, Options::default()).map_err(Failure::input)?;
    let design = Design::new(&analysis).map_err(Failure::input)?;
    derive::warn_misfits(&model, &design);
    let at = At {
        point: analysis.point().clone(),
        inputs: model.inputs.iter().map(|u| u.value).collect(),
    };
    let robust = lda_synth::diagnose::robustness::robustness(
        &model,
        &design,
        &at,
        &RobustnessOptions::default(),
    );
    let report = DeriveReport::new(&analysis, Some(design), symbolic);
    match format {
        Format::Json => {
            let whole = DeriveJson {
                report: &report,
                robustness: robust.as_ref().ok(),
            };
            println!("{}", json(&whole)?);
        }
        Format::Text => {
            print!("{}", derive::text(&model, &report));
            print!("{}", robustness::derive_section(&robust));
            println!("\nfor the terms see `lda glossary`, or `lda glossary f_v` for one");
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// `lda derive MODEL --emit rust`: the macro's expansion, formatted.
pub fn emit_rust(path: &Path) -> Result<ExitCode, Failure> {
    let model = Model::from_file(path).map_err(Failure::input)?;
    // As the macro: the model file's bytes are included, so that editing it rebuilds (there
    // is no file to include for standard input).
    let include_path = if lda_synth::input::is_stdin(path) {
        None
    } else {
        let full = std::fs::canonicalize(path)
            .map_err(|e| Failure::Input(format!("{}: {e}", path.display())))?;
        Some(full.display().to_string())
    };
    let options = lda_synth::codegen::Options {
        include_path,
        ..Default::default()
    };
    let tokens = lda_synth::codegen::generate_model(&model, &options).map_err(Failure::input)?;
    print!(
        "{}",
        lda_synth::codegen::render(&tokens).map_err(|e| Failure::Input(e.to_string()))?
    );
    Ok(ExitCode::SUCCESS)
}
