//! Scenario files: which model, how long, which signals, controller, faults, sensors,
//! observer variants and detection thresholds — everything a run needs besides the model
//! itself.
//!
//! The format is documented in `models/scenarios/README.md`. Expressions are in the model's
//! expression language with `t` (seconds) as the only free name; paths are relative to the
//! scenario file. Errors name the file and the JSON path.

use crate::observe::observer::Variant;
use crate::sim::control::{ControllerSpec, RawController};
pub use crate::sim::sensors::Sensor;
use indexmap::IndexMap;
use lda_kernel::Alarm;
use lda_synth::input::error::{InputError, InputErrorKind as K};
use lda_synth::input::{self, InputLimits};
use lda_synth::lang::expr::Expr;
use lda_synth::model::RawEntry;
use serde::Deserialize;
use std::path::{Path, PathBuf};

pub(crate) mod raw {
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
        // A model without signals needs no `"signals": {}`.
        #[serde(default)]
        pub signals: IndexMap<String, RawEntry>,
        pub controller: RawController,
        #[serde(default)]
        pub plant: Option<Plant>,
        #[serde(default)]
        pub faults: Vec<Fault>,
        #[serde(default)]
        pub seed: Option<u64>,
        #[serde(default)]
        pub controller_inputs: Option<ControllerInputs>,
        #[serde(default)]
        pub sensors: IndexMap<String, Sensor>,
        #[serde(default)]
        pub variants: Option<Vec<Variant>>,
        #[serde(default)]
        pub detection: Option<Detection>,
        #[serde(default)]
        pub notes: Vec<String>,
    }

    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Detection {
        #[serde(default)]
        pub thresholds: IndexMap<String, f64>,
        #[serde(default)]
        pub false_alarm: Option<f64>,
        #[serde(default)]
        pub arm_s: Option<f64>,
    }

    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Fault {
        pub fault: String,
        pub start: f64,
        pub end: f64,
        pub size: RawEntry,
    }

    /// The simulated plant, where it is not the model.
    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Plant {
        #[serde(default)]
        pub model: Option<String>,
        #[serde(default)]
        pub parameters: IndexMap<String, f64>,
    }
}

/// The simulated plant, where it differs from the observers' model ([`crate::run::rig`]).
#[derive(Debug, Clone, Default)]
pub struct PlantSpec {
    /// Another model file, resolved against the scenario's folder.
    pub model: Option<PathBuf>,
    /// Parameter values of the plant that replace the model file's.
    pub parameters: IndexMap<String, f64>,
}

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

/// Detection (`$.detection`): every observer raises an alarm where its additive estimate d̂
/// exceeds its fault's threshold ([`lda_kernel::Alarm`]), from `arm_s` on.
///
/// A run needs a threshold for every fault it observes: the file's `thresholds`, or ones the
/// caller fills in before the run from `false_alarm` ([`Detection::resolve`]); a fault with
/// neither stops the run before it starts ([`crate::run::simulate::RunError::Threshold`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    /// Threshold per fault, absolute, in the unit of d̂ (the additive fault of the state
    /// equation: size × regressor). From the file (finite, > 0) or filled by the caller.
    pub thresholds: IndexMap<String, f64>,
    /// The per-sample false-alarm probability asked for (0 < α < 1), for the caller to turn
    /// into the thresholds the file does not give.
    pub false_alarm: Option<f64>,
    /// No alarm before this time (s), default 0: the observers' start transient.
    pub arm_s: f64,
}

impl Detection {
    /// The faults among `faults` that have no threshold yet, in their order.
    pub fn unresolved<'a>(&self, faults: impl IntoIterator<Item = &'a str>) -> Vec<&'a str> {
        faults
            .into_iter()
            .filter(|f| !self.thresholds.contains_key(*f))
            .collect()
    }

    /// Give every fault of `faults` without a threshold the one `rule(fault, α)` computes
    /// from the false-alarm rate α (thresholds already there are kept). Without
    /// `false_alarm` there is nothing to compute from and nothing changes.
    ///
    /// # Errors
    /// The first error of `rule` (the thresholds computed before it are kept).
    pub fn resolve<'a, E>(
        &mut self,
        faults: impl IntoIterator<Item = &'a str>,
        mut rule: impl FnMut(&str, f64) -> Result<f64, E>,
    ) -> Result<(), E> {
        let Some(alpha) = self.false_alarm else {
            return Ok(());
        };
        for f in faults {
            if !self.thresholds.contains_key(f) {
                let h = rule(f, alpha)?;
                self.thresholds.insert(f.to_string(), h);
            }
        }
        Ok(())
    }

    /// The alarm of the observer of `fault`, if it has a threshold.
    pub fn alarm(&self, fault: &str) -> Option<Alarm<f64>> {
        let h = *self.thresholds.get(fault)?;
        Some(Alarm::new(h, self.arm_s))
    }
}

/// What the controller of a run reads (`$.controller_inputs`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ControllerInputs {
    /// The sensors' outputs, as the observers do.
    #[default]
    Measured,
    /// The plant's true outputs: the sensors' imperfections reach the observers only, a
    /// study of the observers' own sensitivity apart from what the closed loop makes of it.
    True,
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
    /// The plant, where it is not the model.
    pub plant: PlantSpec,
    /// Seed of the sensors' random draws (default 1).
    pub seed: u64,
    /// What the controller reads: the sensors' outputs (default) or the true ones.
    pub controller_inputs: ControllerInputs,
    /// Fault schedule.
    pub faults: Vec<FaultSchedule>,
    /// Sensor imperfections per output.
    pub sensors: IndexMap<String, Sensor>,
    /// Observer variants to run.
    pub variants: Vec<Variant>,
    /// Alarms on the estimates (absent: none, and the trace has no alarm columns).
    pub detection: Option<Detection>,
    /// Choices made, in words.
    pub notes: Vec<String>,
}

impl Scenario {
    /// The files a run of the scenario reads besides the scenario itself: its model and
    /// the plant's model file, if any (what an output folder must not contain).
    pub fn files(&self) -> Vec<(&'static str, &Path)> {
        let mut out = vec![("model", self.model.as_path())];
        if let Some(plant) = &self.plant.model {
            out.push(("plant model", plant.as_path()));
        }
        out
    }

    /// Read and validate a scenario file (`-`: standard input) within the default
    /// [`InputLimits`]; the model's names are checked when the run starts.
    pub fn from_file(path: &Path) -> Result<Scenario, InputError> {
        Scenario::from_file_with(path, InputLimits::default())
    }

    /// Read and validate a scenario file (`-`: standard input) within `limits`.
    pub fn from_file_with(path: &Path, limits: InputLimits) -> Result<Scenario, InputError> {
        let raw: raw::Scenario = input::read_json_with(path, limits)?;
        let file = input::display_name(path);
        let err = |p: &str, m: String| InputError::at(&file, p, K::Invalid(m));
        let positive = |v: f64, p: &str| -> Result<f64, InputError> {
            if v.is_finite() && v > 0.0 {
                Ok(v)
            } else {
                Err(err(
                    p,
                    format!(
                        "must be a finite number > 0, got {}",
                        lda_synth::input::number::Num(v)
                    ),
                ))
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
                let col = lda_synth::lang::expr::name_column(src, &n).unwrap_or(1);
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
                    format!(
                        "needs start < end, got {} and {}",
                        lda_synth::input::number::Num(f.start),
                        lda_synth::input::number::Num(f.end)
                    ),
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
            s.validate()
                .map_err(|(f, m)| err(&format!("$.sensors.{n}.{f}"), m))?;
        }
        let controller = raw.controller.spec().map_err(|(field, m, column)| {
            let e = err(&format!("$.controller{field}"), m);
            match column {
                Some(c) => e.with_column(c),
                None => e,
            }
        })?;
        let model = model_path(path, &raw.model).map_err(|m| err("$.model", m))?;
        let plant = plant_spec(path, raw.plant, &err)?;
        let detection = raw.detection.map(|d| detection(d, &err)).transpose()?;
        let variants = raw
            .variants
            .unwrap_or_else(|| vec![Variant::Exact, Variant::Frozen]);
        // A variant run twice would name its trace columns twice.
        if let Some(i) = (1..variants.len()).find(|&i| variants[..i].contains(&variants[i])) {
            let m = format!("`{}` is listed twice", variants[i]);
            return Err(err(&format!("$.variants[{i}]"), m));
        }
        Ok(Scenario {
            file: file.clone(),
            name: raw.name,
            description: raw.description,
            model,
            duration,
            plant_step,
            sample_rate,
            observer_substeps: raw.observer_substeps.unwrap_or(1).max(1),
            initial_state: raw.initial_state,
            signals,
            controller,
            plant,
            seed: raw.seed.unwrap_or(1),
            controller_inputs: raw.controller_inputs.unwrap_or_default(),
            faults,
            sensors: raw.sensors,
            variants,
            detection,
            notes: raw.notes,
        })
    }
}

/// The scenario's `model` against the scenario file's folder; for a scenario read from
/// standard input, against the current directory.
fn model_path(scenario: &Path, model: &str) -> Result<PathBuf, String> {
    if input::is_stdin(Path::new(model)) {
        // Standard input holds at most one file: the scenario, or the model given on the
        // command line.
        return Err("the model must be a file; `-` (standard input) is not allowed here".into());
    }
    if input::is_stdin(scenario) {
        return Ok(PathBuf::from(model));
    }
    Ok(scenario.parent().unwrap_or(Path::new(".")).join(model))
}

/// `$.plant`: parameters finite, the model file resolved like the scenario's `model`.
fn plant_spec(
    scenario: &Path,
    raw: Option<raw::Plant>,
    err: &dyn Fn(&str, String) -> InputError,
) -> Result<PlantSpec, InputError> {
    let Some(raw) = raw else {
        return Ok(PlantSpec::default());
    };
    for (n, v) in &raw.parameters {
        if !v.is_finite() {
            return Err(err(
                &format!("$.plant.parameters.{n}"),
                format!("must be finite, got {v}"),
            ));
        }
    }
    let model = raw
        .model
        .map(|m| model_path(scenario, &m).map_err(|m| err("$.plant.model", m)))
        .transpose()?;
    Ok(PlantSpec {
        model,
        parameters: raw.parameters,
    })
}

/// `$.detection`: thresholds finite and > 0, 0 < α < 1, `arm_s` finite and ≥ 0, and
/// thresholds or α to have any (the faults' names are checked when the run starts).
pub(crate) fn detection(
    raw: raw::Detection,
    err: &dyn Fn(&str, String) -> InputError,
) -> Result<Detection, InputError> {
    for (f, &h) in &raw.thresholds {
        if !(h.is_finite() && h > 0.0) {
            return Err(err(
                &format!("$.detection.thresholds.{f}"),
                format!(
                    "must be a finite number > 0 (in the unit of d̂), got {}",
                    lda_synth::input::number::Num(h)
                ),
            ));
        }
    }
    if let Some(a) = raw.false_alarm {
        if !(a > 0.0 && a < 1.0) {
            return Err(err(
                "$.detection.false_alarm",
                format!(
                    "must be a probability per sample, 0 < α < 1, got {}",
                    lda_synth::input::number::Num(a)
                ),
            ));
        }
    }
    let arm_s = raw.arm_s.unwrap_or(0.0);
    if !(arm_s.is_finite() && arm_s >= 0.0) {
        return Err(err(
            "$.detection.arm_s",
            format!(
                "must be a finite time ≥ 0 s, got {}",
                lda_synth::input::number::Num(arm_s)
            ),
        ));
    }
    if raw.thresholds.is_empty() && raw.false_alarm.is_none() {
        return Err(err(
            "$.detection",
            "needs `thresholds` (per fault, in the unit of d̂) or `false_alarm`".into(),
        ));
    }
    Ok(Detection {
        thresholds: raw.thresholds,
        false_alarm: raw.false_alarm,
        arm_s,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scenario_text() -> String {
        let path =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/scenarios/paper-constant.json");
        std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{e}"))
    }

    #[test]
    fn the_model_is_found_from_the_scenario_or_from_the_current_directory() {
        let file = Path::new("models/scenarios/x.json");
        assert_eq!(
            model_path(file, "../servo.json"),
            Ok(PathBuf::from("models/scenarios/../servo.json"))
        );
        // Read from standard input: against the current directory, as written.
        assert_eq!(
            model_path(Path::new("-"), "models/servo.json"),
            Ok(PathBuf::from("models/servo.json"))
        );
        assert_eq!(
            model_path(Path::new("-"), "/abs/m.json"),
            Ok(PathBuf::from("/abs/m.json"))
        );
        // Standard input holds one file.
        assert!(model_path(file, "-").is_err());
        assert!(model_path(Path::new("-"), "-").is_err());
    }

    #[test]
    fn a_repeated_key_in_a_scenario_file_is_refused() {
        let dir = tempfile::TempDir::new().unwrap_or_else(|e| panic!("{e}"));
        let text = scenario_text().replacen(
            "\"duration\": 30.0,",
            "\"duration\": 30.0, \"duration\": 1.0,",
            1,
        );
        assert_ne!(text, scenario_text(), "the duration was planted");
        let path = dir.path().join("s.json");
        std::fs::write(&path, text).unwrap_or_else(|e| panic!("{e}"));
        let e = Scenario::from_file(&path)
            .err()
            .unwrap_or_else(|| panic!("accepted"));
        assert_eq!(e.kind, K::DuplicateKey("duration".into()));
        assert_eq!(e.location.path.as_deref(), Some("$.duration"));
        assert_eq!(e.location.line, Some(5));
    }

    #[test]
    fn a_scenario_file_is_read_within_the_limits_given() {
        let dir = tempfile::TempDir::new().unwrap_or_else(|e| panic!("{e}"));
        let path = dir.path().join("s.json");
        std::fs::write(&path, scenario_text()).unwrap_or_else(|e| panic!("{e}"));
        assert!(Scenario::from_file(&path).is_ok());
        let small = InputLimits { max_bytes: 100 };
        let e = Scenario::from_file_with(&path, small)
            .err()
            .unwrap_or_else(|| panic!("read"));
        assert!(matches!(e.kind, K::TooLarge { limit: 100, .. }), "{e}");
    }
}
