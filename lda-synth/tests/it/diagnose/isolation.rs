//! Isolation structures, the fault-signature matrix and explained failures, checked by their
//! defining properties: every residual generator satisfies eq. 8 and its ΦE_j vanishes exactly
//! for the faults it must be blind to (computed here from Φ and E, not taken from the
//! synthesis' own verdicts); an unobservable state is shown to be one by a vector of the kernel
//! of F and C found by hand.

use crate::common::dynamics_residual;
use faer::Mat;
use lda_synth::diagnose::isolation::isolability;
use lda_synth::synth::explain::{explain, Condition, Explanation};
use lda_synth::{synthesize_spec, Model, Spec, Tolerances};
use serde_json::json;

/// The servo with other outputs (C follows from the names).
fn servo_with(outputs: &[&str]) -> Model {
    let text =
        std::fs::read_to_string(crate::common::servo_path()).unwrap_or_else(|e| panic!("{e}"));
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{e}"));
    v["outputs"] = json!(outputs);
    Model::from_json_str(&v.to_string(), "servo-outputs.json").unwrap_or_else(|e| panic!("{e}"))
}

/// The explanation of fault `f`'s missing identification observer in the model `json`.
fn why_none(json: &str, f: usize) -> (Model, Explanation) {
    let m = Model::from_json_str(json, "explained.json").unwrap_or_else(|e| panic!("{e}"));
    let ev = m
        .evaluate(&m.default_point())
        .unwrap_or_else(|e| panic!("{e}"));
    let tol = Tolerances::default();
    let spec = Spec::identification(&m, f);
    let no = synthesize_spec(&m, &ev, &spec, &tol)
        .err()
        .unwrap_or_else(|| panic!("fault {f} has an observer"));
    let why = explain(&m, &ev, &spec, &no, &tol);
    (m, why)
}

/// |ΦE_j| relative to |Φ||E_j|, from the matrices alone.
fn image_rel(phi: &Mat<f64>, e: &Mat<f64>, j: usize) -> f64 {
    let (mut num, mut den) = (0.0f64, 0.0f64);
    for i in 0..phi.nrows() {
        let (mut s, mut a) = (0.0, 0.0);
        for r in 0..phi.ncols() {
            s += phi[(i, r)] * e[(r, j)];
            a += (phi[(i, r)] * e[(r, j)]).abs();
        }
        num = num.max(s.abs());
        den = den.max(a);
    }
    if den == 0.0 {
        0.0
    } else {
        num / den
    }
}

#[test]
fn with_the_gear_angle_and_the_current_one_blind_residuals_isolate_all_three_faults() {
    let m = servo_with(&["a_g", "I"]);
    let ev = m
        .evaluate(&m.default_point())
        .unwrap_or_else(|e| panic!("{e}"));
    let iso = isolability(&m, &ev, &Tolerances::default());
    assert_eq!(iso.isolable(&m), vec!["d1", "d2", "d3"]);
    assert_eq!(iso.detectable(&m), vec!["d1", "d2", "d3"]);
    for blind in 0..3 {
        let r = iso
            .residuals
            .iter()
            .find(|r| r.spec.blind == vec![blind])
            .unwrap_or_else(|| panic!("no residual blind to fault {blind} alone"));
        let o = r
            .observer
            .as_ref()
            .unwrap_or_else(|e| panic!("{}: {e}", r.name));
        assert!((3..=4).contains(&o.order), "{}: order {}", r.name, o.order);
        let resid = dynamics_residual(&o.phi, &ev.f, &o.fstar, &o.mstar, &ev.c);
        assert!(resid < 1e-12, "{}: eq. 8 residual {resid:e}", r.name);
        for j in 0..3 {
            let rel = image_rel(&o.phi, &ev.e, j);
            if j == blind {
                assert!(rel < 1e-12, "{}: ΦE_{j} = {rel:e} relative", r.name);
            } else {
                assert!(rel > 1e-6, "{}: blind to fault {j} ({rel:e})", r.name);
            }
        }
    }
    // The scheme separates every pair: the signature columns of the faults differ.
    let col = |f: usize| -> Vec<bool> {
        iso.scheme
            .iter()
            .map(|&i| iso.residuals[i].sees().contains(&f))
            .collect()
    };
    for f in 0..3 {
        assert!(
            col(f).iter().any(|x| *x),
            "fault {f} undetected by the scheme"
        );
        for g in f + 1..3 {
            assert_ne!(
                col(f),
                col(g),
                "faults {f} and {g} not separated by the scheme"
            );
        }
    }
}

#[test]
fn with_motor_speed_and_current_only_d3_is_isolable_and_the_gear_angle_is_unobservable() {
    let m = servo_with(&["a_m_dot", "I"]);
    let ev = m
        .evaluate(&m.default_point())
        .unwrap_or_else(|e| panic!("{e}"));
    let iso = isolability(&m, &ev, &Tolerances::default());
    assert_eq!(iso.isolable(&m), vec!["d3"]);
    assert_eq!(iso.detectable(&m), vec!["d3"]);
    // By hand: F and C depend on a_g and a_m only through the torsion a_m − i_g·a_g, so
    // δ = e_{a_g} + i_g·e_{a_m} is in the kernel of F and of C: a_g is unobservable.
    let i_g = ev.values["i_g"];
    let delta = Mat::from_fn(5, 1, |i, _| match i {
        0 => 1.0,
        2 => i_g,
        _ => 0.0,
    });
    let (fd, cd) = (&ev.f * &delta, &ev.c * &delta);
    let scale = ev.values["c"] * i_g * i_g / ev.values["J"];
    assert!((0..5).all(|i| fd[(i, 0)].abs() <= 1e-12 * scale));
    assert!((0..2).all(|i| cd[(i, 0)] == 0.0));
    for (f, name) in [(0, "d1"), (1, "d2")] {
        let v = &iso.faults[f];
        assert!(!v.detectable && !v.isolable, "{name}: {v:?}");
        let (_, why) = v
            .why
            .as_ref()
            .unwrap_or_else(|| panic!("{name}: no reason"));
        // Row 2 of B (M_E and the gear friction, in a_g_dot) blocks, needing a_g.
        let b = why
            .blocked
            .iter()
            .find(|b| b.row == 1)
            .unwrap_or_else(|| panic!("{name}: row 2 of B not named: {why:?}"));
        assert_eq!(b.unobservable, vec![0], "{name}: {why:?}");
        assert!(
            why.relaxations
                .iter()
                .any(|r| r.drop == vec![Condition::Term(1)]),
            "{name}: {why:?}"
        );
        let text = why.describe(&m);
        assert!(text.contains("`a_g` is unobservable"), "{text}");
    }
}

#[test]
fn two_faults_in_one_equation_name_each_other_as_the_failing_decoupling() {
    let json = r#"{
        "name": "same-row", "states": [{"name": "x1"}, {"name": "x2"}],
        "outputs": ["x1"], "F": [[0, 1], [-1, -0.5]],
        "faults": [
            {"name": "d1", "enters": "x2", "size": "s1", "regressor": "1"},
            {"name": "d2", "enters": "x2", "size": "s2", "regressor": "1"}
        ]
    }"#;
    for (f, other) in [(0, 1), (1, 0)] {
        let (m, why) = why_none(json, f);
        // Without the decoupling, y = x1 with x1' = x2 gives the order-2 observer Φ = I.
        assert_eq!(why.relaxations.len(), 1, "{why:?}");
        assert_eq!(why.relaxations[0].drop, vec![Condition::Blind(other)]);
        assert_eq!(why.relaxations[0].order, 2);
        let text = why.describe(&m);
        assert!(
            text.contains(&format!("`{}`", m.faults[other].name)),
            "{text}"
        );
    }
}

#[test]
fn the_isolation_section_gives_the_rows_and_a_sensor_fault_is_seen_through_its_output() {
    let text =
        std::fs::read_to_string(crate::common::servo_path()).unwrap_or_else(|e| panic!("{e}"));
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{e}"));
    v["faults"]
        .as_array_mut()
        .unwrap_or_else(|| panic!("faults"))
        .push(json!({"name": "d_I", "sensor": "I", "size": "b", "regressor": "1"}));
    v["isolation"] = json!([
        {"name": "no_current", "blind": ["d_I", "d2", "d3"]},
        {"name": "detect"}
    ]);
    let m = Model::from_json_str(&v.to_string(), "iso.json").unwrap_or_else(|e| panic!("{e}"));
    let ev = m
        .evaluate(&m.default_point())
        .unwrap_or_else(|e| panic!("{e}"));
    let iso = isolability(&m, &ev, &Tolerances::default());
    let names: Vec<&str> = iso.residuals.iter().map(|r| r.name.as_str()).collect();
    assert_eq!(names, vec!["no_current", "detect"]);
    let i_out = 2;
    let blind = iso.residuals[0]
        .observer
        .as_ref()
        .unwrap_or_else(|e| panic!("{e}"));
    // Blind to the current sensor's fault: the observer does not read y_I at all.
    assert_eq!(blind.n[i_out], 0.0);
    assert!((0..blind.order).all(|k| blind.mstar[(k, i_out)] == 0.0));
    assert!(!blind.sees.contains(&3) && !blind.sees.contains(&2));
    let detect = iso.residuals[1]
        .observer
        .as_ref()
        .unwrap_or_else(|e| panic!("{e}"));
    let reads_i =
        detect.n[i_out] != 0.0 || (0..detect.order).any(|k| detect.mstar[(k, i_out)] != 0.0);
    assert!(detect.sees.contains(&3) && reads_i);
}

#[test]
fn a_fault_of_an_unmeasured_uncoupled_state_is_said_never_to_reach_the_outputs() {
    // x2' = -b x2 + d2 with y = x1 and nothing coupling x2 to x1: C F^k e2 = 0 for every k.
    let json = r#"{
        "name": "lags", "states": [{"name": "x1"}, {"name": "x2"}],
        "outputs": ["x1"], "F": [[-2, 0], [0, -3]],
        "faults": [
            {"name": "d1", "enters": "x1", "size": "s1", "regressor": "1"},
            {"name": "d2", "enters": "x2", "size": "s2", "regressor": "1"}
        ]
    }"#;
    let (m, why) = why_none(json, 1);
    assert_eq!(why.never_seen, vec![1]);
    let text = why.describe(&m);
    assert!(
        text.contains("`d2` never reaches the outputs [x1]"),
        "{text}"
    );
    // d1 enters the measured state itself, so its observer (y = x1, order 1) exists.
    let ev = m
        .evaluate(&m.default_point())
        .unwrap_or_else(|e| panic!("{e}"));
    let tol = Tolerances::default();
    assert!(synthesize_spec(&m, &ev, &Spec::identification(&m, 0), &tol).is_ok());
}

/// `joints` servos side by side (`tests/support/src/servos.rs`), evaluated at their point.
fn servos(joints: usize) -> (Model, lda_synth::Evaluated) {
    let text =
        std::fs::read_to_string(crate::common::servo_path()).unwrap_or_else(|e| panic!("{e}"));
    let text = lda_test_support::servos::side_by_side(&text, joints);
    let m = Model::from_json_str(&text, "servos.json").unwrap_or_else(|e| panic!("{e}"));
    let ev = m
        .evaluate(&m.default_point())
        .unwrap_or_else(|e| panic!("{e}"));
    (m, ev)
}

#[test]
fn three_servos_isolate_as_the_servo_does_joint_by_joint() {
    // Expected: the one servo, a model of one part, analysed whole.
    let one = crate::common::servo();
    let one_ev = one
        .evaluate(&one.default_point())
        .unwrap_or_else(|e| panic!("{e}"));
    let tol = Tolerances::default();
    let want = isolability(&one, &one_ev, &tol);
    let nf = one.faults.len();
    let (m, ev) = servos(3);
    let got = isolability(&m, &ev, &tol);
    // The rows are the servo's, part by part: each sees faults of its joint only.
    assert_eq!(got.residuals.len(), 3 * want.residuals.len());
    for (k, r) in got.residuals.iter().enumerate() {
        let (joint, w) = (
            k / want.residuals.len(),
            &want.residuals[k % want.residuals.len()],
        );
        let shifted: Vec<usize> = w.sees().iter().map(|f| f + joint * nf).collect();
        assert_eq!(r.sees(), shifted.as_slice(), "{}", r.name);
        let order = |o: &Result<lda_synth::Observer, _>| o.as_ref().map(|o| o.order).ok();
        assert_eq!(order(&r.observer), order(&w.observer), "{}", r.name);
    }
    for v in &got.faults {
        let w = &want.faults[v.fault % nf];
        let joint = v.fault / nf;
        let confused: Vec<usize> = w.confused_with.iter().map(|f| f + joint * nf).collect();
        assert_eq!(
            (v.detectable, v.isolable, &v.confused_with),
            (w.detectable, w.isolable, &confused),
            "{}",
            m.faults[v.fault].name
        );
    }
}

#[test]
fn a_residual_within_one_joint_is_synthesised_on_it_as_on_the_whole() {
    let (m, ev) = servos(2);
    let tol = Tolerances::default();
    // Blind to the second fault of joint 0 and to all of joint 1, sensitive to the rest of 0.
    let nf = m.faults.len() / 2;
    let blind: Vec<usize> = std::iter::once(1).chain(nf..2 * nf).collect();
    let spec = Spec::residual(&m, &blind, None);
    let got = synthesize_spec(&m, &ev, &spec, &tol).unwrap_or_else(|e| panic!("{e}"));
    let whole = lda_synth::synth::search::synthesize_spec(&m, &ev, &spec, &tol)
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        (got.order, &got.sees, &got.blind),
        (whole.order, &whole.sees, &whole.blind)
    );
    assert_eq!(got.outputs, whole.outputs);
    // Φ vanishes off joint 0's states; on them it is the whole model's (up to sign).
    let n0 = m.n() / 2;
    let scale = (0..got.phi.nrows())
        .flat_map(|i| (0..m.n()).map(move |j| (i, j)))
        .fold(0.0f64, |a, (i, j)| a.max(whole.phi[(i, j)].abs()));
    for i in 0..got.phi.nrows() {
        for j in 0..m.n() {
            if j >= n0 {
                assert_eq!(got.phi[(i, j)], 0.0, "Φ[{i}][{j}]");
            }
            let d = (got.phi[(i, j)].abs() - whole.phi[(i, j)].abs()).abs();
            assert!(
                d <= 1e-9 * scale,
                "Φ[{i}][{j}]: {} against {}",
                got.phi[(i, j)],
                whole.phi[(i, j)]
            );
        }
    }
}
