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
//! [`crate::run::simulate::run_recorded`] with the generic runtime observers, no trace file, only
//! its metrics kept ([`summary`]); a [`Predictor`] may put the analysis's prediction beside
//! each measurement. Records stream a batch at a time ([`Campaign::run_each`],
//! [`files::Writer`]) into `runs.jsonl` and a summary that spills its values to disk, so
//! that memory does not grow with the runs; [`Campaign::work`] says and bounds a campaign's
//! RK4 steps before it starts.

pub mod draw;
pub mod files;
mod predict;
mod read;
mod run;
pub mod summary;

pub use draw::{fnv1a64, Distribution, DistributionError};
pub use run::{Work, BATCH, MAX_STEPS};

use crate::run::scenario::{Scenario, Sensor};
use crate::run::simulate::{ErrorClass, RunError};
use crate::sim::sensors::MAX_DELAY;
use indexmap::IndexMap;
use lda_synth::input::error::InputError;
use lda_synth::lang::expr::Expr;
use lda_synth::{Design, Model};
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::path::PathBuf;

/// Why a [`Predictor`] could not predict or complete a run: the implementer's own error.
pub type PredictorError = Box<dyn std::error::Error + Send + Sync>;

/// What the analysis predicts for one run of a campaign.
pub trait Predictor: Sync {
    /// Predicted RMS error of each fault's size estimate (by fault name, in the size's unit)
    /// for the run of `scenario`.
    ///
    /// # Errors
    /// What could not be predicted.
    fn predict(&self, scenario: &Scenario) -> Result<IndexMap<String, f64>, PredictorError>;

    /// Complete a run's scenario before it runs (e.g. the detection thresholds its sensors
    /// give for the scenario's false-alarm rate); by default nothing.
    ///
    /// # Errors
    /// What could not be completed.
    fn prepare(&self, scenario: &mut Scenario) -> Result<(), PredictorError> {
        let _ = scenario;
        Ok(())
    }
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
        (self.index.max(1) - 1..runs)
            .step_by(self.count.max(1) as usize)
            .collect()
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

impl Campaign {
    /// The files the campaign reads: itself (as `path`), its scenario, the scenario's
    /// model and the plant's (what its output folder must not contain).
    pub fn inputs<'a>(
        &'a self,
        path: &'a std::path::Path,
    ) -> Vec<(&'static str, &'a std::path::Path)> {
        let mut out = vec![
            ("campaign", path),
            ("scenario", self.scenario_file.as_path()),
        ];
        out.extend(self.scenario.files());
        out
    }

    /// `$.sensors.<output>.<field>` where the campaign draws that field, else the sensor's.
    fn sensor_path(&self, output: &str, field: &str) -> String {
        let path = format!("$.sensors.{output}.{field}");
        if self.quantities.iter().any(|q| q.path == path) {
            path
        } else {
            format!("$.sensors.{output}")
        }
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
                path: self.sensor_path(output, f),
                index,
                message: format!("the sensor drawn is refused: {f}: {m}"),
            })?;
        }
        Ok(RunPlan {
            index,
            seed,
            drawn: Value::Object(drawn),
            scenario: s,
        })
    }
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
