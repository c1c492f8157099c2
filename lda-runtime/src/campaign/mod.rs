//! Monte Carlo campaigns: one scenario run many times with sensor imperfections, plant
//! parameters and fault sizes drawn run by run, the runs in parallel (rayon), and the
//! quantiles of every metric over the runs.
//!
//! A campaign file (format: `models/campaigns/README.md`) names a scenario and gives
//! distributions ([`Distribution`]) for the numeric fields of its sensors, for the plant's
//! parameters and for the sizes of its faults. Run i's seed comes from the campaign seed and
//! i only ([`draw::run_seed`]), and every drawn value from that seed and the quantity's key,
//! so a run is the same whichever shard of a campaign runs it ([`Shard`]); shards merge into
//! the summary one job would have written ([`files::merge`]). Each run is
//! [`crate::simulate::run_recorded`] with the generic runtime observers, no trace file, only
//! its metrics kept ([`summary`]); a [`Predictor`] may put the analysis's prediction beside
//! each measurement.

pub mod draw;
pub mod files;
pub mod summary;

pub use draw::Distribution;

use crate::budget::Limits;
use crate::scenario::{Scenario, Sensor};
use crate::sensors::MAX_DELAY;
use crate::simulate::{run_recorded, runtime_banks, ErrorClass, Outcome, RunError, RunOptions};
use indexmap::IndexMap;
use lda_synth::error::{InputError, InputErrorKind as K};
use lda_synth::expr::Expr;
use lda_synth::input::{self, InputLimits};
use lda_synth::{Analysis, Design, Model};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

/// What the analysis predicts for one run of a campaign.
pub trait Predictor: Sync {
    /// Predicted RMS error of each fault's size estimate (by fault name, in the size's unit) for the run of `scenario`.
    fn predict(&self, scenario: &Scenario) -> Result<IndexMap<String, f64>, String>;
}

/// The most runs a campaign may have.
pub const MAX_RUNS: u64 = 1_000_000;

/// Why a campaign could not be read, run or merged.
#[derive(Debug, thiserror::Error)]
pub enum CampaignError {
    /// The campaign file, its scenario or its model is wrong.
    #[error(transparent)]
    Input(#[from] InputError),
    /// The scenario's model has no observers to run.
    #[error("{file}: {message}")]
    Design {
        /// The model file.
        file: String,
        /// Why.
        message: String,
    },
    /// A value drawn for a run cannot be used.
    #[error("{file}: {path}: run {index}: {message}")]
    Draw {
        /// The campaign file.
        file: String,
        /// JSON path of the quantity.
        path: String,
        /// Run index.
        index: u64,
        /// Why.
        message: String,
    },
    /// A run could not start (or its recorder failed).
    #[error("run {index} (seed {seed}): {source}")]
    Run {
        /// Run index.
        index: u64,
        /// Its seed.
        seed: u64,
        /// Cause.
        source: RunError,
    },
    /// The predictor refused a run.
    #[error("run {index}: the prediction failed: {message}")]
    Predict {
        /// Run index.
        index: u64,
        /// Its message.
        message: String,
    },
    /// An option (`--runs`, `--shard`) or the folders to merge do not fit.
    #[error("{0}")]
    Usage(String),
    /// A file could not be read or written.
    #[error("{path}: {message}")]
    Io {
        /// The file.
        path: String,
        /// Cause.
        message: String,
    },
    /// The caller stopped the campaign.
    #[error("the campaign was interrupted")]
    Stopped,
}

impl CampaignError {
    /// The kind of failure, for exit statuses.
    pub fn class(&self) -> ErrorClass {
        match self {
            CampaignError::Run { source, .. } => source.class(),
            CampaignError::Io { .. } => ErrorClass::Io,
            CampaignError::Stopped => ErrorClass::Stopped,
            _ => ErrorClass::Input,
        }
    }
}

/// A numeric field of a sensor that a campaign may draw.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SensorField {
    /// White-noise standard deviation.
    Noise,
    /// Offset at t = 0.
    Bias,
    /// Random-walk rate of the bias.
    Drift,
    /// Quantization step.
    Quantum,
    /// Delay in samples (the draw rounded).
    Delay,
}

impl SensorField {
    /// Every field, in the order of the file format.
    pub const ALL: [SensorField; 5] = [
        SensorField::Noise,
        SensorField::Bias,
        SensorField::Drift,
        SensorField::Quantum,
        SensorField::Delay,
    ];

    /// The name in files.
    pub fn name(self) -> &'static str {
        match self {
            SensorField::Noise => "noise",
            SensorField::Bias => "bias",
            SensorField::Drift => "drift",
            SensorField::Quantum => "quantum",
            SensorField::Delay => "delay",
        }
    }

    fn get(self, s: &Sensor) -> f64 {
        match self {
            SensorField::Noise => s.noise,
            SensorField::Bias => s.bias,
            SensorField::Drift => s.drift,
            SensorField::Quantum => s.quantum,
            SensorField::Delay => s.delay as f64,
        }
    }

    /// Set the field to `v`; the value set (a delay rounded), or why it cannot be.
    fn set(self, s: &mut Sensor, v: f64) -> Result<f64, String> {
        match self {
            SensorField::Noise => s.noise = v,
            SensorField::Bias => s.bias = v,
            SensorField::Drift => s.drift = v,
            SensorField::Quantum => s.quantum = v,
            SensorField::Delay => {
                let d = v.round();
                if !(0.0..=MAX_DELAY as f64).contains(&d) {
                    return Err(format!(
                        "a delay of {v} samples (rounded {d}) is not within 0 to {MAX_DELAY}"
                    ));
                }
                s.delay = d as usize;
                return Ok(d);
            }
        }
        Ok(v)
    }
}

/// What a drawn value replaces in the scenario.
#[derive(Debug, Clone, PartialEq)]
pub enum Target {
    /// A field of an output's sensor.
    Sensor {
        /// The output.
        output: String,
        /// The field.
        field: SensorField,
    },
    /// A parameter of the simulated plant (`$.plant.parameters` of the scenario).
    Parameter(String),
    /// The constant size of every schedule entry of a fault.
    FaultSize(String),
}

/// One drawn quantity of a campaign.
#[derive(Debug, Clone, PartialEq)]
pub struct Quantity {
    /// Its key in run records and the summary, e.g. `sensors.I.noise`.
    pub key: String,
    /// Its JSON path in the campaign file, e.g. `$.sensors.I.noise`.
    pub path: String,
    /// What it replaces.
    pub target: Target,
    /// How it is drawn.
    pub distribution: Distribution,
    /// The scenario's value, which `relative_normal` scales.
    pub nominal: f64,
}

/// The number of runs a campaign runs at once (rayon's threads: `RAYON_NUM_THREADS`, else
/// one per core).
pub fn threads() -> usize {
    rayon::current_num_threads()
}

/// FNV-1a, 64 bits: the content hashes of `campaign.json` and the streams of the draws.
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// The content hashes of the files a campaign reads (FNV-1a 64, hex).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Hashes {
    /// The campaign file.
    pub campaign: String,
    /// Its scenario.
    pub scenario: String,
    /// The scenario's model.
    pub model: String,
    /// The plant's model file, where the scenario names one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plant_model: Option<String>,
}

/// A share of a campaign's runs: the indices k with k mod `count` = `index` − 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// Which share, from 1.
    pub index: u64,
    /// Of how many.
    pub count: u64,
}

impl Shard {
    /// Read `i/n` (1 ≤ i ≤ n).
    pub fn parse(s: &str) -> Result<Shard, String> {
        let bad = || format!("--shard {s}: expected i/n with 1 ≤ i ≤ n, e.g. 2/4");
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count): (u64, u64) = (
            i.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if index == 0 || index > count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }

    /// Its run indices among `runs`.
    pub fn indices(self, runs: u64) -> Vec<u64> {
        (self.index - 1..runs)
            .step_by(self.count as usize)
            .collect()
    }
}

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

/// A campaign read and checked, with its scenario, model and observers.
#[derive(Debug, Clone)]
pub struct Campaign {
    /// The campaign file as named.
    pub file: String,
    /// Name (the default output folder `campaign-out/<name>`).
    pub name: String,
    /// What it studies.
    pub description: String,
    /// Number of runs.
    pub runs: u64,
    /// Seed of every run's seed.
    pub seed: u64,
    /// Every run without faults (false-alarm studies).
    pub fault_free: bool,
    /// The drawn quantities, in file order.
    pub quantities: Vec<Quantity>,
    /// The base scenario.
    pub scenario: Scenario,
    /// The scenario's file, resolved against the campaign file's folder.
    pub scenario_file: PathBuf,
    /// The scenario's model.
    pub model: Model,
    /// Its observers.
    pub design: Design,
    /// Content hashes of the files read.
    pub hashes: Hashes,
    /// Choices made, in words.
    pub notes: Vec<String>,
}

/// One run of a campaign: its seed, what it drew and the scenario it runs.
#[derive(Debug, Clone)]
pub struct RunPlan {
    /// Run index, from 0.
    pub index: u64,
    /// Its seed (also its sensors' seed).
    pub seed: u64,
    /// The values drawn, as run records hold them (`{"sensors": {"I": {"noise": …}}, …}`).
    pub drawn: Value,
    /// The base scenario with the drawn values.
    pub scenario: Scenario,
}

/// What a running campaign reports and asks, shared by the runs in parallel.
pub struct Hooks<'a> {
    /// Called as each run ends, with its index.
    pub done: &'a (dyn Fn(u64) + Sync),
    /// Asked every 1000 samples of every run: `true` stops the campaign
    /// ([`CampaignError::Stopped`]).
    pub stop: &'a (dyn Fn() -> bool + Sync),
}

fn hash_of(path: &Path) -> Result<String, InputError> {
    let text = input::read_text(path, InputLimits::default())?;
    Ok(format!("{:016x}", fnv1a64(text.as_bytes())))
}

impl Campaign {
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

    /// Set the number of runs (`--runs`).
    ///
    /// # Errors
    /// Not within 1 to [`MAX_RUNS`].
    pub fn set_runs(&mut self, runs: u64) -> Result<(), CampaignError> {
        check_runs(runs).map_err(|m| CampaignError::Usage(format!("--runs {runs}: {m}")))?;
        self.runs = runs;
        Ok(())
    }

    /// The plan of run `index`: its seed, its draws applied to the scenario.
    ///
    /// # Errors
    /// A drawn value cannot be used (a negative noise, a sensor `Sensor::validate` refuses).
    pub fn plan(&self, index: u64) -> Result<RunPlan, CampaignError> {
        let seed = draw::run_seed(self.seed, index);
        let mut s = self.scenario.clone();
        s.seed = seed;
        if self.fault_free {
            s.faults.clear();
        }
        let mut drawn = serde_json::Map::new();
        let draw_err = |q: &Quantity, message: String| CampaignError::Draw {
            file: self.file.clone(),
            path: q.path.clone(),
            index,
            message,
        };
        for q in &self.quantities {
            let v = q.distribution.draw(q.nominal, seed, &q.key);
            if !v.is_finite() {
                return Err(draw_err(q, format!("the value drawn is {v}")));
            }
            let applied = apply(&mut s, &q.target, v).map_err(|m| draw_err(q, m))?;
            insert(&mut drawn, &q.key, applied);
        }
        for (output, sensor) in &s.sensors {
            sensor.validate().map_err(|(f, m)| CampaignError::Draw {
                file: self.file.clone(),
                path: format!("$.sensors.{output}"),
                index,
                message: format!("the sensor drawn is refused: {f} {m}"),
            })?;
        }
        Ok(RunPlan {
            index,
            seed,
            drawn: Value::Object(drawn),
            scenario: s,
        })
    }

    /// Run the runs `indices` in parallel, every draw checked first; one JSON record per run
    /// (a line of `runs.jsonl`), in the order of `indices`.
    ///
    /// A run whose values stop being finite is recorded with its `failure`; any other error
    /// of a run stops the campaign.
    ///
    /// # Errors
    /// A draw cannot be used; a run cannot start; the predictor fails; `hooks.stop`.
    pub fn run(
        &self,
        indices: &[u64],
        predictor: Option<&dyn Predictor>,
        hooks: &Hooks<'_>,
    ) -> Result<Vec<String>, CampaignError> {
        for &i in indices {
            self.plan(i)?;
        }
        let abort = AtomicBool::new(false);
        let results: Vec<Result<String, CampaignError>> = indices
            .par_iter()
            .map(|&i| {
                let r = self.run_one(i, predictor, hooks, &abort);
                if r.is_err() {
                    abort.store(true, Ordering::SeqCst);
                } else {
                    (hooks.done)(i);
                }
                r
            })
            .collect();
        first_error(results)
    }

    fn run_one(
        &self,
        index: u64,
        predictor: Option<&dyn Predictor>,
        hooks: &Hooks<'_>,
        abort: &AtomicBool,
    ) -> Result<String, CampaignError> {
        let stopped = || (hooks.stop)() || abort.load(Ordering::SeqCst);
        if stopped() {
            return Err(CampaignError::Stopped);
        }
        let plan = self.plan(index)?;
        let predicted = predictor
            .map(|p| p.predict(&plan.scenario))
            .transpose()
            .map_err(|message| CampaignError::Predict { index, message })?;
        let run_err = |source| CampaignError::Run {
            index,
            seed: plan.seed,
            source,
        };
        let mut banks = runtime_banks(&plan.scenario, &self.design).map_err(run_err)?;
        let mut go_on = |_: f64| !stopped();
        let options = RunOptions {
            limits: Limits::default(),
            decimate: 1,
            recorder: None,
            progress: &mut go_on,
        };
        let outcome = run_recorded(&plan.scenario, &self.model, &mut banks, options);
        let (outcome, failure) = match outcome {
            Ok(o) => (Some(o), None),
            Err(RunError::Stopped) => return Err(CampaignError::Stopped),
            Err(e) if e.class() == ErrorClass::Numerical => (None, Some(e.to_string())),
            Err(e) => return Err(run_err(e)),
        };
        record(&plan, outcome.as_ref(), predicted.as_ref(), failure)
    }
}

/// One line of `runs.jsonl`.
#[derive(Serialize)]
struct Record<'a> {
    index: u64,
    seed: u64,
    drawn: &'a Value,
    #[serde(skip_serializing_if = "Option::is_none")]
    metrics: Option<&'a IndexMap<String, IndexMap<String, crate::metrics::FaultMetrics>>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    predicted_rms_error: Option<&'a IndexMap<String, f64>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    failure: Option<String>,
}

fn record(
    plan: &RunPlan,
    outcome: Option<&Outcome>,
    predicted: Option<&IndexMap<String, f64>>,
    failure: Option<String>,
) -> Result<String, CampaignError> {
    let r = Record {
        index: plan.index,
        seed: plan.seed,
        drawn: &plan.drawn,
        metrics: outcome.map(|o| &o.metrics.variants),
        predicted_rms_error: predicted,
        failure,
    };
    serde_json::to_string(&r).map_err(|e| CampaignError::Io {
        path: "runs.jsonl".into(),
        message: format!("cannot write run {}: {e}", plan.index),
    })
}

/// The records if every run succeeded; else the error of the lowest index that is not a
/// stop (runs stopped because another failed say nothing), or the stop.
fn first_error(results: Vec<Result<String, CampaignError>>) -> Result<Vec<String>, CampaignError> {
    let mut stopped = false;
    let mut lines = Vec::with_capacity(results.len());
    for r in results {
        match r {
            Ok(line) => lines.push(line),
            Err(CampaignError::Stopped) => stopped = true,
            Err(e) => return Err(e),
        }
    }
    if stopped {
        return Err(CampaignError::Stopped);
    }
    Ok(lines)
}

/// Put the drawn value `v` into the scenario `s`; the value as applied.
fn apply(s: &mut Scenario, target: &Target, v: f64) -> Result<f64, String> {
    match target {
        Target::Sensor { output, field } => {
            field.set(s.sensors.entry(output.clone()).or_default(), v)
        }
        Target::Parameter(name) => {
            s.plant.parameters.insert(name.clone(), v);
            Ok(v)
        }
        Target::FaultSize(name) => {
            for f in s.faults.iter_mut().filter(|f| &f.fault == name) {
                f.size = Expr::Num(v);
                f.size_src = v.to_string();
            }
            Ok(v)
        }
    }
}

/// `drawn[a][b][c] = v` for the key `a.b.c` (the last dot splits off the field).
fn insert(drawn: &mut serde_json::Map<String, Value>, key: &str, v: f64) {
    let (group, rest) = key.split_once('.').unwrap_or((key, ""));
    let entry = drawn
        .entry(group.to_string())
        .or_insert_with(|| Value::Object(Default::default()));
    let Value::Object(map) = entry else {
        return;
    };
    match rest.rsplit_once('.') {
        Some((name, field)) => {
            let inner = map
                .entry(name.to_string())
                .or_insert_with(|| Value::Object(Default::default()));
            if let Value::Object(inner) = inner {
                inner.insert(field.to_string(), serde_json::json!(v));
            }
        }
        None => {
            map.insert(rest.to_string(), serde_json::json!(v));
        }
    }
}

/// The runs are within 1 to [`MAX_RUNS`].
fn check_runs(runs: u64) -> Result<(), String> {
    if (1..=MAX_RUNS).contains(&runs) {
        Ok(())
    } else {
        Err(format!("must be 1 to {MAX_RUNS}, got {runs}"))
    }
}

/// The name is a folder name: letters, digits, `-`, `_`, `.`, not starting with `.`.
fn check_name(name: &str) -> Result<(), String> {
    let ok = !name.is_empty()
        && !name.starts_with('.')
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'));
    if ok {
        Ok(())
    } else {
        Err(format!(
            "`{name}` names the output folder: use letters, digits, `-`, `_` and `.` (not first)"
        ))
    }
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
        let distribution = Distribution::from_json(v).map_err(|m| self.err(&path, m))?;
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
