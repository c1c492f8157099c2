//! `lda gains`: the residual-feedback gains of every observer from its poles (or the poles
//! its gains imply), from the model file or `--poles`/`--from-gains`.

use super::{json, Format};
use crate::console::derive::warn_misfits;
use crate::console::gains::gains;
use crate::console::poles::PoleStatus;
use crate::failure::Failure;
use lda_synth::model::feedback::{self, FeedbackSpec};
use lda_synth::report::GainsReport;
use lda_synth::{Analysis, Design, Model, Options};
use std::path::Path;
use std::process::ExitCode;

/// `lda gains MODEL`.
pub fn run(
    path: &Path,
    poles: &[String],
    from: &[String],
    format: Format,
) -> Result<ExitCode, Failure> {
    let model = Model::from_file(path).map_err(Failure::input)?;
    let options = Options {
        feedback: overrides(poles, from).map_err(Failure::Input)?,
        ..Default::default()
    };
    let analysis = Analysis::new(&model, model.default_point(), options).map_err(Failure::input)?;
    let d = Design::new(&analysis).map_err(Failure::input)?;
    warn_misfits(&model, &d);
    let report = GainsReport::new(&d);
    match format {
        Format::Json => {
            let mut v = serde_json::to_value(&report)
                .map_err(|e| Failure::Io(format!("cannot write JSON: {e}")))?;
            mark_poles(&mut v, &report);
            println!("{}", json(&v)?);
        }
        Format::Text => print!("{}", gains(&report)),
    }
    Ok(ExitCode::SUCCESS)
}

/// `FAULT=list` options as feedback overrides, at most one per fault.
fn overrides(poles: &[String], gains: &[String]) -> Result<Vec<(String, FeedbackSpec)>, String> {
    let split = |opt: &str, arg: &str| -> Result<(String, String), String> {
        match arg.split_once('=') {
            Some((f, list)) if !f.trim().is_empty() => Ok((f.trim().to_string(), list.to_string())),
            _ => Err(format!(
                "{opt} {arg}: expected FAULT=LIST, e.g. d1=-90,-90,-90"
            )),
        }
    };
    let mut out: Vec<(String, FeedbackSpec)> = Vec::new();
    let mut given: Vec<(String, String)> = Vec::new();
    let mut once = |f: &str, what: String| match given.iter().find(|(g, _)| g == f) {
        Some((_, first)) => Err(format!(
            "{first} and {what}: two feedbacks for fault {f}; give one"
        )),
        None => {
            given.push((f.to_string(), what));
            Ok(())
        }
    };
    for arg in poles {
        let (f, list) = split("--poles", arg)?;
        once(&f, format!("--poles {arg}"))?;
        let p = feedback::parse_poles(&list).map_err(|e| format!("--poles {arg}: {e}"))?;
        out.push((f, FeedbackSpec::Poles(p)));
    }
    for arg in gains {
        let (f, list) = split("--from-gains", arg)?;
        once(&f, format!("--from-gains {arg}"))?;
        let g = feedback::parse_gains(&list).map_err(|e| format!("--from-gains {arg}: {e}"))?;
        out.push((f, FeedbackSpec::Gains(g)));
    }
    Ok(out)
}

/// Beside each observer's `poles` in the JSON of `lda gains`: `pole_status`, one of
/// `stable`, `marginal` (on the imaginary axis, within
/// [`crate::console::poles::MARGINAL_RTOL`]) or `unstable` per pole, and `marginal`: whether
/// any pole is on the imaginary axis.
fn mark_poles(v: &mut serde_json::Value, report: &GainsReport) {
    let Some(entries) = v.get_mut("observers").and_then(|o| o.as_array_mut()) else {
        return;
    };
    for (entry, o) in entries.iter_mut().zip(&report.observers) {
        let status: Vec<PoleStatus> = o
            .feedback
            .poles
            .iter()
            .map(|p| PoleStatus::of(*p))
            .collect();
        let marginal = status.contains(&PoleStatus::Marginal);
        if let Some(obj) = entry.as_object_mut() {
            obj.insert(
                "pole_status".into(),
                status.iter().map(|s| s.name()).collect::<Vec<_>>().into(),
            );
            obj.insert("marginal".into(), marginal.into());
        }
    }
}
