//! What the "Real sensors" section of `lda paper` finds: a documented sensor spec, what it
//! does to the paper's sensor set and to the encoder set by the linear analysis, the
//! analysis beside short Monte Carlo campaigns, the false-alarm rate of the analysis's
//! thresholds, and the sensor-set advice for the servo. The section's text is
//! [`crate::paper::markdown`].

use crate::console::Console;
use crate::failure::{stop_requested, Failure};
use indexmap::IndexMap;
use lda_runtime::campaign::summary::{summarise, Summary};
use lda_runtime::campaign::{Campaign, Hooks, Predictor};
use lda_runtime::predict::prediction::{at_point, read_sensors, Predicted, Trajectory};
use lda_runtime::predict::sensor_sets::{study, Question, Sets};
use lda_runtime::run::scenario::ControllerInputs;
use lda_runtime::sim::sensors::Sensor;
use lda_synth::diagnose::robustness::{robustness, At, Robustness, RobustnessOptions};
use lda_synth::{Analysis, Design, Model};
use std::path::{Path, PathBuf};

/// Runs of each campaign in the report (the full campaigns: `lda campaign`).
pub const RUNS: u64 = 4;
/// The campaigns' sample rate, for the analysis at the operating point.
pub const RATE: f64 = 4000.0;
/// The fault sizes the errors are relative to.
const SIZES: [(&str, f64); 3] = [("d1", 0.02), ("d2", 0.02), ("d3", 0.2)];
/// The candidate sensors of the advice.
pub const CANDIDATES: [&str; 5] = ["a_g", "a_g_dot", "a_m", "a_m_dot", "I"];

/// Everything the section reports.
pub struct RealSensors {
    /// The documented realistic spec: its file, sensors and notes.
    pub spec_path: PathBuf,
    /// Its sensors by output.
    pub spec: IndexMap<String, Sensor>,
    /// Its notes, one per sensor.
    pub notes: Vec<String>,
    /// The fault sizes the errors are relative to.
    pub sizes: IndexMap<String, f64>,
    /// The paper's sensor set and the encoder set under the spec.
    pub structures: Vec<Structure>,
    /// The analysis beside Monte Carlo campaigns.
    pub monte_carlo: MonteCarlo,
    /// The false alarms of the analysis's thresholds.
    pub false_alarms: FalseAlarms,
    /// The sensor-set advice for the servo, per spec.
    pub advice: Advice,
}

/// One model's observers under the spec, by the linear analysis at the operating point.
pub struct Structure {
    /// The model file.
    pub path: PathBuf,
    /// Its outputs.
    pub outputs: Vec<String>,
    /// Per fault the order of its observer (0: none).
    pub orders: IndexMap<String, usize>,
    /// What each output's bias does.
    pub robustness: Robustness,
    /// The predicted error under the spec, per fault.
    pub predicted: IndexMap<String, Predicted>,
}

/// [`RUNS`] runs of a campaign, as the drive is and with the controller reading the true
/// outputs.
pub struct MonteCarlo {
    /// The campaign file.
    pub path: PathBuf,
    /// The runs the file asks for.
    pub runs_in_file: u64,
    /// The controller reads the sensors.
    pub as_driven: Summary,
    /// The controller reads the true outputs.
    pub true_outputs: Summary,
}

/// [`RUNS`] fault-free runs with the analysis's thresholds.
pub struct FalseAlarms {
    /// The campaign file.
    pub path: PathBuf,
    /// Its description.
    pub description: String,
    /// The false-alarm rate asked for (NaN: none).
    pub asked: f64,
    /// The runs.
    pub summary: Summary,
}

/// `lda sensors` on the servo under the realistic and the precision spec.
pub struct Advice {
    /// The model file.
    pub model: PathBuf,
    /// Per spec file, the sets.
    pub specs: Vec<(PathBuf, Sets)>,
}

/// The section's findings, or `None` (with a note on `console`) where the models folder
/// lacks its files.
pub fn findings(models: &Path, console: &Console) -> Result<Option<RealSensors>, Failure> {
    let spec_path = models.join("sensors/servo-realistic.json");
    let precise_path = models.join("sensors/servo-precision.json");
    let campaigns = models.join("campaigns");
    let needed = [
        spec_path.clone(),
        precise_path.clone(),
        campaigns.join("servo-encoder-4khz.json"),
        campaigns.join("servo-encoder-4khz-false-alarms.json"),
        models.join("servo-encoder.json"),
    ];
    if let Some(missing) = needed.iter().find(|p| !p.exists()) {
        console.say(&format!(
            "{}: not found; the report has no Real sensors section",
            missing.display()
        ));
        return Ok(None);
    }
    let spec = read_sensors(&spec_path).map_err(Failure::input)?;
    let notes = notes(&spec_path)?;
    let sizes: IndexMap<String, f64> = SIZES.iter().map(|(f, v)| (f.to_string(), *v)).collect();
    let structures = ["servo.json", "servo-encoder.json"]
        .iter()
        .map(|file| structure(&models.join(file), &spec))
        .collect::<Result<_, _>>()?;
    let monte_carlo = monte_carlo(&campaigns.join("servo-encoder-4khz.json"))?;
    let false_alarms = false_alarms(&campaigns.join("servo-encoder-4khz-false-alarms.json"))?;
    let advice = advice(
        &models.join("servo.json"),
        &[&spec_path, &precise_path],
        &sizes,
    )?;
    Ok(Some(RealSensors {
        spec_path,
        spec,
        notes,
        sizes,
        structures,
        monte_carlo,
        false_alarms,
        advice,
    }))
}

/// The `notes` of a sensor spec file.
fn notes(path: &Path) -> Result<Vec<String>, Failure> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Failure::Input(format!("{}: {e}", path.display())))?;
    let v: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| Failure::Input(format!("{}: {e}", path.display())))?;
    Ok(v["notes"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|n| n.as_str().map(String::from))
        .collect())
}

/// The options of the analysis at [`RATE`].
fn options() -> RobustnessOptions {
    RobustnessOptions {
        sample_rate: RATE,
        ..RobustnessOptions::default()
    }
}

/// The model at `path` under `spec` at its operating point.
fn structure(path: &Path, spec: &IndexMap<String, Sensor>) -> Result<Structure, Failure> {
    let model = Model::from_file(path).map_err(Failure::input)?;
    let analysis = Analysis::of(&model).map_err(Failure::input)?;
    let design = Design::new(&analysis).map_err(Failure::input)?;
    let opts = options();
    let r = robustness(&model, &design, &At::operating(&model), &opts).map_err(Failure::input)?;
    let orders = r
        .faults
        .keys()
        .map(|f| (f.clone(), design.observer(f).map_or(0, |o| o.order)))
        .collect();
    let predicted = r
        .faults
        .iter()
        .map(|(f, fr)| (f.clone(), at_point(fr, spec, opts.horizon_s)))
        .collect();
    Ok(Structure {
        path: path.to_path_buf(),
        outputs: model.outputs.clone(),
        orders,
        robustness: r,
        predicted,
    })
}

/// [`RUNS`] runs of the campaign at `path`, with the analysis beside them; with `truth`,
/// the controller reads the true outputs.
fn run_campaign(path: &Path, truth: bool) -> Result<(Campaign, Summary), Failure> {
    let mut c = Campaign::from_file(path)?;
    c.set_runs(RUNS)?;
    if truth {
        c.scenario.controller_inputs = ControllerInputs::True;
    }
    let traj = Trajectory::of_campaign(&c)?;
    let done = |_: u64| {};
    let hooks = Hooks {
        done: &done,
        stop: &stop_requested,
    };
    let indices: Vec<u64> = (0..c.runs).collect();
    let lines = c.run(&indices, Some(&traj as &dyn Predictor), &hooks)?;
    let values: Vec<serde_json::Value> = lines
        .iter()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect();
    let summary = summarise(&c.name, &values);
    Ok((c, summary))
}

fn monte_carlo(path: &Path) -> Result<MonteCarlo, Failure> {
    Ok(MonteCarlo {
        path: path.to_path_buf(),
        runs_in_file: Campaign::from_file(path).map_or(0, |c| c.runs),
        as_driven: run_campaign(path, false)?.1,
        true_outputs: run_campaign(path, true)?.1,
    })
}

fn false_alarms(path: &Path) -> Result<FalseAlarms, Failure> {
    let (c, summary) = run_campaign(path, false)?;
    let asked = c
        .scenario
        .detection
        .as_ref()
        .and_then(|d| d.false_alarm)
        .unwrap_or(f64::NAN);
    Ok(FalseAlarms {
        path: path.to_path_buf(),
        description: c.description,
        asked,
        summary,
    })
}

/// `lda sensors` on the model at `path` under each of `specs`, target 5 %.
fn advice(
    path: &Path,
    specs: &[&PathBuf],
    sizes: &IndexMap<String, f64>,
) -> Result<Advice, Failure> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Failure::Input(format!("{}: {e}", path.display())))?;
    let candidates: Vec<String> = CANDIDATES.map(String::from).to_vec();
    let file = path.display().to_string();
    let mut out = Vec::new();
    for spec_path in specs {
        let spec = read_sensors(spec_path).map_err(Failure::input)?;
        let question = Question {
            text: &text,
            file: &file,
            candidates: &candidates,
            spec: &spec,
            target: 0.05,
            sizes,
            options: options(),
            max_sets: lda_runtime::predict::sensor_sets::DEFAULT_MAX_SETS,
            scenario: None,
        };
        let sets = study(&question).map_err(Failure::input)?;
        out.push((spec_path.to_path_buf(), sets));
    }
    Ok(Advice {
        model: path.to_path_buf(),
        specs: out,
    })
}
