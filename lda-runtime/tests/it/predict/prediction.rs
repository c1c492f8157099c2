//! The analysis's predictions against runs of the nonlinear closed loop with noisy sensors.

use indexmap::IndexMap;
use lda_runtime::predict::prediction::Trajectory;
use lda_runtime::run::scenario::{ControllerInputs, Scenario, Sensor};
use lda_runtime::run::simulate::{run, Mode};
use lda_synth::{Analysis, Design, Model};
use std::path::Path;

fn load(scenario: &str, rate: f64) -> (Scenario, Model, Design) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/scenarios");
    let mut s = Scenario::from_file(&dir.join(scenario)).expect("scenario");
    s.sample_rate = rate;
    s.variants = vec![lda_runtime::observe::observer::Variant::Exact];
    let model = Model::from_file(&s.model).expect("model");
    let analysis = Analysis::of(&model).expect("analysis");
    let design = Design::new(&analysis).expect("design");
    (s, model, design)
}

/// The measured rms_error of each fault, averaged over `seeds` runs.
fn measured(
    s: &Scenario,
    model: &Model,
    design: &Design,
    sensors: &IndexMap<String, Sensor>,
    seeds: u64,
) -> IndexMap<String, f64> {
    let mut sum: IndexMap<String, f64> = IndexMap::new();
    for seed in 1..=seeds {
        let mut r = s.clone();
        r.sensors = sensors.clone();
        r.seed = seed;
        let out = run(&r, model, design, Mode::Full, &mut |_| {}).expect("run");
        for (f, m) in &out.metrics.variants["exact"] {
            *sum.entry(f.clone()).or_default() += m.rms_error * m.rms_error / seeds as f64;
        }
    }
    sum.into_iter().map(|(f, v)| (f, v.sqrt())).collect()
}

/// A 17-bit joint encoder on the encoder set at 4 kHz: the estimates of d1 and d2 (whose
/// error it dominates) within 25 % of the analysis; current noise: d2 and d3 (whose error,
/// through ψ = −I/L, is weighted by 1/I² near the guard at |I| = 0.05 A, which noise
/// moves: the prediction follows the guard with the noise's expected dip).
/// (Three seeds: each run's RMS already averages thousands of loop time constants.)
#[test]
fn predicted_rms_matches_runs_with_quantised_and_noisy_sensors() {
    let (s, model, design) = load("servo-encoder.json", 4000.0);
    let traj = Trajectory::of(&s, &model, &design).expect("trajectory");
    let encoder = Sensor {
        quantum: 4.79e-5,
        ..Sensor::default()
    };
    let current = Sensor {
        noise: 0.01,
        ..Sensor::default()
    };
    for (output, sensor, faults) in [
        ("a_g", encoder, &["d1", "d2"][..]),
        ("I", current, &["d2", "d3"][..]),
    ] {
        let spec: IndexMap<String, Sensor> = [(output.to_string(), sensor)].into_iter().collect();
        let predicted = traj.predict(&spec);
        let got = measured(&s, &model, &design, &spec, 3);
        for f in faults {
            let ratio = got[*f] / predicted[*f];
            assert!(
                (0.75..=1.25).contains(&ratio),
                "{output} → {f}: measured {} predicted {} (ratio {ratio})",
                got[*f],
                predicted[*f]
            );
        }
    }
}

/// The encoder set at 4 kHz with the controller reading the true outputs, so that the
/// sensors reach the observers only: every fault under the joint encoder's and the motor
/// encoder's quantisation and under current noise within 25 % of the analysis. (With the
/// controller reading the sensors, the cascade's backward difference of the quantised motor
/// encoder makes the control signal rough at the sample rate, which the sampled observers of
/// d2 and d3 then see: a closed-loop effect outside the observers' linear error dynamics.)
#[test]
fn every_fault_of_the_encoder_set_under_quantisation_is_predicted() {
    let (mut s, model, design) = load("servo-encoder.json", 4000.0);
    s.controller_inputs = ControllerInputs::True;
    let traj = Trajectory::of(&s, &model, &design).expect("trajectory");
    let motor = 2.0 * std::f64::consts::PI / 2f64.powi(14);
    for (output, sensor) in [
        (
            "a_g",
            Sensor {
                quantum: 4.79e-5,
                ..Sensor::default()
            },
        ),
        (
            "a_m",
            Sensor {
                quantum: motor,
                ..Sensor::default()
            },
        ),
        (
            "I",
            Sensor {
                noise: 0.01,
                ..Sensor::default()
            },
        ),
    ] {
        let spec: IndexMap<String, Sensor> = [(output.to_string(), sensor)].into_iter().collect();
        let predicted = traj.predict(&spec);
        let got = measured(&s, &model, &design, &spec, 2);
        for (f, p) in &predicted {
            let ratio = got[f] / p;
            assert!(
                (0.75..=1.25).contains(&ratio),
                "{output} → {f}: measured {} predicted {p} (ratio {ratio})",
                got[f]
            );
        }
    }
}
