//! The drift-free law finds the nuisance it removes: on the section-5 servo without faults,
//! with a constant bias of the motor-speed and joint-angle sensors and a wrong initial motor
//! angle, each nuisance coefficient ĉ converges to its true value, computed from the bias
//! (the coefficient of a unit bias is the bias) and from the initial error (the coefficient
//! of a unit error of row ρ is (Φ(ρ₀)·δx₀)_ρ, the row's own initial error).

use lda_kernel::{Alarm, AlarmError, Estimate, ObserverBank, Shape, ShapeError};
use lda_runtime::observe::bank::VariantBank;
use lda_runtime::observe::observer::{RuntimeBank, Variant};
use lda_runtime::run::scenario::Scenario;
use lda_runtime::run::simulate::run_with;
use lda_synth::{Analysis, Design, Model};
use std::path::Path;
use std::sync::{Arc, Mutex};

/// The motor angle's initial error of the observers (rad) and the two biases.
const DA_M: f64 = 1e-3;
const B_SPEED: f64 = 0.01;
const B_ANGLE: f64 = 2e-6;

/// A runtime bank started from a wrong initial state, sharing its coefficients at the end.
struct Offset {
    inner: RuntimeBank,
    dx0: Vec<f64>,
    out: Arc<Mutex<Vec<Vec<f64>>>>,
}

impl ObserverBank for Offset {
    type Real = f64;
    fn shape(&self) -> Shape {
        self.inner.shape()
    }
    fn fault(&self, i: usize) -> Option<&str> {
        self.inner.fault(i)
    }
    fn restart(
        &mut self,
        t0: f64,
        y: &[f64],
        u: &[f64],
        r: &[f64],
        x0: &[f64],
    ) -> Result<(), ShapeError> {
        let x: Vec<f64> = x0.iter().zip(&self.dx0).map(|(a, b)| a + b).collect();
        self.inner.restart(t0, y, u, r, &x)
    }
    fn step(
        &mut self,
        y: &[f64],
        u: &[f64],
        r: &[f64],
        dt: f64,
        out: &mut [Estimate<f64>],
    ) -> Result<(), ShapeError> {
        self.inner.step(y, u, r, dt, out)?;
        if let Ok(mut c) = self.out.lock() {
            for (i, v) in c.iter_mut().enumerate() {
                v.clear();
                v.extend_from_slice(self.inner.nuisance_coefficients(i));
            }
        }
        Ok(())
    }
    fn set_alarm(&mut self, observer: usize, alarm: Alarm<f64>) -> Result<(), AlarmError> {
        self.inner.set_alarm(observer, alarm)
    }
}

#[test]
fn nuisance_coefficients_converge_to_the_bias_and_the_initial_error() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    // The servo with every nuisance regressed on (offsets and initial errors too).
    let text = std::fs::read_to_string(root.join("models/servo.json")).unwrap();
    let mut json: serde_json::Value = serde_json::from_str(&text).unwrap();
    for f in json["faults"].as_array_mut().unwrap() {
        f["nuisances"] = "all".into();
    }
    let dir = std::env::temp_dir().join(format!("lda-drift-free-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let model_path = dir.join("servo.json");
    std::fs::write(&model_path, json.to_string()).unwrap();
    let mut sc: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(root.join("models/scenarios/paper-constant.json")).unwrap(),
    )
    .unwrap();
    sc["model"] = model_path.to_string_lossy().as_ref().into();
    sc["faults"] = serde_json::json!([]);
    sc["variants"] = serde_json::json!(["drift_free"]);
    sc["sensors"] = serde_json::json!({"a_m_dot": {"bias": B_SPEED}, "a_g": {"bias": B_ANGLE}});
    let sc_path = dir.join("scenario.json");
    std::fs::write(&sc_path, sc.to_string()).unwrap();

    let s = Scenario::from_file(&sc_path).unwrap();
    let model = Model::from_file(&s.model).unwrap();
    let design = Design::new(&Analysis::of(&model).unwrap()).unwrap();
    let mut dx0 = vec![0.0; model.n()];
    let a_m = model.states.iter().position(|x| x.name == "a_m").unwrap();
    dx0[a_m] = DA_M;
    let out = Arc::new(Mutex::new(vec![Vec::new(); design.observers.len()]));
    let bank = Offset {
        inner: RuntimeBank::new(&design, Variant::DriftFree, s.observer_substeps).unwrap(),
        dx0: dx0.clone(),
        out: out.clone(),
    };
    let mut banks = vec![VariantBank::new(Variant::DriftFree, bank)];
    run_with(&s, &model, &mut banks, &mut |_| {}).unwrap();

    // Φ(ρ₀) at t = 0: the signals of the scenario there (q1 = sin 0.2t, q3 = sin t, …).
    let rho0: Vec<(String, f64)> = [
        ("q1", 0.0),
        ("q1_dot", 0.2),
        ("q3", 0.0),
        ("q3_dot", 1.0),
        ("q3_ddot", 0.0),
    ]
    .iter()
    .map(|(n, v)| (n.to_string(), *v))
    .collect();
    let named = design.expressions.clone();
    let value = |e: &lda_synth::lang::expr::Expr| {
        let mut env: Vec<(String, f64)> = rho0.clone();
        env.extend(design.parameters.iter().map(|(k, v)| (k.clone(), *v)));
        for (n, x) in &named {
            // (Those of unmeasured states, M_E among them, are not in Φ.)
            if let Ok(v) = x.eval(&|m| env.iter().find(|(k, _)| k == m).map(|p| p.1)) {
                env.push((n.clone(), v));
            }
        }
        e.eval(&|m| env.iter().find(|(k, _)| k == m).map(|p| p.1))
            .unwrap()
    };
    let found = out.lock().unwrap().clone();
    let mut checked = 0;
    for (i, od) in design.observers.iter().enumerate() {
        for (j, nu) in od.nuisance.signals.iter().enumerate() {
            let truth = match &nu.kind {
                lda_synth::design::nuisance::NuisanceKind::Bias { name, .. } => match name.as_str()
                {
                    "a_m_dot" => B_SPEED,
                    "a_g" => B_ANGLE,
                    _ => 0.0,
                },
                lda_synth::design::nuisance::NuisanceKind::Initial { row } => od.phi[*row]
                    .iter()
                    .zip(&dx0)
                    .map(|(p, d)| value(p) * d)
                    .sum(),
            };
            let c = found[i][j];
            eprintln!("{} {}: ĉ = {c:e}, true {truth:e}", od.fault, nu.name);
            // O1's three nuisances have three shapes (a ramp, and two offsets that differ by
            // H(q3)); O2's x*2(0) and its a_g and I biases are all constant offsets, and d3's
            // biases both offsets of its estimate: only the drifting coefficient is theirs
            // alone to converge.
            let separable = od.fault == "d1" || nu.name == "bias a_m_dot" && od.fault == "d2";
            if separable {
                assert!(
                    (c - truth).abs() <= 1e-4 * truth.abs(),
                    "{} {}: ĉ = {c:e}, true {truth:e}",
                    od.fault,
                    nu.name
                );
                checked += 1;
            }
        }
    }
    assert_eq!(
        checked, 4,
        "d1's initial error and two biases, d2's speed bias"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
