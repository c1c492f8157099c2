//! No observer is accepted whose eq. 8 does not hold.
//!
//! Three operating points of the servo spread the scales of F so far (L = 10⁻¹² H gives
//! R/L = 5·10¹¹ beside 1; i_g = 10⁻⁴ makes c·i_g²/H ≈ 10⁻⁸; c = 10¹² N·m/rad) that the rank
//! and zero decisions of the synthesis go wrong at some orders; those observers once came out
//! with relative eq. 8 residuals of 1.0 and 0.1. Here every observer the synthesis returns is
//! multiplied out by this file (C*Φ − NC, ΦF − F*Φ − M*C, G* − ΦG, and the decoupling ΦE_j
//! against the size of its terms) and must satisfy eq. 8 to the tolerance of the synthesis;
//! where an order is rejected, the reason names the residual, the tolerance and the
//! conditioning. A change of the units of a state leaves the orders and verdicts of the
//! servo unchanged.

use crate::common::{
    abs_prod, column_relative, dynamics_residual, row_mat, servo, servo_path, shift,
};
use faer::Mat;
use lda_synth::synth::{Conditioning, Why};
use lda_synth::{synthesize, Evaluated, Model, NoObserver, Observer, Point, Tolerances};
use serde_json::{json, Value};

/// The servo's observers at its operating point with one value changed.
fn observers(
    model: &Model,
    name: &str,
    value: f64,
) -> (Evaluated, Vec<Result<Observer, NoObserver>>) {
    let mut point: Point = model.default_point();
    point.set(name, value).expect("a parameter of the servo");
    let ev = model.evaluate(&point).expect("the point evaluates");
    let tol = Tolerances::default();
    let obs = (0..model.faults.len())
        .map(|i| synthesize(model, &ev, i, &tol))
        .collect();
    (ev, obs)
}

/// The largest relative residual of eq. 8 and of the decoupling, by this file's products.
fn residual(o: &Observer, ev: &Evaluated) -> f64 {
    let n = row_mat(&o.n);
    let phi1 = Mat::from_fn(1, o.phi.ncols(), |_, j| o.phi[(0, j)]);
    let out = &phi1 - &n * &ev.c;
    let out_size = Mat::from_fn(1, o.phi.ncols(), |_, j| phi1[(0, j)].abs()) + abs_prod(&n, &ev.c);
    let dynamics = dynamics_residual(&o.phi, &ev.f, &shift(o.order), &o.mstar, &ev.c);
    let input = column_relative(&(&o.gstar - &o.phi * &ev.g), &abs_prod(&o.phi, &ev.g));
    let decoupling = (0..ev.e.ncols())
        .filter(|&j| j != o.fault)
        .map(|j| {
            let w = Mat::from_fn(ev.e.nrows(), 1, |i, _| ev.e[(i, j)]);
            column_relative(&(&o.phi * &w), &abs_prod(&o.phi, &w))
        })
        .fold(0.0, f64::max);
    column_relative(&out, &out_size)
        .max(dynamics)
        .max(input)
        .max(decoupling)
}

/// Largest over smallest nonzero |F_ij|.
fn spread(f: &Mat<f64>) -> f64 {
    let mags: Vec<f64> = (0..f.nrows())
        .flat_map(|i| (0..f.ncols()).map(move |j| (i, j)))
        .map(|(i, j)| f[(i, j)].abs())
        .filter(|x| *x > 0.0)
        .collect();
    mags.iter().cloned().fold(0.0, f64::max) / mags.iter().cloned().fold(f64::INFINITY, f64::min)
}

/// The rejections of one fault, as (order, conditioning).
fn rejections(e: &NoObserver) -> Vec<(usize, Conditioning)> {
    e.attempts
        .iter()
        .flat_map(|a| {
            a.reasons.iter().filter_map(move |w| match w {
                Why::Residual(c) => Some((a.order, *c)),
                _ => None,
            })
        })
        .collect()
}

/// Every accepted observer satisfies eq. 8 and the decoupling; every rejection states a
/// residual above the tolerance of the synthesis and the spread of F at the point.
fn check_point(name: &str, value: f64) -> Vec<Result<Observer, NoObserver>> {
    let model = servo();
    let (ev, obs) = observers(&model, name, value);
    let tol = Tolerances::default().eq8;
    for (i, r) in obs.iter().enumerate() {
        match r {
            Ok(o) => {
                let res = residual(o, &ev);
                assert!(
                    res <= tol,
                    "{name}={value}: d{} accepted with residual {res:e}",
                    i + 1
                );
            }
            Err(e) => {
                for (order, c) in rejections(e) {
                    assert!(
                        c.residual > c.tolerance && c.tolerance == tol,
                        "{name}={value}: d{} order {order}: {c:?}",
                        i + 1
                    );
                    let want = spread(&ev.f);
                    assert!(
                        (c.spread - want).abs() <= 1e-12 * want,
                        "{name}={value}: spread {} vs {want}",
                        c.spread
                    );
                    assert!(
                        c.condition >= 1.0,
                        "{name}={value}: condition {}",
                        c.condition
                    );
                }
            }
        }
    }
    obs
}

#[test]
fn the_servo_keeps_orders_3_2_1_at_rounding_residuals() {
    let model = servo();
    let point = model.default_point();
    let ev = model.evaluate(&point).expect("the point evaluates");
    for (i, want) in [3, 2, 1].into_iter().enumerate() {
        let o = synthesize(&model, &ev, i, &Tolerances::default())
            .unwrap_or_else(|e| panic!("d{}: {e}", i + 1));
        assert_eq!(o.order, want, "d{}", i + 1);
        // Rounding: a few units of 1e-16 relative to the terms.
        assert!(
            residual(&o, &ev) <= 1e-14,
            "d{}: {:e}",
            i + 1,
            residual(&o, &ev)
        );
    }
}

#[test]
fn a_tiny_inductance_accepts_no_observer_that_violates_eq8() {
    // R/L = 5e11: d2 was accepted at order 2 with a residual of 1.0.
    let obs = check_point("L", 1e-12);
    let d2 = obs[1]
        .as_ref()
        .expect_err("d2 has no valid observer at L = 1e-12");
    let rejected = rejections(d2);
    assert!(rejected.iter().any(|(order, _)| *order == 2), "{d2}");
    // The spread of F is that of R/L = 5e11 against the unit entries of the chain rows.
    assert!(rejected.iter().all(|(_, c)| c.spread >= 1e11), "{d2}");
    // The text names the residual, the tolerance and the conditioning.
    let text = d2.to_string();
    assert!(
        text.contains("violates eq. 8 (relative residual") && text.contains("> tolerance 1e-9"),
        "{text}"
    );
    assert!(
        text.contains("condition number") && text.contains("entries of F spanning"),
        "{text}"
    );
}

#[test]
fn a_tiny_gear_ratio_accepts_no_observer_that_violates_eq8() {
    // i_g = 1e-4: d1 dropped to order 2 with a residual of 1.0.
    let obs = check_point("i_g", 1e-4);
    if let Ok(o) = &obs[0] {
        assert!(o.order >= 3, "d1 at order {}", o.order);
    }
}

#[test]
fn a_huge_stiffness_accepts_no_observer_that_violates_eq8() {
    // c = 1e12: d1 was accepted at order 3 with a residual of 0.1; d2 and d3 do not involve c
    // in the rows they decide on and keep their orders.
    let obs = check_point("c", 1e12);
    let orders: Vec<Option<usize>> = obs
        .iter()
        .map(|r| r.as_ref().ok().map(|o| o.order))
        .collect();
    assert_eq!(&orders[1..], &[Some(2), Some(1)]);
}

/// The servo file with the motor angle a_m in mrad: x̃ = 1000·a_m, so row a_m of F is
/// multiplied by 1000 and column a_m divided by it (F̃ = D F D⁻¹); nothing else uses a_m.
fn servo_in_mrad() -> Model {
    let text = std::fs::read_to_string(servo_path()).expect("servo.json readable");
    let mut v: Value = serde_json::from_str(&text).expect("servo.json is JSON");
    let am = 2;
    let scale = |e: &Value, factor: &str| -> Value {
        match e {
            Value::Number(x) if x.as_f64() == Some(0.0) => json!(0),
            Value::Number(x) => json!(format!("({x})*{factor}")),
            Value::String(s) => json!(format!("({s})*{factor}")),
            other => other.clone(),
        }
    };
    let f = v["F"].as_array_mut().expect("F rows");
    for (i, row) in f.iter_mut().enumerate() {
        let row = row.as_array_mut().expect("an F row");
        for (j, e) in row.iter_mut().enumerate() {
            if i == am && j != am {
                *e = scale(e, "1000");
            } else if j == am && i != am {
                *e = scale(e, "0.001");
            }
        }
    }
    let value = v["states"][am]["value"].as_f64().expect("a_m has a value");
    v["states"][am]["value"] = json!(1000.0 * value);
    Model::from_json_str(&v.to_string(), "servo-mrad.json").expect("the scaled servo is valid")
}

#[test]
fn a_state_in_other_units_has_the_same_orders_and_verdicts() {
    let (plain, scaled) = (servo(), servo_in_mrad());
    let (ev_p, ev_s) = (
        plain.evaluate(&plain.default_point()).expect("point"),
        scaled.evaluate(&scaled.default_point()).expect("point"),
    );
    // The rewrite is the similarity D F D⁻¹: F̃[1][2] = F[1][2]/1000, F̃[2][3] = 1000·F[2][3].
    assert!((ev_s.f[(1, 2)] * 1000.0 - ev_p.f[(1, 2)]).abs() <= 1e-12 * ev_p.f[(1, 2)].abs());
    assert!((ev_s.f[(2, 3)] - 1000.0 * ev_p.f[(2, 3)]).abs() <= 1e-12 * 1000.0);
    for i in 0..3 {
        let tol = Tolerances::default();
        let p = synthesize(&plain, &ev_p, i, &tol).unwrap_or_else(|e| panic!("{e}"));
        let s = synthesize(&scaled, &ev_s, i, &tol).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!((s.order, s.entry_row), (p.order, p.entry_row), "d{}", i + 1);
        let status = |o: &Observer| o.nonlinear.iter().map(|t| t.status).collect::<Vec<_>>();
        assert_eq!(status(&s), status(&p), "d{}", i + 1);
        assert!(
            residual(&s, &ev_s) <= 1e-14,
            "d{}: {:e}",
            i + 1,
            residual(&s, &ev_s)
        );
    }
}
