//! Reading a campaign file: its fields, its scenario, model and observers, every name
//! checked against them, and the distributions read ([`Distribution::from_json`]).

use super::draw::fnv1a64;
use super::{
    Campaign, CampaignError, Distribution, Hashes, Quantity, SensorField, Target, MAX_RUNS,
};
use crate::run::scenario::Scenario;
use indexmap::IndexMap;
use lda_synth::input::error::{InputError, InputErrorKind as K};
use lda_synth::input::{self, InputLimits};
use lda_synth::{Analysis, Design, Model};
use serde::Deserialize;
use serde_json::Value;
use std::path::{Path, PathBuf};

mod raw {
    use super::*;

    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Campaign {
        pub name: String,
        #[serde(default)]
        pub description: String,
        pub scenario: String,
        pub runs: u64,
        #[serde(default)]
        pub seed: Option<u64>,
        #[serde(default)]
        pub sensors: IndexMap<String, Sensor>,
        #[serde(default)]
        pub parameters: IndexMap<String, Value>,
        #[serde(default)]
        pub faults: IndexMap<String, Fault>,
        #[serde(default)]
        pub fault_free: bool,
        #[serde(default)]
        pub notes: Vec<String>,
    }

    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Sensor {
        pub noise: Option<Value>,
        pub bias: Option<Value>,
        pub drift: Option<Value>,
        pub quantum: Option<Value>,
        pub delay: Option<Value>,
    }

    impl Sensor {
        pub fn field(&self, f: SensorField) -> Option<&Value> {
            match f {
                SensorField::Noise => self.noise.as_ref(),
                SensorField::Bias => self.bias.as_ref(),
                SensorField::Drift => self.drift.as_ref(),
                SensorField::Quantum => self.quantum.as_ref(),
                SensorField::Delay => self.delay.as_ref(),
            }
        }
    }

    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Fault {
        pub size: Value,
    }
}

fn hash_of(path: &Path) -> Result<String, InputError> {
    let text = input::read_text(path, InputLimits::default())?;
    Ok(format!("{:016x}", fnv1a64(text.as_bytes())))
}

impl Campaign {
    /// Set the number of runs (`--runs`).
    ///
    /// # Errors
    /// Not within 1 to [`MAX_RUNS`].
    pub fn set_runs(&mut self, runs: u64) -> Result<(), CampaignError> {
        check_runs(runs).map_err(|m| CampaignError::Usage(format!("--runs {runs}: {m}")))?;
        self.runs = runs;
        Ok(())
    }

    /// Read and check a campaign file (`-`: standard input), its scenario and model, and
    /// design the model's observers.
    ///
    /// # Errors
    /// The file, the scenario or the model is wrong (naming the file and the JSON path); a
    /// distribution names what the scenario does not have; the model has no observers.
    pub fn from_file(path: &Path) -> Result<Campaign, CampaignError> {
        let file = input::display_name(path);
        let text = input::read_text(path, InputLimits::default())?;
        let raw: raw::Campaign = input::parse_json(&text, &file)?;
        let err = |p: &str, m: String| InputError::at(&file, p, K::Invalid(m));
        check_name(&raw.name).map_err(|m| err("$.name", m))?;
        check_runs(raw.runs).map_err(|m| err("$.runs", m))?;
        let scenario_file = scenario_path(path, &raw.scenario).map_err(|m| err("$.scenario", m))?;
        let scenario = Scenario::from_file(&scenario_file)?;
        let model = Model::from_file(&scenario.model)?;
        let design = Analysis::of(&model)
            .and_then(|a| Design::new(&a))
            .map_err(|e| CampaignError::Design {
                file: model.file.clone(),
                message: e.to_string(),
            })?;
        let plant = plant_parameters(&scenario, &model)?;
        let hashes = Hashes {
            campaign: format!("{:016x}", fnv1a64(text.as_bytes())),
            scenario: hash_of(&scenario_file)?,
            model: hash_of(&scenario.model)?,
            plant_model: scenario.plant.model.as_deref().map(hash_of).transpose()?,
        };
        let context = Context {
            file: &file,
            scenario: &scenario,
            model: &model,
            plant: &plant,
        };
        let quantities = context.quantities(&raw)?;
        Ok(Campaign {
            file: file.clone(),
            name: raw.name,
            description: raw.description,
            runs: raw.runs,
            seed: raw.seed.unwrap_or(1),
            fault_free: raw.fault_free,
            quantities,
            scenario,
            scenario_file,
            model,
            design,
            hashes,
            notes: raw.notes,
        })
    }
}

/// The runs are within 1 to [`MAX_RUNS`].
pub(super) fn check_runs(runs: u64) -> Result<(), String> {
    if (1..=MAX_RUNS).contains(&runs) {
        Ok(())
    } else {
        Err(format!("must be 1 to {MAX_RUNS}, got {runs}"))
    }
}

/// The name is a folder name: letters, digits, `-`, `_`, `.`, not starting with `.`, short
/// enough for an output folder ([`crate::out::staging::check_name`]).
fn check_name(name: &str) -> Result<(), String> {
    let ok = !name.is_empty()
        && !name.starts_with('.')
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'));
    if !ok {
        return Err(format!(
            "`{name}` names the output folder: use letters, digits, `-`, `_` and `.` (not first)"
        ));
    }
    crate::out::staging::check_name(name).map_err(|m| format!("names the output folder: {m}"))
}

/// The campaign's `scenario` against the campaign file's folder (the current directory
/// for a campaign read from standard input).
fn scenario_path(campaign: &Path, scenario: &str) -> Result<PathBuf, String> {
    if input::is_stdin(Path::new(scenario)) {
        return Err("the scenario must be a file; `-` (standard input) is not allowed here".into());
    }
    if input::is_stdin(campaign) {
        return Ok(PathBuf::from(scenario));
    }
    Ok(campaign.parent().unwrap_or(Path::new(".")).join(scenario))
}

/// The simulated plant's parameter values: its model file's (the scenario's `plant.model`,
/// else the model), with the scenario's `plant.parameters`.
fn plant_parameters(s: &Scenario, model: &Model) -> Result<IndexMap<String, f64>, CampaignError> {
    let other = s.plant.model.as_deref().map(Model::from_file).transpose()?;
    let pm = other.as_ref().unwrap_or(model);
    let mut out: IndexMap<String, f64> = pm
        .parameters
        .iter()
        .map(|q| (q.name.clone(), q.value))
        .collect();
    for (n, v) in &s.plant.parameters {
        out.insert(n.clone(), *v);
    }
    Ok(out)
}

/// What a campaign file's names are checked against.
struct Context<'a> {
    file: &'a str,
    scenario: &'a Scenario,
    model: &'a Model,
    plant: &'a IndexMap<String, f64>,
}

impl Context<'_> {
    fn err(&self, path: &str, m: String) -> InputError {
        InputError::at(self.file, path, K::Invalid(m))
    }

    fn quantity(
        &self,
        key: String,
        target: Target,
        v: &Value,
        nominal: f64,
    ) -> Result<Quantity, InputError> {
        let path = format!("$.{key}");
        let distribution =
            Distribution::from_json(v).map_err(|e| self.err(&path, e.to_string()))?;
        if distribution.is_relative() && nominal == 0.0 {
            return Err(self.err(
                &path,
                "relative_normal draws nominal·(1 + sd·N(0, 1)), and the scenario's value here is 0: give an absolute distribution".into(),
            ));
        }
        Ok(Quantity {
            key,
            path,
            target,
            distribution,
            nominal,
        })
    }

    fn quantities(&self, raw: &raw::Campaign) -> Result<Vec<Quantity>, InputError> {
        let mut out = Vec::new();
        for (output, sensor) in &raw.sensors {
            self.check_output(output)?;
            let base = self
                .scenario
                .sensors
                .get(output)
                .cloned()
                .unwrap_or_default();
            for f in SensorField::ALL {
                if let Some(v) = sensor.field(f) {
                    let target = Target::Sensor {
                        output: output.clone(),
                        field: f,
                    };
                    let key = format!("sensors.{output}.{}", f.name());
                    out.push(self.quantity(key, target, v, f.get(&base))?);
                }
            }
        }
        for (name, v) in &raw.parameters {
            let nominal = self.check_parameter(name)?;
            let key = format!("parameters.{name}");
            out.push(self.quantity(key, Target::Parameter(name.clone()), v, nominal)?);
        }
        if raw.fault_free && !raw.faults.is_empty() {
            return Err(self.err(
                "$.faults",
                "a fault-free campaign runs without faults: remove `faults` or set `fault_free` to false".into(),
            ));
        }
        for (name, f) in &raw.faults {
            let nominal = self.check_fault(name)?;
            let key = format!("faults.{name}.size");
            out.push(self.quantity(key, Target::FaultSize(name.clone()), &f.size, nominal)?);
        }
        Ok(out)
    }

    fn check_output(&self, output: &str) -> Result<(), InputError> {
        if self.model.outputs.iter().any(|o| o == output) {
            return Ok(());
        }
        let hint =
            lda_synth::model::suggestion(output, self.model.outputs.iter().map(String::as_str));
        Err(self.err(
            &format!("$.sensors.{output}"),
            format!("`{output}` is not an output of {}{hint}", self.model.file),
        ))
    }

    fn check_parameter(&self, name: &str) -> Result<f64, InputError> {
        self.plant.get(name).copied().ok_or_else(|| {
            let hint = lda_synth::model::suggestion(name, self.plant.keys().map(String::as_str));
            self.err(
                &format!("$.parameters.{name}"),
                format!("`{name}` is not a parameter of the simulated plant{hint}"),
            )
        })
    }

    /// The fault's constant size in the scenario.
    fn check_fault(&self, name: &str) -> Result<f64, InputError> {
        let path = format!("$.faults.{name}");
        let entries: Vec<_> = self
            .scenario
            .faults
            .iter()
            .filter(|f| f.fault == name)
            .collect();
        let Some(first) = entries.first() else {
            let names: Vec<&str> = self
                .scenario
                .faults
                .iter()
                .map(|f| f.fault.as_str())
                .collect();
            return Err(self.err(
                &path,
                format!(
                    "the scenario {} schedules no fault `{name}` (its faults: {}); a campaign draws the sizes of the scenario's faults",
                    self.scenario.file,
                    if names.is_empty() { "none".into() } else { names.join(", ") }
                ),
            ));
        };
        for f in &entries {
            if !f.size.names().is_empty() {
                return Err(self.err(
                    &path,
                    format!(
                        "the scenario {} gives `{name}` the size `{}`, which varies in time; a campaign draws constant sizes",
                        self.scenario.file, f.size_src
                    ),
                ));
            }
        }
        Ok(first.size.eval(&|_| None).unwrap_or(0.0))
    }
}
