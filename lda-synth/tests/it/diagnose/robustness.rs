//! The sensor-robustness analysis against hand derivations and second computations.

use faer::Mat;
use lda_synth::diagnose::robustness::{
    local, robustness, At, Bias, Linearization, Noise, Robustness, RobustnessOptions,
};
use lda_synth::linalg::matrix_functions::{discrete_lyapunov, expm};
use lda_synth::prelude::*;

const MODELS: [&str; 5] = [
    "servo",
    "servo-encoder",
    "dc-motor",
    "two-mass",
    "electro-hydraulic",
];

fn load(name: &str) -> Model {
    let path = format!("{}/../models/{name}.json", env!("CARGO_MANIFEST_DIR"));
    Model::from_file(path.as_ref()).unwrap_or_else(|e| panic!("{name}: {e}"))
}

fn design(model: &Model) -> Design {
    let analysis = Analysis::of(model).expect("analysis");
    Design::new(&analysis).expect("design")
}

fn servo() -> (Model, Design, Robustness) {
    let model = load("servo");
    let d = design(&model);
    let r = robustness(
        &model,
        &d,
        &At::operating(&model),
        &RobustnessOptions::default(),
    )
    .expect("robustness");
    (model, d, r)
}

fn param(model: &Model, name: &str) -> f64 {
    model
        .parameters
        .iter()
        .find(|q| q.name == name)
        .map(|q| q.value)
        .unwrap_or_else(|| panic!("no parameter {name}"))
}

fn close(a: f64, b: f64, rtol: f64) -> bool {
    (a - b).abs() <= rtol * b.abs().max(f64::MIN_POSITIVE)
}

/// The forcing of a unit fault, −ΦE, must come out as a unit estimate: the law, the
/// feedback and the signs of the analysis at once, for every observer of the library.
#[test]
fn a_unit_fault_is_estimated_as_itself() {
    for name in MODELS {
        let model = load(name);
        let d = design(&model);
        let at = At::operating(&model);
        let ev = model.evaluate(&at.point).expect("evaluate");
        for od in &d.observers {
            let lin = Linearization::new(&d, od, false).expect("linearization");
            let loc = local(&model, &d, &lin, &at).expect("local");
            let phi = lin.phi_at(&|n| ev.values.get(n).copied()).expect("phi");
            let i = model.fault_index(&od.fault).expect("fault");
            let mut g = vec![0.0; loc.a.nrows()];
            for (gr, row) in g.iter_mut().zip(&phi) {
                *gr = -(0..model.n()).map(|j| row[j] * ev.e[(j, i)]).sum::<f64>();
            }
            match loc.constant(&g, 0.0) {
                Bias::Offset { gain } => assert!(
                    close(gain, 1.0, 1e-9),
                    "{name} {}: a unit fault gives {gain}",
                    od.fault
                ),
                other => panic!("{name} {}: a unit fault gives {other:?}", od.fault),
            }
        }
    }
}

/// A plant whose friction or resistance is 1 % larger is, to the observer, the fault of
/// that size: 0.01·M_cfg0 for d1, 0.01·M_cfm0 for d2, 0.01·R for d3.
#[test]
fn a_wrong_parameter_that_is_the_fault_reads_as_the_fault() {
    let (model, _, r) = servo();
    for (fault, p) in [("d1", "M_cfg0"), ("d2", "M_cfm0"), ("d3", "R")] {
        let expected = 0.01 * param(&model, p);
        match &r.faults[fault].parameters[p] {
            Bias::Offset { gain } => {
                assert!(
                    close(*gain, expected, 1e-9),
                    "{fault}/{p}: {gain} vs {expected}"
                )
            }
            other => panic!("{fault}/{p}: {other:?}"),
        }
    }
}

/// The paper's sensors: O1 and O2 integrate the measured motor speed into the motor angle
/// (rows 3 and 2), so a speed bias b is an angle error b·t, i.e. a spring-torque error
/// c·i_g·b·t on the joint side (d1) and c·b·t on the motor side (d2); O3 reads the speed
/// through the counter-EMF k_w·b, an offset −k_w·b/I of the resistance.
#[test]
fn the_paper_sensors_drift_under_a_motor_speed_bias() {
    let (model, d, r) = servo();
    let (c, i_g, k_w) = (
        param(&model, "c"),
        param(&model, "i_g"),
        param(&model, "k_w"),
    );
    let current = model.states.iter().find(|s| s.name == "I").map(|s| s.value);
    for (fault, rate, row) in [("d1", c * i_g, 3), ("d2", c, 2)] {
        let open: Vec<usize> = d
            .observer(fault)
            .expect("o")
            .open_loop
            .iter()
            .map(|o| o.row + 1)
            .collect();
        assert_eq!(open, vec![row], "{fault}: the design's open-loop rows");
        match &r.faults[fault].outputs["a_m_dot"].bias {
            Bias::Drift { rate: got, rows } => {
                assert!(
                    close(got.abs(), rate, 1e-9),
                    "{fault}: rate {got} vs {rate}"
                );
                assert_eq!(rows, &vec![row], "{fault}: the integrating row");
            }
            other => panic!("{fault}: {other:?}"),
        }
        assert!(matches!(
            r.faults[fault].outputs["a_m_dot"].noise,
            Noise::RandomWalk { .. }
        ));
    }
    let expected = -k_w / current.expect("I");
    match &r.faults["d3"].outputs["a_m_dot"].bias {
        Bias::Offset { gain } => assert!(close(*gain, expected, 1e-9), "d3: {gain} vs {expected}"),
        other => panic!("d3: {other:?}"),
    }
}

/// With motor and joint encoders (`[a_g, a_m, I]`) no row is open loop: every bias is an
/// offset and every noise stationary.
#[test]
fn encoders_leave_no_row_open_loop() {
    let model = load("servo-encoder");
    let d = design(&model);
    let r = robustness(
        &model,
        &d,
        &At::operating(&model),
        &RobustnessOptions::default(),
    )
    .expect("robustness");
    for (fault, f) in &r.faults {
        for (y, e) in &f.outputs {
            assert!(
                matches!(e.bias, Bias::Offset { .. }),
                "{fault}/{y}: {:?}",
                e.bias
            );
            assert!(
                matches!(e.noise, Noise::Stationary { .. }),
                "{fault}/{y}: {:?}",
                e.noise
            );
        }
    }
}

/// The per-unit numbers follow the sample rate as white noise must: through the integral
/// scheme (no direct path from y to d̂) a stationary RMS scales as √Δt once the loop is much
/// slower than the samples. (The proportional scheme of O3 passes D·δy straight through.)
#[test]
fn stationary_noise_scales_with_the_root_of_the_sample_interval() {
    let model = load("servo-encoder");
    let d = design(&model);
    let at = At::operating(&model);
    let rms = |rate: f64| {
        let opts = RobustnessOptions {
            sample_rate: rate,
            ..RobustnessOptions::default()
        };
        let r = robustness(&model, &d, &at, &opts).expect("robustness");
        r.faults["d1"].outputs["a_g"].noise_rms_per_unit
    };
    let ratio = rms(40_000.0) / rms(10_000.0);
    assert!(close(ratio, 0.5, 0.02), "ratio {ratio}");
}

#[test]
fn expm_of_a_rotation_generator_is_a_rotation() {
    let w = 3.7;
    let m = Mat::from_fn(2, 2, |i, j| match (i, j) {
        (0, 1) => w,
        (1, 0) => -w,
        _ => 0.0,
    });
    let e = expm(&m);
    let (c, s) = (w.cos(), w.sin());
    for (i, j, v) in [(0, 0, c), (0, 1, s), (1, 0, -s), (1, 1, c)] {
        assert!(
            (e[(i, j)] - v).abs() < 1e-13,
            "({i},{j}) {} vs {v}",
            e[(i, j)]
        );
    }
}

/// P = Σ Aᵏ b bᵀ Aᵏᵀ summed directly.
#[test]
fn the_discrete_lyapunov_solution_is_the_series() {
    let a = Mat::from_fn(3, 3, |i, j| {
        [[0.5, 0.2, 0.0], [-0.1, 0.7, 0.3], [0.0, 0.05, -0.4]][i][j]
    });
    let b = [1.0, -2.0, 0.5];
    let p = discrete_lyapunov(&a, &b).expect("stable");
    let mut sum = Mat::<f64>::zeros(3, 3);
    let mut x = Mat::from_fn(3, 1, |i, _| b[i]);
    for _ in 0..400 {
        sum += &x * x.transpose();
        x = &a * &x;
    }
    assert!((&p - &sum).norm_l2() < 1e-12 * sum.norm_l2());
    let unstable = Mat::from_fn(1, 1, |_, _| 1.0);
    assert!(discrete_lyapunov(&unstable, &[1.0]).is_none());
}

/// Parseval: the mean of |H(e^{jω})|² over ω ∈ [0, π] is the white-noise variance the
/// Lyapunov equation gives, for every stationary output response of dc-motor's observers
/// (the spectrum and the Lyapunov solve are two computations of one system).
#[test]
fn the_spectrum_of_a_response_integrates_to_its_white_noise_variance() {
    let model = load("dc-motor");
    let d = design(&model);
    let at = At::operating(&model);
    let dt = 1.0 / 5000.0;
    let n = 20_000;
    let omegas: Vec<f64> = (0..n)
        .map(|i| std::f64::consts::PI * (i as f64 + 0.5) / n as f64)
        .collect();
    let mut checked = 0;
    for od in &d.observers {
        let lin = Linearization::new(&d, od, false).expect("linearization");
        let loc = local(&model, &d, &lin, &at).expect("local");
        for m in 0..model.outputs.len() {
            let Noise::Stationary { rms } = loc.noise_at(m, dt, 0.0) else {
                continue;
            };
            let g = loc.gain_squared(m, dt, 0.0, &omegas).expect("spectrum");
            let mean = g.iter().sum::<f64>() / n as f64;
            assert!(
                close(mean, rms * rms, 1e-3),
                "{} output {m}: mean |H|² {mean}, Lyapunov {}",
                od.fault,
                rms * rms
            );
            checked += 1;
        }
    }
    assert!(checked >= 3, "{checked} responses checked");
}

/// With the speed at 0 the friction regressor −sign(w)/J is 0: the fault is not computed
/// (no NaN or ∞ in the results), and why names the state w and where to set it.
#[test]
fn a_zero_regressor_is_not_computed_and_names_the_state_to_set() {
    let model = load("dc-motor");
    let d = design(&model);
    let mut at = At::operating(&model);
    at.point.set("w", 0.0).expect("w");
    let r = robustness(&model, &d, &at, &RobustnessOptions::default()).expect("robustness");
    assert!(!r.faults.contains_key("d1"), "{:?}", r.faults.keys());
    let why = &r.not_computed["d1"];
    assert!(why.contains("state w (now 0, $.states[1].value)"), "{why}");
    assert!(r.faults.contains_key("d2"));
    // The excitation of d1 is w itself: 0 is below its threshold.
    assert!(
        r.warnings
            .iter()
            .any(|w| w.starts_with("d1: excitation `w` = 0")),
        "{:?}",
        r.warnings
    );
}
