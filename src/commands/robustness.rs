//! `lda robustness`: what each output's bias, noise, quantisation and delay, and each
//! parameter's error, do to every fault-size estimate at the operating point; with a
//! sensor spec, the predicted error.

use super::{json, AnalysisArgs, Format};
use crate::console::derive::warn_misfits;
use crate::console::robustness::{text, Report};
use crate::failure::Failure;
use indexmap::IndexMap;
use lda_runtime::predict::prediction::{at_point, read_sensor_spec};
use lda_synth::diagnose::robustness::{robustness, At};
use lda_synth::{Analysis, Design, Model, Options};
use std::path::Path;
use std::process::ExitCode;

/// `lda robustness MODEL [--sensors SPEC]`.
pub fn run(
    path: &Path,
    sensors: Option<&Path>,
    analysis: &AnalysisArgs,
    format: Format,
) -> Result<ExitCode, Failure> {
    let mut opts = analysis.options()?;
    let rate_given = analysis.rate_given();
    let model = Model::from_file(path).map_err(Failure::input)?;
    let analysis =
        Analysis::new(&model, model.default_point(), Options::default()).map_err(Failure::input)?;
    let design = Design::new(&analysis).map_err(Failure::input)?;
    warn_misfits(&model, &design);
    let (spec, rate) = match sensors {
        Some(p) => read_sensor_spec(p).map_err(Failure::input)?,
        None => (IndexMap::new(), None),
    };
    // A scenario given as the spec samples at its own rate.
    if let (Some(r), false) = (rate, rate_given) {
        opts.sample_rate = r;
    }
    let r = robustness(&model, &design, &At::operating(&model), &opts).map_err(Failure::input)?;
    for w in &r.warnings {
        eprintln!("lda robustness: warning: {w}");
    }
    let prediction = if spec.is_empty() {
        IndexMap::new()
    } else {
        r.faults
            .iter()
            .map(|(f, fr)| (f.clone(), at_point(fr, &spec, opts.horizon_s)))
            .collect()
    };
    let report = Report {
        model: model.name.clone(),
        robustness: r,
        prediction,
        sensors: spec,
    };
    match format {
        Format::Json => println!("{}", json(&report)?),
        Format::Text => print!("{}", text(&model, &report)),
    }
    Ok(ExitCode::SUCCESS)
}
