//! A small model and scenarios written by the tests, and a recorder that keeps every sample.
#![allow(dead_code)]

use lda_runtime::run::cost::Limits;
use lda_runtime::run::scenario::Scenario;
use lda_runtime::run::simulate::{run_recorded, RunError, RunOptions};
use lda_runtime::run::trace::{Recorder, Sample, Trace};
use lda_synth::Model;
use serde_json::{json, Value};
use std::path::PathBuf;

/// A mass on a spring with viscous and Coulomb friction, force input u:
/// ẋ = v, v̇ = −k x − c v − f sign(v) + u/m + d (a force fault). Both states measured.
pub fn cart() -> Value {
    json!({
        "name": "cart",
        "states": [
            { "name": "x", "unit": "m", "value": 0.0 },
            { "name": "v", "unit": "m/s", "value": 0.0 }
        ],
        "inputs": [ { "name": "u", "unit": "N" } ],
        "outputs": ["x", "v"],
        "parameters": {
            "k": { "value": 4.0 }, "c": { "value": 0.5 }, "m": { "value": 2.0 }, "f": { "value": 0.1 }
        },
        "F": [[0, 1], ["-k", "-c"]],
        "G": [[0], ["1/m"]],
        "B": [0, "-f*sign(v)"],
        "faults": [
            { "name": "d", "enters": "v", "size": "dF", "unit": "N", "regressor": "1/m", "poles": [-20] }
        ]
    })
}

/// A scenario of `model_file` (relative to the scenario) with the given controller.
pub fn scenario(model_file: &str, controller: Value) -> Value {
    json!({
        "name": "test",
        "model": model_file,
        "duration": 2.0,
        "plant_step": 1e-3,
        "sample_rate": 1000.0,
        "initial_state": {},
        "signals": {},
        "controller": controller,
        "faults": [],
        "variants": ["exact"]
    })
}

/// A folder with `model.json` and `scenario.json`.
pub struct Files {
    pub dir: tempfile::TempDir,
}

impl Files {
    pub fn new(model: &Value, scenario: &Value) -> Files {
        let dir = tempfile::TempDir::new().unwrap_or_else(|e| panic!("{e}"));
        let f = Files { dir };
        f.write("model.json", model);
        f.write("scenario.json", scenario);
        f
    }

    pub fn write(&self, name: &str, v: &Value) -> PathBuf {
        let path = self.dir.path().join(name);
        std::fs::write(&path, serde_json::to_string_pretty(v).unwrap_or_default())
            .unwrap_or_else(|e| panic!("{e}"));
        path
    }

    pub fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    pub fn scenario(&self) -> Scenario {
        Scenario::from_file(&self.path("scenario.json")).unwrap_or_else(|e| panic!("{e}"))
    }

    pub fn model(&self) -> Model {
        Model::from_file(&self.path("model.json")).unwrap_or_else(|e| panic!("{e}"))
    }
}

/// Every sample: t, true states, measured outputs, inputs.
#[derive(Default)]
pub struct Kept {
    pub t: Vec<f64>,
    pub x: Vec<Vec<f64>>,
    pub y: Vec<Vec<f64>>,
    pub u: Vec<Vec<f64>>,
}

impl Recorder for Kept {
    fn start(&mut self, _: &Trace) -> std::io::Result<()> {
        Ok(())
    }
    fn sample(&mut self, s: &Sample<'_>) -> std::io::Result<()> {
        self.t.push(s.t);
        self.x.push(s.x.to_vec());
        self.y.push(s.y.to_vec());
        self.u.push(s.u.to_vec());
        Ok(())
    }
    fn finish(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// Run the plant and controller of `s` (no observers), keeping every sample.
pub fn run(s: &Scenario, model: &Model) -> Result<Kept, RunError> {
    let mut kept = Kept::default();
    let mut go = |_: f64| true;
    let options = RunOptions {
        limits: Limits::default(),
        decimate: 1,
        recorder: Some(&mut kept),
        progress: &mut go,
    };
    run_recorded(s, model, &mut [], options)?;
    Ok(kept)
}

/// The column of `rows`.
pub fn column(rows: &[Vec<f64>], j: usize) -> Vec<f64> {
    rows.iter().map(|r| r[j]).collect()
}
