//! The design value: open-loop rows and what closing them would cost, and the JSON round trip.

mod common;

use faer::Mat;
use lda_synth::design::{design, Design};
use lda_synth::feedback::{closed_loop, Feedback};

#[test]
fn servo_open_loop_rows_integrate_the_motor_speed() {
    let model = common::servo();
    let d = design(&model, &model.default_point(), &[]).expect("design");
    let rows: Vec<(usize, Vec<String>, bool)> = d
        .observers
        .iter()
        .flat_map(|o| {
            o.open_loop
                .iter()
                .map(|r| (r.row, r.integrates.clone(), r.reset.is_some()))
        })
        .collect();
    // O1 row 3 (c·i_g/H·a_m) and O2 row 2 integrate the motor speed; the motor angle is not
    // measured, so neither can be reset from y.
    let speed = vec!["a_m_dot".to_string()];
    assert_eq!(rows, vec![(3, speed.clone(), false), (2, speed, false)]);
}

/// Any proportional feedback into the rows past v leaves the closed loop singular, with the
/// kernel vector e_{v+1} = 1/T0, z = 1: a constant error in row v+1 looks like a constant
/// fault (both enter row v). This is the identifiability statement of the open-loop note.
#[test]
fn feedback_into_open_loop_rows_cannot_separate_a_constant_fault() {
    let mut seed = common::Lcg(7);
    for (k, v) in [(3usize, 2usize), (2, 1), (4, 1), (4, 2)] {
        for _ in 0..20 {
            let t0 = 0.1 + seed.next_f64();
            let mut kp: Vec<f64> = (0..k).map(|_| 100.0 * seed.sym()).collect();
            kp[0] = kp[0].abs() + 1.0;
            let mut ki = vec![0.0; k];
            ki[v - 1] = 1.0 / t0;
            let a = closed_loop(
                k,
                &Feedback {
                    kp,
                    ki,
                    integral_row: Some(v - 1),
                },
            );
            let mut x = Mat::<f64>::zeros(k + 1, 1);
            x[(v, 0)] = 1.0 / t0;
            x[(k, 0)] = 1.0;
            let ax = &a * &x;
            assert!(ax.norm_l2() <= 1e-12 * a.norm_l2(), "k = {k}, v = {v}");
        }
    }
}

#[test]
fn design_json_round_trips() {
    let model = common::servo();
    let d = design(&model, &model.default_point(), &[]).expect("design");
    let text = serde_json::to_string(&d).expect("serialise");
    let back: Design = serde_json::from_str(&text).expect("deserialise");
    assert_eq!(serde_json::to_string(&back).expect("again"), text);
    assert_eq!(back.rates.len(), 2, "H_dot and h_dot");
}
