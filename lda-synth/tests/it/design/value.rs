//! The design value: open-loop rows and what closing them would cost, and its JSON.

use faer::Mat;
use lda_synth::design::feedback::{closed_loop, Feedback};
use lda_synth::lang::expr::Expr;
use lda_synth::{Analysis, Design};

fn servo_design() -> Design {
    let model = crate::common::servo();
    Design::new(&Analysis::of(&model).expect("analysis")).expect("design")
}

#[test]
fn servo_open_loop_rows_integrate_the_motor_speed() {
    let d = servo_design();
    let rows: Vec<(usize, Vec<String>, bool)> = d
        .observers
        .iter()
        .flat_map(|o| {
            o.open_loop
                .iter()
                .map(|r| (r.row + 1, r.integrates.clone(), r.reset.is_some()))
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
    let mut seed = crate::common::Lcg(7);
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

/// The JSON is the typed design written at the edge: rows 1-based, every expression a string
/// that parses back to the same tree.
#[test]
fn design_json_writes_the_typed_values() {
    let d = servo_design();
    let json = serde_json::to_value(&d).expect("serialise");
    assert_eq!(
        json["rates"].as_object().map(|r| r.len()),
        Some(2),
        "H_dot and h_dot"
    );
    for (o, j) in d
        .observers
        .iter()
        .zip(json["observers"].as_array().into_iter().flatten())
    {
        assert_eq!(j["entry_row"].as_u64(), Some(o.entry_row as u64 + 1));
        let back = |v: &serde_json::Value| Expr::parse(v.as_str().unwrap_or("?")).ok();
        for (row, jrow) in o.phi.iter().zip(j["Phi"].as_array().into_iter().flatten()) {
            for (e, je) in row.iter().zip(jrow.as_array().into_iter().flatten()) {
                assert_eq!(back(je).as_ref(), Some(e), "{}: Φ entry {je}", o.fault);
            }
        }
        for (e, je) in o
            .bstar
            .iter()
            .zip(j["Bstar"].as_array().into_iter().flatten())
        {
            assert_eq!(back(je).as_ref(), Some(e), "{}: B* entry {je}", o.fault);
        }
        let regressor = &j["identification"]["regressor"];
        assert_eq!(back(regressor).as_ref(), Some(&o.identification.regressor));
        let rows: Vec<u64> = j["open_loop"]
            .as_array()
            .into_iter()
            .flatten()
            .filter_map(|r| r["row"].as_u64())
            .collect();
        let want: Vec<u64> = o.open_loop.iter().map(|r| r.row as u64 + 1).collect();
        assert_eq!(rows, want);
    }
}
