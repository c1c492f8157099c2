//! The generic runtime observers do not allocate per step: a counting global allocator
//! (this thread only) sees no allocation in thousands of `step` calls of a `RuntimeBank`,
//! exact and frozen, of the servo and of models of another shape (a measured output
//! through a C matrix, signals, named expressions, `sqrt`/`abs`; a single-output motor).

use lda_kernel::{Estimate, ObserverBank};
use lda_runtime::observe::observer::{RuntimeBank, Variant};
use lda_synth::{Analysis, Design, Model};
use std::path::Path;

use lda_test_support::counting::{allocations, Counting};

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Two tanks: the output is the sum of the levels (a C matrix), a signal with its
/// derivative, named expressions listed out of order, `sqrt` and `abs` in B and a regressor.
const TANKS: &str = r#"{
  "name": "two-tanks",
  "states": [{ "name": "h1", "value": 1.0 }, { "name": "h2", "value": 0.5 }],
  "inputs": [{ "name": "q" }],
  "outputs": ["level_sum"],
  "C": [[1, 1]],
  "parameters": { "A": { "value": 2.0 }, "k": { "value": 0.3 } },
  "signals": {
    "s": { "value": 0.1, "derivative": "s_dot" },
    "s_dot": { "value": 0.0 }
  },
  "expressions": {
    "outflow": { "expr": "kA*sqrt(abs(h2) + 1)" },
    "kA": { "expr": "k/A*(1 + s)" }
  },
  "F": [["-kA", "kA"], [0, "-kA"]],
  "G": [["1/A"], [0]],
  "B": [0, "-outflow + kA*h2"],
  "faults": [
    { "name": "leak", "column": ["1/A", 0], "size": "dq", "regressor": "-1", "poles": [-5, "-3+2i", "-3-2i"] },
    { "name": "clog", "enters": "h2", "size": "dk", "regressor": "-sqrt(abs(h2) + 1)/A", "gains": [0.5], "min_excitation": 0.01, "hold_s": 0.2 }
  ]
}"#;

/// A DC motor with Coulomb friction, its speed measured: one output, no signals.
const MOTOR: &str = r#"{
  "name": "motor",
  "states": [{ "name": "w" }, { "name": "I" }],
  "inputs": [{ "name": "u" }],
  "outputs": ["w", "I"],
  "parameters": {
    "J": { "value": 0.001 }, "k": { "value": 0.04 }, "L": { "value": 0.0005 },
    "R": { "value": 0.5 }, "M0": { "value": 0.02 }
  },
  "F": [[0, "k/J"], ["-k/L", "-R/L"]],
  "G": [[0], ["1/L"]],
  "B": ["-M0*sign(w)/J", 0],
  "faults": [
    { "name": "d", "enters": "w", "size": "dM0", "regressor": "-sign(w)/J", "poles": [-50, -50] }
  ]
}"#;

fn design(model: &Model) -> Design {
    let analysis = Analysis::of(model).expect("the model analyses");
    Design::new(&analysis).expect("the model designs")
}

/// A smooth sample of `n` channels at `t` (each its own frequency and offset).
fn sample(n: usize, t: f64, scale: f64) -> Vec<f64> {
    (0..n)
        .map(|c| scale * (0.3 + (1.0 + c as f64 * 0.7) * t).sin() + 0.1 * c as f64)
        .collect()
}

/// Builds `variant` of the observers of `model`, restarts it, warms it up past the window's
/// filling, then counts the allocations of `steps` more steps (none allowed).
fn assert_steps_do_not_allocate(model: &Model, variant: Variant, steps: usize) {
    let d = design(model);
    let mut bank = RuntimeBank::new(&d, variant, 1).expect("observers");
    let shape = bank.shape();
    let dt = 1.0 / 20_000.0;
    let at = |k: usize| {
        let t = k as f64 * dt;
        (
            sample(shape.outputs, t, 1.0),
            sample(shape.inputs, t, 2.0),
            sample(shape.signals, t, 0.5),
        )
    };
    let (y, u, rho) = at(0);
    let x0 = vec![0.1; shape.states];
    bank.restart(0.0, &y, &u, &rho, &x0).expect("restart");
    let mut out = vec![Estimate::default(); shape.observers];
    let samples: Vec<_> = (1..=steps + 20).map(at).collect();
    for (y, u, rho) in &samples[..20] {
        bank.step(y, u, rho, dt, &mut out).expect("step");
    }
    let before = allocations();
    for (y, u, rho) in &samples[20..] {
        bank.step(y, u, rho, dt, &mut out).expect("step");
    }
    let during = allocations() - before;
    assert_eq!(
        during, 0,
        "{} ({variant}): {during} allocations in {steps} steps",
        model.name
    );
    assert!(
        out.iter().all(|e| e.residual.is_finite()),
        "{} ({variant}): {out:?}",
        model.name
    );
    // The counter does count.
    let v = std::hint::black_box(vec![1u8; 16]);
    assert!(allocations() > before, "{}", v.len());
}

#[test]
fn servo_steps_do_not_allocate() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/servo.json");
    let model = Model::from_file(&path).expect("servo model");
    for variant in [Variant::Exact, Variant::Frozen, Variant::DriftFree] {
        assert_steps_do_not_allocate(&model, variant, 5_000);
    }
}

#[test]
fn steps_of_other_models_do_not_allocate() {
    for (text, file) in [(TANKS, "two-tanks.json"), (MOTOR, "motor.json")] {
        let model = Model::from_json_str(text, file).expect("model");
        for variant in [Variant::Exact, Variant::Frozen, Variant::DriftFree] {
            assert_steps_do_not_allocate(&model, variant, 5_000);
        }
    }
}
