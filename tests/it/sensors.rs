//! `lda robustness` and `lda sensors` end to end: the published structure of the servo (O1
//! and O2 integrate the motor speed open loop) and the sensor-set advice, checked against
//! hand derivations and the model file's values.

use serde_json::Value;

use crate::cli;
use cli::{describe, has, input_error, lda, load};

fn json_of(args: &[&str]) -> Value {
    let run = lda(args);
    assert_eq!(run.status, Some(0), "{}", describe(&run));
    serde_json::from_str(&run.stdout).unwrap_or_else(|e| panic!("{e}: {}", describe(&run)))
}

fn param(model: &Value, name: &str) -> f64 {
    model["parameters"][name]["value"]
        .as_f64()
        .unwrap_or(f64::NAN)
}

/// d1, d2 drift under a motor-speed bias at c·i_g and c per second per rad/s (the motor
/// angle integrated from the speed is off by b·t, a spring torque of c·i_g·b·t at the
/// joint and c·b·t at the motor), in rows 3 and 2; d3 is offset by −k_w/I.
#[test]
fn robustness_names_the_drifting_observers_of_the_paper_sensors() {
    let r = json_of(&["robustness", "models/servo.json", "--format", "json"]);
    let m = load("models/servo.json");
    let (c, i_g, k_w) = (param(&m, "c"), param(&m, "i_g"), param(&m, "k_w"));
    let current = m["states"][4]["value"].as_f64().unwrap_or(f64::NAN);
    for (fault, rate, row) in [("d1", c * i_g, 3), ("d2", c, 2)] {
        let b = &r["robustness"][fault]["a_m_dot"]["bias"];
        assert_eq!(b["kind"], "drift", "{fault}: {b}");
        let got = b["rate"].as_f64().unwrap_or(f64::NAN).abs();
        assert!(
            (got - rate).abs() <= 1e-9 * rate,
            "{fault}: {got} vs {rate}"
        );
        assert_eq!(b["rows"], serde_json::json!([row]), "{fault}");
    }
    let b = &r["robustness"]["d3"]["a_m_dot"]["bias"];
    assert_eq!(b["kind"], "offset");
    let expected = -k_w / current;
    let got = b["gain"].as_f64().unwrap_or(f64::NAN);
    assert!(
        (got - expected).abs() <= 1e-9 * expected.abs(),
        "{got} vs {expected}"
    );
    for fault in ["d1", "d2", "d3"] {
        for y in ["a_g", "a_m_dot", "I"] {
            let n = &r["robustness"][fault][y]["noise_rms_per_unit"];
            assert!(n.as_f64().is_some_and(|x| x >= 0.0), "{fault}/{y}: {n}");
        }
    }
}

/// With the tachometer's 0.01 rad/s bias, the predicted d1 error over 30 s is that drift,
/// c·i_g·b·T/√3 as an RMS over [0, T].
#[test]
fn robustness_predicts_the_drift_of_a_biased_tachometer() {
    let r = json_of(&[
        "robustness",
        "models/servo.json",
        "--sensors",
        "models/sensors/servo-realistic.json",
        "--format",
        "json",
    ]);
    let m = load("models/servo.json");
    let rate = param(&m, "c") * param(&m, "i_g") * 0.01;
    let p = &r["prediction"]["d1"];
    let got = p["drift_rate"].as_f64().unwrap_or(f64::NAN).abs();
    assert!((got - rate).abs() <= 1e-9 * rate, "{got} vs {rate}");
    let rms = p["rms"].as_f64().unwrap_or(f64::NAN);
    assert!(rms >= rate * 30.0 / 3f64.sqrt() * (1.0 - 1e-9), "{rms}");
}

fn sets(spec: &str) -> Value {
    json_of(&[
        "sensors",
        "models/servo.json",
        "--candidates",
        "a_g,a_g_dot,a_m,a_m_dot,I",
        "--spec",
        spec,
        "--scenario",
        "models/scenarios/paper-constant.json",
        "--sample-rate",
        "4000",
        "--format",
        "json",
    ])
}

fn set<'a>(r: &'a Value, outputs: &[&str]) -> &'a Value {
    let want = serde_json::json!(outputs);
    r["sets"]
        .as_array()
        .and_then(|s| s.iter().find(|s| s["outputs"] == want))
        .unwrap_or_else(|| panic!("no set {outputs:?}"))
}

/// The paper's sensors cannot give d1 within 5 % under either documented spec (the
/// tachometer's bias drifts); with the precision spec [a_g, a_m, I] is a minimal set, and
/// under the realistic one the advice names what the joint encoder needs, finer than its 17
/// bits.
#[test]
fn sensors_advise_encoders_and_say_what_they_need() {
    for spec in ["realistic", "precision"] {
        let r = sets(&format!("models/sensors/servo-{spec}.json"));
        let paper = set(&r, &["a_g", "a_m_dot", "I"]);
        assert_eq!(paper["meets"], false, "{spec}");
        let d1 = paper["relative"]["d1"].as_f64().unwrap_or(0.0);
        assert!(d1 > 0.05, "{spec}: d1 {d1}");
        assert_eq!(paper["drift_rows"]["d1"], serde_json::json!([3]));
    }
    let precise = sets("models/sensors/servo-precision.json");
    let minimal = precise["minimal"].as_array().cloned().unwrap_or_default();
    assert!(
        minimal.contains(&serde_json::json!(["a_g", "a_m", "I"])),
        "{minimal:?}"
    );
    let realistic = sets("models/sensors/servo-realistic.json");
    let q = realistic["requirements"]["a_g,a_m,I"]["a_g"]["quantum_max"]
        .as_f64()
        .unwrap_or(f64::NAN);
    let bits17 = 2.0 * std::f64::consts::PI / 2f64.powi(17);
    assert!(
        q < bits17,
        "a_g needs {q}, the 17-bit encoder gives {bits17}"
    );
}

#[test]
fn sensors_refuse_bad_questions() {
    let run = lda(&[
        "sensors",
        "models/servo.json",
        "--candidates",
        "a_g,speed",
        "--sizes",
        "d1=1,d2=1,d3=1",
    ]);
    has(&input_error(&run), &["speed", "not a state", "a_m_dot"]);
    let run = lda(&["sensors", "models/servo.json", "--candidates", "a_g,I"]);
    has(&input_error(&run), &["no size for fault d1", "--sizes"]);
    let run = lda(&[
        "sensors",
        "models/servo.json",
        "--target",
        "five",
        "--sizes",
        "d1=1,d2=1,d3=1",
    ]);
    has(&input_error(&run), &["--target five"]);
    let run = lda(&[
        "sensors",
        "models/servo.json",
        "--candidates",
        "a_g,I,a_g",
        "--sizes",
        "d1=1,d2=1,d3=1",
    ]);
    has(&input_error(&run), &["`a_g` is given twice"]);
    let run = lda(&[
        "sensors",
        "models/servo.json",
        "--sizes",
        "d1=1,d2=1,d3=1,d9=1",
    ]);
    has(&input_error(&run), &["d9", "not a fault", "d1, d2, d3"]);
    let run = lda(&["robustness", "models/servo.json", "--sample-rate", "0"]);
    has(&input_error(&run), &["--sample-rate 0", "> 0"]);
}
