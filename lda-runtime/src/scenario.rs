//! Scenario files: which model, how long, which signals, controller, faults, sensors and
//! observer variants — everything a run needs besides the model itself.
//!
//! The format is documented in `models/scenarios/README.md`. Expressions are in the model's
//! expression language with `t` (seconds) as the only free name; paths are relative to the
//! scenario file. Errors name the file and the JSON path.

use crate::controller::{Controller, ControllerError};
use crate::observer::Variant;
use crate::servo::{Servo, ServoGains};
use indexmap::IndexMap;
use lda_synth::error::{read_json, InputError, InputErrorKind as K};
use lda_synth::expr::Expr;
use lda_synth::model::RawEntry;
use lda_synth::Model;
use serde::Deserialize;
use std::path::{Path, PathBuf};

mod raw {
    use super::*;

    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Scenario {
        pub name: String,
        #[serde(default)]
        pub description: String,
        pub model: String,
        pub duration: f64,
        #[serde(default)]
        pub plant_step: Option<f64>,
        #[serde(default)]
        pub sample_rate: Option<f64>,
        #[serde(default)]
        pub observer_substeps: Option<usize>,
        #[serde(default)]
        pub initial_state: IndexMap<String, f64>,
        pub signals: IndexMap<String, RawEntry>,
        pub controller: ServoGains,
        #[serde(default)]
        pub faults: Vec<Fault>,
        #[serde(default)]
        pub sensors: IndexMap<String, Sensor>,
        #[serde(default)]
        pub variants: Option<Vec<Variant>>,
        #[serde(default)]
        pub notes: Vec<String>,
    }

    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Fault {
        pub fault: String,
        pub start: f64,
        pub end: f64,
        pub size: RawEntry,
    }

    /// Imperfections of one sensor.
    #[derive(Deserialize, Default, Clone, Copy, Debug, PartialEq)]
    #[serde(deny_unknown_fields)]
    pub struct Sensor {
        /// Standard deviation of white Gaussian noise, in the output's unit.
        #[serde(default)]
        pub noise: f64,
        /// Constant offset.
        #[serde(default)]
        pub bias: f64,
        /// Quantization step (0 = none).
        #[serde(default)]
        pub quantum: f64,
    }
}

pub use raw::Sensor;

/// A fault switched on during [start, end) with a size given as an expression of t.
#[derive(Debug, Clone)]
pub struct FaultSchedule {
    /// Fault name in the model.
    pub fault: String,
    /// Onset (s).
    pub start: f64,
    /// End (s).
    pub end: f64,
    /// Physical size as an expression of t.
    pub size: Expr,
    /// The size as written.
    pub size_src: String,
}

/// A validated scenario.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// The file it was read from.
    pub file: String,
    /// Name (used for the output folder).
    pub name: String,
    /// What it shows.
    pub description: String,
    /// The model file, resolved against the scenario's folder.
    pub model: PathBuf,
    /// Duration (s).
    pub duration: f64,
    /// Plant RK4 step (s), default 1e-4.
    pub plant_step: f64,
    /// Sensor sample rate (Hz), default 1000.
    pub sample_rate: f64,
    /// Observer RK4 steps per sample interval, default 1.
    pub observer_substeps: usize,
    /// Initial state values by name (the rest from the model file).
    pub initial_state: IndexMap<String, f64>,
    /// Every signal as an expression of t.
    pub signals: Vec<(String, Expr)>,
    /// The controller.
    pub controller: ControllerSpec,
    /// Fault schedule.
    pub faults: Vec<FaultSchedule>,
    /// Sensor imperfections per output.
    pub sensors: IndexMap<String, Sensor>,
    /// Observer variants to run.
    pub variants: Vec<Variant>,
    /// Choices made, in words.
    pub notes: Vec<String>,
}

impl Scenario {
    /// Read and validate a scenario file (the model's names are checked when the run starts).
    pub fn from_file(path: &Path) -> Result<Scenario, InputError> {
        let raw: raw::Scenario = read_json(path)?;
        let file = path.display().to_string();
        let err = |p: &str, m: String| InputError::at(&file, p, K::Invalid(m));
        let positive = |v: f64, p: &str| -> Result<f64, InputError> {
            if v.is_finite() && v > 0.0 {
                Ok(v)
            } else {
                Err(err(p, format!("must be a finite number > 0, got {v}")))
            }
        };
        let duration = positive(raw.duration, "$.duration")?;
        let plant_step = positive(raw.plant_step.unwrap_or(1e-4), "$.plant_step")?;
        let sample_rate = positive(raw.sample_rate.unwrap_or(1000.0), "$.sample_rate")?;
        if plant_step > 1.0 / sample_rate {
            return Err(err(
                "$.plant_step",
                format!(
                    "the plant step {plant_step} s is longer than the sample interval {} s",
                    1.0 / sample_rate
                ),
            ));
        }
        let parse = |src: &str, p: String| -> Result<Expr, InputError> {
            let e = Expr::parse(src).map_err(|e| {
                InputError::at(&file, &p, K::Parse(e.message.clone())).with_column(e.column)
            })?;
            if let Some(n) = e.names().into_iter().find(|n| n != "t") {
                let col = lda_synth::expr::name_column(src, &n).unwrap_or(1);
                return Err(InputError::at(
                    &file,
                    &p,
                    K::Invalid(format!("`{n}`: scenario expressions may use only `t`")),
                )
                .with_column(col));
            }
            Ok(e)
        };
        let signals = raw
            .signals
            .iter()
            .map(|(n, e)| Ok((n.clone(), parse(&e.0, format!("$.signals.{n}"))?)))
            .collect::<Result<_, InputError>>()?;
        let mut faults = Vec::new();
        for (i, f) in raw.faults.iter().enumerate() {
            let p = format!("$.faults[{i}]");
            if !(f.start.is_finite() && f.end.is_finite() && f.start < f.end) {
                return Err(err(
                    &p,
                    format!("needs start < end, got {} and {}", f.start, f.end),
                ));
            }
            faults.push(FaultSchedule {
                fault: f.fault.clone(),
                start: f.start,
                end: f.end,
                size: parse(&f.size.0, format!("{p}.size"))?,
                size_src: f.size.0.clone(),
            });
        }
        for (n, s) in &raw.sensors {
            for (what, v) in [("noise", s.noise), ("bias", s.bias), ("quantum", s.quantum)] {
                if !v.is_finite() || (what != "bias" && v < 0.0) {
                    return Err(err(
                        &format!("$.sensors.{n}.{what}"),
                        format!("invalid value {v}"),
                    ));
                }
            }
        }
        raw.controller
            .validate()
            .map_err(|(field, m)| err(&format!("$.controller.{field}"), m))?;
        let base = path.parent().unwrap_or(Path::new("."));
        Ok(Scenario {
            file: file.clone(),
            name: raw.name,
            description: raw.description,
            model: base.join(&raw.model),
            duration,
            plant_step,
            sample_rate,
            observer_substeps: raw.observer_substeps.unwrap_or(1).max(1),
            initial_state: raw.initial_state,
            signals,
            controller: ControllerSpec::Servo(raw.controller),
            faults,
            sensors: raw.sensors,
            variants: raw
                .variants
                .unwrap_or_else(|| vec![Variant::Exact, Variant::Frozen]),
            notes: raw.notes,
        })
    }
}

/// The controller of a scenario, as configured.
#[derive(Debug, Clone)]
pub enum ControllerSpec {
    /// The cascade servo of section 5 (`controller` without a `kind`).
    Servo(ServoGains),
}

impl ControllerSpec {
    /// The controller for `model`.
    ///
    /// # Errors
    /// The model lacks what the controller reads.
    pub fn build(&self, model: &Model) -> Result<Box<dyn Controller>, ControllerError> {
        match self {
            ControllerSpec::Servo(g) => Ok(Box::new(Servo::new(model, g)?)),
        }
    }
}
