//! One module per subcommand of `lda`, each with a `run` that takes what the command line
//! gave (parsed by [`crate::cli`]) and returns the exit code or a [`Failure`]. A command
//! reads its inputs, asks the libraries, and prints a [`crate::console`] view or JSON.
//!
//! Here: what several commands share, the output format, the sensor analysis options and
//! the `--set` overrides of the operating point.

pub mod campaign;
pub mod check;
pub mod derive;
pub mod gains;
pub mod glossary;
pub mod isolability;
pub mod paper;
pub mod replay;
pub mod robustness;
pub mod sensors;
pub mod simulate;

use crate::failure::Failure;
use lda_synth::diagnose::robustness::RobustnessOptions;
use lda_synth::model::Symbol;
use lda_synth::{Model, Point};

/// Output format of a command that prints a report: text for people, JSON for programs.
// No doc comments on the variants: clap would print them in `--help`.
#[derive(Copy, Clone, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    Text,
    Json,
}

/// The sample rate and horizon of the sensor analysis.
#[derive(clap::Args, Debug)]
pub struct AnalysisArgs {
    /// Sample rate of the sensors (Hz) [default: the sample_rate of a scenario given as the
    /// sensor spec or --scenario, else 20000].
    #[arg(long, value_name = "HZ")]
    sample_rate: Option<f64>,
    /// Horizon of drifts and random walks (s).
    #[arg(long, value_name = "S", default_value_t = 30.0)]
    horizon: f64,
}

/// The sample rate of the sensor analysis where neither --sample-rate nor a scenario gives one.
pub const DEFAULT_RATE: f64 = 20_000.0;

impl AnalysisArgs {
    /// Whether --sample-rate was given (it then wins over a scenario's).
    pub fn rate_given(&self) -> bool {
        self.sample_rate.is_some()
    }

    /// The options, once both are finite and positive.
    pub fn options(&self) -> Result<RobustnessOptions, Failure> {
        let rate = self.sample_rate.unwrap_or(DEFAULT_RATE);
        for (v, what) in [(rate, "--sample-rate"), (self.horizon, "--horizon")] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Failure::Input(format!(
                    "{what} {v}: must be a finite number > 0"
                )));
            }
        }
        Ok(RobustnessOptions {
            sample_rate: rate,
            horizon_s: self.horizon,
            ..Default::default()
        })
    }
}

/// The model's operating point with the `--set NAME=VALUE` overrides.
fn point_with(model: &Model, set: &[String]) -> Result<Point, Failure> {
    let mut point = model.default_point();
    for arg in set {
        set_one(model, &mut point, arg).map_err(Failure::Input)?;
    }
    Ok(point)
}

/// One `--set NAME=VALUE`, or why it cannot be.
fn set_one(model: &Model, point: &mut Point, arg: &str) -> Result<(), String> {
    let (name, value) = arg
        .split_once('=')
        .ok_or_else(|| format!("--set {arg}: expected NAME=VALUE"))?;
    let (name, value) = (name.trim(), value.trim());
    if name.is_empty() {
        return Err(format!("--set {arg}: expected NAME=VALUE"));
    }
    if let Some(Symbol::Input(_)) = model.symbol(name) {
        return Err(format!(
            "--set {arg}: `{name}` is an input of {}; the observers do not depend on its value",
            model.file
        ));
    }
    let v: f64 = value
        .parse()
        .map_err(|_| format!("--set {arg}: `{value}` is not a number"))?;
    if let Some(Symbol::Expression(_)) = model.symbol(name) {
        return Err(format!(
            "--set {arg}: `{name}` is a named expression of {}; set the parameters, signals or states it depends on",
            model.file
        ));
    }
    point
        .set(name, v)
        .map_err(|kind| format!("--set {arg}: {kind} (model {})", model.file))
}

/// Pretty JSON for stdout; a value that cannot be written as JSON is an output that
/// cannot be written.
fn json<T: serde::Serialize + ?Sized>(value: &T) -> Result<String, Failure> {
    lda_synth::report::to_json_pretty(value)
        .map_err(|e| Failure::Io(format!("cannot write JSON: {e}")))
}
