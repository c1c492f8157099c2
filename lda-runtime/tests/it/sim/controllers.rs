//! Controllers for any model: `open_loop` and `expressions` on the cart model, their u
//! against the control law recomputed here from the recorded measurements, and the errors a
//! controller that does not fit the model gets (JSON path, column, the name suggested).

use crate::common::{cart, column, run, scenario, Files};
use lda_runtime::run::scenario::Scenario;
use serde_json::{json, Value};

fn pi() -> Value {
    json!({
        "kind": "expressions",
        "constants": { "kp": 800.0, "ki": 2000.0, "kd": 60.0 },
        "references": { "w": "2", "q_r": "0.5*sin(w*t)" },
        "states": {
            "x_prev": { "initial": 0.0, "update": "x" },
            "z": { "initial": 0.0, "update": "z + dt*e" }
        },
        "values": { "speed": "(x - x_prev)/dt", "e": "q_r - x" },
        "u": { "u": "kp*e + ki*z - kd*speed + spring" }
    })
}

/// The cart with a named expression the controller may use (k·x, from a measured state).
fn cart_with_spring() -> Value {
    let mut m = cart();
    m["expressions"] = json!({ "spring": { "expr": "k*x" } });
    m
}

#[test]
fn an_expressions_controller_computes_its_law_from_the_measured_samples() {
    let mut s = scenario("model.json", pi());
    s["duration"] = json!(6.0);
    s["sensors"] = json!({ "x": { "quantum": 1e-4 } });
    let files = Files::new(&cart_with_spring(), &s);
    let k = run(&files.scenario(), &files.model()).unwrap_or_else(|e| panic!("{e}"));
    // The law, written again: states updated after u, from the values of the same sample.
    let (dt, mut z, mut x_prev) = (1e-3, 0.0, 0.0);
    let y = column(&k.y, 0);
    for (i, (&t, &x)) in k.t.iter().zip(&y).enumerate() {
        let e = 0.5 * (2.0 * t).sin() - x;
        let u = 800.0 * e + 2000.0 * z - 60.0 * (x - x_prev) / dt + 4.0 * x;
        assert!(
            (k.u[i][0] - u).abs() <= 1e-12 * (1.0 + u.abs()),
            "t = {t}: {} vs {u}",
            k.u[i][0]
        );
        z += dt * e;
        x_prev = x;
    }
    // And it is the loop designed. With v̇ = −k x − c v + u/m (k = 4, c = 0.5, m = 2; the
    // friction f = 0.1 is small) and u = kp e + ki z − kd v + k x, the error to q_r = 0.5 sin ωt
    // is E/R = (s³ + (c + kd/m) s² + (k − k/m) s) / (s³ + (c + kd/m) s² + (k − k/m + kp/m) s +
    // ki/m): at s = 2j, 0.5·|−122 − 4j| / |878 + 796j| = 0.0515 m. The sampled loop (1 ms, a
    // backward-difference speed) may differ by a few percent.
    let s2 = |re: f64, im: f64| (re * re + im * im).sqrt();
    let expected = 0.5 * s2(-122.0, -4.0) / s2(878.0, 796.0);
    let worst =
        k.t.iter()
            .zip(column(&k.x, 0))
            .filter(|(t, _)| **t > 3.0)
            .map(|(t, x)| (0.5 * (2.0 * t).sin() - x).abs())
            .fold(0.0, f64::max);
    assert!(
        (worst / expected - 1.0).abs() < 0.05,
        "tracking error {worst}, expected {expected}"
    );
}

#[test]
fn an_open_loop_controller_is_a_function_of_t() {
    let c =
        json!({ "kind": "open_loop", "constants": { "U": 2.0 }, "u": { "u": "U*cos(3*t) + k" } });
    let files = Files::new(&cart(), &scenario("model.json", c));
    let k = run(&files.scenario(), &files.model()).unwrap_or_else(|e| panic!("{e}"));
    // The expression language's cos may differ from std's in the last bit.
    for (t, u) in k.t.iter().zip(column(&k.u, 0)) {
        let expected = 2.0 * (3.0 * t).cos() + 4.0;
        assert!(
            (u - expected).abs() <= 1e-15 * 6.0,
            "t = {t}: {u} vs {expected}"
        );
    }
}

/// The error of reading or running `controller` on the cart model.
fn error_of(controller: Value) -> String {
    let files = Files::new(&cart(), &scenario("model.json", controller));
    let s = match Scenario::from_file(&files.path("scenario.json")) {
        Ok(s) => s,
        Err(e) => return e.to_string(),
    };
    match run(&s, &files.model()) {
        Ok(_) => panic!("accepted"),
        Err(e) => e.to_string(),
    }
}

#[track_caller]
fn assert_has(text: &str, parts: &[&str]) {
    for p in parts {
        assert!(text.contains(p), "`{p}` not in: {text}");
    }
}

#[test]
fn a_controller_that_does_not_fit_the_model_is_refused_where_it_is_wrong() {
    let open = |u: &str| json!({ "kind": "open_loop", "u": { "u": u } });
    assert_has(
        &error_of(open("2*x")),
        &["$.controller.u.u: column 3", "`x` is an output", "only t"],
    );
    assert_has(
        &error_of(open("2*zz")),
        &["$.controller.u.u: column 3", "`zz` is not defined"],
    );
    let c = json!({ "kind": "expressions", "u": { "uu": "x" } });
    assert_has(
        &error_of(c),
        &["$.controller.u.uu", "not an input", "did you mean `u`"],
    );
    let c = json!({ "kind": "expressions", "values": { "e": "x" }, "u": { "e2": "x" } });
    assert_has(&error_of(c), &["$.controller.u.e2", "not an input"]);
    let c = json!({ "kind": "expressions", "constants": { "k": 1.0 }, "u": { "u": "x" } });
    assert_has(
        &error_of(c),
        &["$.controller.constants.k", "`k` is already a parameter"],
    );
    let c = json!({ "kind": "expressions", "references": { "r": "v" }, "u": { "u": "r" } });
    assert_has(
        &error_of(c),
        &["$.controller.references.r: column 1", "`v` is an output"],
    );
    let c = json!({ "kind": "expressions", "values": { "a": "b", "b": "x" }, "u": { "u": "a" } });
    assert_has(
        &error_of(c),
        &["$.controller.values.a: column 1", "`b` is not defined"],
    );
    let c = json!({ "kind": "expressions", "u": { "u": "x +" } });
    assert_has(&error_of(c), &["$.controller.u.u", "column"]);
    let c = json!({ "kind": "expressions", "kp": 3.0, "u": { "u": "x" } });
    assert_has(
        &error_of(c),
        &["$.controller.kp", "kind servo, not of kind expressions"],
    );
    let c = json!({ "kind": "open_loop", "states": { "s": { "update": "s" } }, "u": { "u": "0" } });
    assert_has(&error_of(c), &["$.controller.states", "kind expressions"]);
    let c = json!({ "kind": "expressions" });
    assert_has(
        &error_of(c),
        &["$.controller.u", "the model's input `u` has no expression"],
    );
    let c = json!({ "kind": "pid", "u": { "u": "0" } });
    assert_has(&error_of(c), &["$.controller.kind", "open_loop"]);
}

#[test]
fn the_servo_controller_on_another_model_points_to_the_expressions_kind() {
    let servo = json!({
        "reference": "sin(t)", "reference_dot": "cos(t)", "reference_ddot": "-sin(t)",
        "kp": 1.0, "kd": 1.0, "kc": 0.5
    });
    assert_has(
        &error_of(servo),
        &[
            "the servo controller needs `a_g`",
            "\"kind\": \"expressions\"",
        ],
    );
    let half = json!({ "kind": "servo", "reference": "sin(t)" });
    assert_has(
        &error_of(half),
        &["$.controller", "missing field `reference_dot`"],
    );
}
