//! The plant simulator on the paper's servo (models/servo.json): the derivative against
//! eq. 5 written out by hand, fault injection, additive faults, signal errors, and the
//! convergence of RK4 stepping across speed reversals (Coulomb friction switching).

use lda_runtime::sim::plant::{FaultInjection, Plant, PlantError};
use lda_synth::lang::expr::Expr;
use lda_synth::Model;
use std::path::Path;

fn servo() -> Model {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/servo.json");
    Model::from_file(&path).unwrap_or_else(|e| panic!("servo model: {e}"))
}

fn expr(src: &str) -> Expr {
    Expr::parse(src).unwrap_or_else(|e| panic!("{src}: {e}"))
}

/// Section 5: q1 = sin 0.2t, q3 = sin t and their derivatives.
fn signals() -> Vec<(String, Expr)> {
    [
        ("q1", "sin(0.2*t)"),
        ("q1_dot", "0.2*cos(0.2*t)"),
        ("q3", "sin(t)"),
        ("q3_dot", "cos(t)"),
        ("q3_ddot", "-sin(t)"),
    ]
    .iter()
    .map(|(n, e)| (n.to_string(), expr(e)))
    .collect()
}

fn plant(faults: Vec<FaultInjection>) -> Plant {
    Plant::new(&servo(), &signals(), faults).unwrap_or_else(|e| panic!("plant: {e}"))
}

fn value(plant: &Plant, name: &str, t: f64, x: &[f64]) -> f64 {
    plant
        .value(name, t, x)
        .unwrap_or_else(|| panic!("no value for {name}"))
}

/// A small deterministic generator (splitmix64) for random points.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [-a, a].
    fn sym(&mut self, a: f64) -> f64 {
        a * (2.0 * self.next() - 1.0)
    }
}

/// Section-5 parameter values, written here independently of the model file.
mod p {
    pub const C: f64 = 5.0;
    pub const I_G: f64 = 100.0;
    pub const J: f64 = 0.001;
    pub const L: f64 = 0.0005;
    pub const R: f64 = 0.5;
    pub const K_W: f64 = 0.04;
    pub const K_M: f64 = 0.04;
    pub const K_U: f64 = 800.0;
    pub const K_VG: f64 = 0.005;
    pub const K_VM: f64 = 0.005;
    pub const M_CFG0: f64 = 0.02;
    pub const M_CFM0: f64 = 0.02;
    pub const L2: f64 = 0.5;
    pub const L3: f64 = 0.5;
    pub const L2S: f64 = 0.2;
    pub const L3S: f64 = 0.2;
    pub const M2: f64 = 5.0;
    pub const M3: f64 = 5.0;
    pub const M_G: f64 = 5.0;
    pub const J_S2: f64 = 0.007;
    pub const J_S3: f64 = 0.005;
    pub const J_N2: f64 = 0.14;
    pub const J_N3: f64 = 0.2;
    pub const G: f64 = 9.81;
}

fn sign(v: f64) -> f64 {
    if v == 0.0 {
        0.0
    } else {
        v.signum()
    }
}

/// Eq. 26: (H, h, M_E) at joint angle q2 and time t (q1 = sin 0.2t, q3 = sin t).
fn eq26(q2: f64, t: f64) -> (f64, f64, f64) {
    use p::*;
    let (q1d, q3, q3d, q3dd) = (0.2 * (0.2 * t).cos(), t.sin(), t.cos(), -t.sin());
    let a = M3 * L3S + M_G * L3;
    let big_h = J_N2
        + J_N3
        + M2 * L2S.powi(2)
        + M3 * L3S.powi(2)
        + (M3 + M_G) * L2.powi(2)
        + M_G * L3.powi(2)
        + 2.0 * L2 * a * q3.cos();
    let small_h = -2.0 * L2 * a * q3d * q3.sin();
    let inertia = (J_N3 + M3 * L3S.powi(2) + M_G * L3.powi(2) + a * L2 * q3.cos()) * q3dd;
    let coriolis = -L2 * a * q3d.powi(2) * q3.sin();
    let gravity = G * (M2 * L2S + (M3 + M_G) * L2) * q2.sin() + G * a * (q2 + q3).sin();
    let centrifugal = -0.5
        * ((J_N2 - J_S2 + M2 * L2S.powi(2) + (M3 + M_G) * L2.powi(2)) * (2.0 * q2).sin()
            + (J_N3 - J_S3 + M3 * L3S.powi(2) + M_G * L3.powi(2)) * (2.0 * (q2 + q3)).sin()
            + 2.0 * L2 * a * (2.0 * q2 + q3).sin())
        * q1d.powi(2);
    (big_h, small_h, inertia + coriolis + gravity + centrifugal)
}

/// Eq. 5 with x = [a_g, a_g_dot, a_m, a_m_dot, I], written out row by row.
fn eq5(t: f64, x: &[f64; 5], u: f64) -> [f64; 5] {
    use p::*;
    let (big_h, small_h, m_e) = eq26(x[0], t);
    [
        x[1],
        -C * I_G * I_G / big_h * x[0] - (K_VG + small_h) / big_h * x[1]
            + C * I_G / big_h * x[2]
            + (-m_e - M_CFG0 * sign(x[1])) / big_h,
        x[3],
        C * I_G / J * x[0] - C / J * x[2] - K_VM / J * x[3] + K_M / J * x[4]
            - M_CFM0 * sign(x[3]) / J,
        -K_W / L * x[3] - R / L * x[4] + K_U / L * u,
    ]
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * a.abs().max(b.abs()).max(1e-300)
}

#[test]
fn derivative_matches_eq5_at_random_states() {
    let plant = plant(Vec::new());
    let mut rng = Rng(7);
    for _ in 0..200 {
        let t = 30.0 * rng.next();
        let x = [
            rng.sym(1.5),
            rng.sym(1.0),
            rng.sym(150.0),
            rng.sym(100.0),
            rng.sym(3.0),
        ];
        let u = rng.sym(2.0);
        let mut dx = [0.0; 5];
        plant.derivative(t, &x, &[u], &mut dx);
        let want = eq5(t, &x, u);
        // Rows sum terms of very different size, so the tolerance is relative to the
        // largest term a row can have at these states (c·i_g/J·a_g, k_u/L·u, ...).
        let row_scale = [1.0, 2e4, 150.0, 2e6, 4e6];
        for i in 0..5 {
            assert!(
                (dx[i] - want[i]).abs() <= 1e-13 * row_scale[i],
                "row {i} at t = {t}, x = {x:?}: {} vs {}",
                dx[i],
                want[i]
            );
        }
    }
}

#[test]
fn outputs_signals_and_values() {
    let plant = plant(Vec::new());
    let x = [0.3, -0.2, 31.0, -18.0, 0.7];
    let mut y = [0.0; 3];
    plant.outputs(&x, &mut y);
    assert_eq!(y, [0.3, -18.0, 0.7]);
    assert_eq!(plant.output_names(), ["a_g", "a_m_dot", "I"]);
    assert_eq!(plant.state_names()[4], "I");
    let t = 2.5;
    let mut rho = [0.0; 5];
    plant.signals_at(t, &mut rho);
    let want = [
        (0.2f64 * t).sin(),
        0.2 * (0.2 * t).cos(),
        t.sin(),
        t.cos(),
        -t.sin(),
    ];
    // The evaluator uses libm (shared with generated code), std the platform's: 1e-15.
    for (a, b) in rho.iter().zip(&want) {
        assert!(close(*a, *b, 1e-15), "{a} vs {b}");
    }
    let (big_h, small_h, m_e) = eq26(x[0], t);
    assert!(close(value(&plant, "H", t, &x), big_h, 1e-14));
    assert!(close(value(&plant, "h", t, &x), small_h, 1e-14));
    assert!(close(value(&plant, "M_E", t, &x), m_e, 1e-13));
    assert_eq!(plant.value("q2", t, &x), Some(0.3));
    assert_eq!(plant.value("R", t, &x), Some(0.5));
    assert!(close(
        plant.value("q3", t, &x).unwrap_or(f64::NAN),
        t.sin(),
        1e-15
    ));
    assert_eq!(plant.value("t", t, &x), Some(t));
    assert_eq!(plant.value("u", t, &x), None);
    assert_eq!(plant.value("nope", t, &x), None);
}

fn injection(fault: usize, start: f64, end: f64, size: &str) -> FaultInjection {
    FaultInjection {
        fault,
        start,
        end,
        size: expr(size),
    }
}

#[test]
fn fault_injection_switches_on_at_start_and_off_at_end() {
    let plant = plant(vec![
        injection(2, 1.0, 2.0, "0.2"),
        injection(0, 0.5, f64::INFINITY, "0.02*sin(0.5*t)"),
        injection(2, 1.5, 3.0, "0.1"),
    ]);
    let sizes = |t: f64| {
        let mut s = [f64::NAN; 3];
        plant.fault_sizes(t, &mut s);
        s
    };
    assert_eq!(sizes(0.0), [0.0, 0.0, 0.0]);
    assert_eq!(
        sizes(0.999_999),
        [0.02 * (0.5f64 * 0.999_999).sin(), 0.0, 0.0]
    );
    assert_eq!(sizes(1.0)[2], 0.2, "on at start");
    assert_eq!(sizes(1.7)[2], 0.2 + 0.1, "overlapping injections add");
    assert_eq!(sizes(2.0)[2], 0.1, "the first is off at its end");
    assert_eq!(sizes(3.0)[2], 0.0);
    assert_eq!(sizes(100.0)[0], 0.02 * 50f64.sin());
    // The derivative sees the fault: row I changes by E·d = 1·(-I/L·dR) inside the window.
    let x = [0.1, 0.2, 10.0, 20.0, 0.6];
    let (mut off, mut on) = ([0.0; 5], [0.0; 5]);
    plant.derivative(0.9, &x, &[0.3], &mut off);
    plant.derivative(1.1, &x, &[0.3], &mut on);
    assert!(close(on[4] - off[4], -0.6 / 0.0005 * 0.2, 1e-12));
}

#[test]
fn additive_fault_is_regressor_times_size() {
    let plant = plant(vec![
        injection(0, 0.0, 10.0, "0.02"),
        injection(1, 0.0, 10.0, "0.03"),
        injection(2, 0.0, 10.0, "0.2"),
    ]);
    let (t, x) = (1.3, [0.2, -0.4, 20.0, 35.0, 0.7]);
    let mut d = [0.0; 3];
    plant.additive_faults(t, &x, &mut d);
    let (big_h, _, _) = eq26(x[0], t);
    assert!(
        close(d[0], -(-1.0) / big_h * 0.02, 1e-14),
        "d1 = -sign(a_g_dot)/H·dM_cfg0"
    );
    assert!(
        close(d[1], -1.0 / 0.001 * 0.03, 1e-14),
        "d2 = -sign(a_m_dot)/J·dM_cfm0"
    );
    assert!(close(d[2], -280.0, 1e-14), "d3 = -I/L·dR = -0.7/0.0005·0.2");
    plant.additive_faults(11.0, &x, &mut d);
    assert_eq!(d, [0.0; 3], "off after the window");
}

#[test]
fn fault_switching_inside_a_step_equals_split_steps() {
    let plant = plant(vec![injection(2, 1.0003, 5.0, "0.2")]);
    let x0 = [0.1, 0.2, 10.0, 20.0, 0.6];
    let mut one = x0;
    plant.rk4_step(1.0, &mut one, &[0.3], 1e-3);
    let mut two = x0;
    plant.rk4_step(1.0, &mut two, &[0.3], 3e-4);
    plant.rk4_step(1.0003, &mut two, &[0.3], 7e-4);
    for i in 0..5 {
        assert!(
            close(one[i], two[i], 1e-12),
            "{i}: {} vs {}",
            one[i],
            two[i]
        );
    }
}

#[test]
fn missing_extra_and_repeated_signals_are_errors() {
    let model = servo();
    let mut given = signals();
    given.retain(|(n, _)| n != "q3_dot");
    let err = Plant::new(&model, &given, Vec::new()).err();
    assert_eq!(err, Some(PlantError::MissingSignal("q3_dot".into())));
    let mut given = signals();
    given.push(("q4".into(), expr("t")));
    let err = Plant::new(&model, &given, Vec::new()).err();
    assert!(matches!(err, Some(PlantError::ExtraSignal { ref name, .. }) if name == "q4"));
    let mut given = signals();
    given.push(("q1".into(), expr("t")));
    let err = Plant::new(&model, &given, Vec::new()).err();
    assert_eq!(err, Some(PlantError::DuplicateSignal("q1".into())));
    let mut given = signals();
    given[0].1 = expr("sin(w*t)");
    let err = Plant::new(&model, &given, Vec::new()).err();
    assert!(matches!(err, Some(PlantError::Signal { ref signal, .. }) if signal == "q1"));
    let bad = vec![injection(3, 0.0, 1.0, "1")];
    let err = Plant::new(&model, &signals(), bad).err();
    assert!(matches!(
        err,
        Some(PlantError::UnknownFault {
            fault: 3,
            count: 3,
            ..
        })
    ));
    let bad = vec![injection(0, 2.0, 1.0, "1")];
    let err = Plant::new(&model, &signals(), bad).err();
    assert!(matches!(err, Some(PlantError::Window { .. })));
    let bad = vec![injection(0, 0.0, 1.0, "a_g")];
    let err = Plant::new(&model, &signals(), bad).err();
    assert!(matches!(err, Some(PlantError::Size { injection: 0, .. })));
}

/// The test controller of the brief: a PD law on the joint angle with gravity feed-forward,
/// making a_g follow sin 0.5t (motor torque ≈ k_m·k_u·u/R).
fn controller(plant: &Plant, t: f64, x: &[f64]) -> f64 {
    let v = |n: &str| value(plant, n, t, x);
    let (r, k_u, k_m, i_g) = (v("R"), v("k_u"), v("k_m"), v("i_g"));
    let e = (0.5 * t).sin() - x[0];
    let e_dot = 0.5 * (0.5 * t).cos() - x[3] / i_g;
    r / (k_u * k_m) * (v("M_E") / i_g + 2.0 * e + 0.2 * e_dot)
}

/// What a closed-loop run records.
struct Run {
    /// The state at 3.7 s (just after the motor's stick phase) and at 8 s.
    x_mid: [f64; 5],
    x_end: [f64; 5],
    /// Sign changes of a_g_dot and a_m_dot between samples (across zeros).
    flips_g: usize,
    flips_m: usize,
    /// Samples at which the motor speed is exactly 0 (held by friction).
    stuck: usize,
}

/// Runs the servo for 8 s with the controller sampled every 1 ms and held, RK4 steps of
/// `h` (the last one in each sample period shortened to end on the next sample).
fn run(plant: &Plant, h: f64) -> Run {
    const TS: f64 = 1e-3;
    let mut x = [0.0, 0.5, 0.0, 50.0, 0.0];
    let mut r = Run {
        x_mid: x,
        x_end: x,
        flips_g: 0,
        flips_m: 0,
        stuck: 0,
    };
    let full = (TS / h + 1e-9).floor() as usize;
    let rest = TS - full as f64 * h;
    let mut last = [x[1], x[3]]; // last nonzero speeds
    for k in 0..8000 {
        let t = k as f64 * TS;
        let u = [controller(plant, t, &x)];
        for j in 0..full {
            plant.rk4_step(t + j as f64 * h, &mut x, &u, h);
        }
        if rest > 1e-12 {
            plant.rk4_step(t + full as f64 * h, &mut x, &u, rest);
        }
        r.flips_g += usize::from(x[1] * last[0] < 0.0);
        r.flips_m += usize::from(x[3] * last[1] < 0.0);
        for (l, v) in last.iter_mut().zip([x[1], x[3]]) {
            *l = if v == 0.0 { *l } else { v };
        }
        r.stuck += usize::from(x[3] == 0.0);
        if k + 1 == 3700 {
            r.x_mid = x;
        }
    }
    r.x_end = x;
    r
}

/// Largest state difference, each state scaled by its size in this run.
fn diff(a: &[f64; 5], b: &[f64; 5]) -> f64 {
    // Scales: 1 rad, 0.5 rad/s, 100 rad, 50 rad/s, 1 A (the trajectory's amplitudes).
    let scale = [1.0, 0.5, 100.0, 50.0, 1.0];
    (0..5)
        .map(|i| (a[i] - b[i]).abs() / scale[i])
        .fold(0.0, f64::max)
}

/// Differences between successive halvings of h and their ratios.
struct Convergence {
    diffs: Vec<f64>,
    ratios: Vec<f64>,
}

impl Convergence {
    fn new(states: &[[f64; 5]]) -> Convergence {
        let diffs: Vec<f64> = states.windows(2).map(|w| diff(&w[0], &w[1])).collect();
        let ratios = diffs.windows(2).map(|w| w[0] / w[1]).collect();
        Convergence { diffs, ratios }
    }

    fn show(&self) -> String {
        let d: Vec<String> = self.diffs.iter().map(|d| format!("{d:.3e}")).collect();
        format!("differences {}, ratios {:.2?}", d.join(", "), self.ratios)
    }

    /// Each difference smaller than the one before, by more than second order would give.
    fn is_fourth_order(&self) -> bool {
        self.diffs.windows(2).all(|w| w[1] < w[0]) && self.ratios.iter().all(|&r| r > 8.0)
    }
}

const STEPS: [f64; 4] = [4e-4, 2e-4, 1e-4, 5e-5];

#[test]
fn rk4_converges_across_speed_reversals_and_the_motor_stick() {
    let mut plant = plant(Vec::new());
    let runs: Vec<Run> = STEPS.iter().map(|&h| run(&plant, h)).collect();
    let mid = Convergence::new(&runs.iter().map(|r| r.x_mid).collect::<Vec<_>>());
    let end = Convergence::new(&runs.iter().map(|r| r.x_end).collect::<Vec<_>>());
    let last = &runs[3];
    println!("h = {STEPS:?}");
    println!("located, at 3.7 s: {}", mid.show());
    println!("located, at 8 s:   {}", end.show());
    println!(
        "sign changes between samples: a_g_dot {}, a_m_dot {}; samples with the motor stuck: {}",
        last.flips_g, last.flips_m, last.stuck
    );
    assert!(last.flips_g >= 1, "a speed reversal of a_g_dot happens");
    assert!(last.flips_m >= 1, "and of a_m_dot");
    assert!(last.stuck >= 5, "the motor sticks at its reversal");
    assert!(mid.is_fourth_order(), "{}", mid.show());
    assert!(end.is_fourth_order(), "{}", end.show());
    plant.set_event_location(false);
    let runs: Vec<Run> = STEPS.iter().map(|&h| run(&plant, h)).collect();
    let mid = Convergence::new(&runs.iter().map(|r| r.x_mid).collect::<Vec<_>>());
    let end = Convergence::new(&runs.iter().map(|r| r.x_end).collect::<Vec<_>>());
    println!("plain RK4, at 3.7 s: {}", mid.show());
    println!("plain RK4, at 8 s:   {}", end.show());
}

/// A block on a floor: ẋ = v, v̇ = (u − μ sign v)/m, with Coulomb friction μ = 2.
fn block() -> Model {
    let json = r#"{
        "name": "block",
        "states": [{ "name": "x", "unit": "m" }, { "name": "v", "unit": "m/s" }],
        "inputs": [{ "name": "u", "unit": "N" }],
        "outputs": ["x"],
        "parameters": {
            "m": { "value": 1.0, "unit": "kg" },
            "mu": { "value": 2.0, "unit": "N" }
        },
        "F": [[0, 1], [0, 0]],
        "G": [[0], ["1/m"]],
        "B": [0, "-mu*sign(v)/m"],
        "faults": [{ "name": "d", "enters": "v", "size": "dmu", "unit": "N",
                     "regressor": "-sign(v)/m" }]
    }"#;
    Model::from_json_str(json, "block.json").unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn friction_holds_a_block_exactly_until_the_force_exceeds_it() {
    let plant = Plant::new(&block(), &[], Vec::new()).unwrap_or_else(|e| panic!("{e}"));
    // v0 = 1, u = 1 < μ: v = 1 - t stops at t = 1 with x = 1/2 and sticks; from t = 2,
    // u = 3 > μ: v = t - 2, x = 1/2 + (t - 2)²/2. The step h = 2/67 puts t = 1 mid-step.
    let (h, mut x) = (2.0 / 67.0, [0.0, 1.0]);
    let mut stuck_at_two = [f64::NAN; 2];
    for k in 0..100 {
        let u = if k < 67 { 1.0 } else { 3.0 };
        plant.rk4_step(k as f64 * h, &mut x, &[u], h);
        if k == 65 {
            stuck_at_two = x;
        }
    }
    let t = 100.0 * h;
    assert_eq!(stuck_at_two[1], 0.0, "held exactly");
    assert!((stuck_at_two[0] - 0.5).abs() < 1e-12, "{stuck_at_two:?}");
    let want = [0.5 + (t - 2.0).powi(2) / 2.0, t - 2.0];
    assert!(
        (x[0] - want[0]).abs() < 1e-9 && (x[1] - want[1]).abs() < 1e-9,
        "{x:?} vs {want:?}"
    );
}

#[test]
fn steps_from_rest_are_plain_rk4_and_stay_finite() {
    let plant = plant(Vec::new());
    let mut x = [0.0; 5];
    for k in 0..1000 {
        plant.rk4_step(k as f64 * 1e-4, &mut x, &[0.0], 1e-4);
    }
    assert!(x.iter().all(|v| v.is_finite()), "{x:?}");
}
