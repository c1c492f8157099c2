//! `lda sensors` along a scenario against `lda simulate` on the first-hour user's case
//! (issue 29): a DC motor with a load, outputs [th, I], a 14-bit encoder on th and a 12-bit
//! current ADC with 0.01 A of noise, 5 kHz, the controller reading the sensors. The encoder
//! moves less than a step per sample, so its quantisation is a sawtooth, not white noise;
//! the prediction must agree with the run within 25 % for every fault, or say why not.

use serde_json::{json, Value};

use crate::cli::{describe, lda, load, s, Scratch};

/// The user's files: the library's dc-motor model and scenario with the user's sensors.
fn user_case(dir: &Scratch) -> (String, String) {
    let model = dir.json("motor.json", &load("models/dc-motor.json"));
    let mut sc = load("models/scenarios/dc-motor.json");
    sc["model"] = json!(model);
    sc["sensors"] = json!({
        "th": { "bits": 14, "range": [-std::f64::consts::PI, std::f64::consts::PI] },
        "I": { "noise": 0.01, "bits": 12, "range": [-20.0, 20.0] }
    });
    (model, dir.json("scenario.json", &sc))
}

fn json_of(args: &[&str]) -> Value {
    let run = lda(args);
    assert_eq!(run.status, Some(0), "{}", describe(&run));
    serde_json::from_str(&run.stdout).unwrap_or_else(|e| panic!("{e}: {}", describe(&run)))
}

#[test]
fn sensors_along_the_users_scenario_agree_with_its_simulation() {
    let dir = Scratch::new();
    let (model, scenario) = user_case(&dir);
    let out = dir.path("run");
    let run = lda(&["simulate", &scenario, "--out", &s(&out)]);
    assert_eq!(run.status, Some(0), "{}", describe(&run));
    let metrics = crate::cli::read_json(&out.join("metrics.json"));
    let r = json_of(&[
        "sensors",
        &model,
        "--candidates",
        "th,I",
        "--scenario",
        &scenario,
        "--format",
        "json",
    ]);
    // The scenario's rate, not the 20 kHz default.
    assert_eq!(r["sample_rate"], json!(5000.0));
    let set = r["sets"]
        .as_array()
        .and_then(|a| a.iter().find(|x| x["outputs"] == json!(["th", "I"])))
        .cloned()
        .unwrap_or(Value::Null);
    for f in ["d1", "d2"] {
        let simulated = metrics["variants"]["exact"][f]["rms_rel"]
            .as_f64()
            .unwrap_or(f64::NAN);
        if let Some(why) = set["not_predicted"][f].as_str() {
            assert!(!why.is_empty(), "{f}");
            continue;
        }
        assert_eq!(set["predicted_at"][f], json!("trajectory"), "{set}");
        let predicted = set["relative"][f].as_f64().unwrap_or(f64::NAN);
        println!("{f}: predicted {predicted:.4}, simulated {simulated:.4}");
        let ratio = predicted / simulated;
        assert!(
            (0.75..=1.25).contains(&ratio),
            "{f}: predicted {predicted}, simulated {simulated}"
        );
    }
}

/// The quantum an angle needs is also given as the encoder's bits over one turn,
/// log₂(2π/q), computed here from the printed quantum.
#[test]
fn sensors_give_an_angles_quantum_in_encoder_bits() {
    let dir = Scratch::new();
    let (model, _) = user_case(&dir);
    let run = lda(&[
        "sensors",
        &model,
        "--candidates",
        "th,I",
        "--sizes",
        "d1=0.1,d2=0.5",
    ]);
    assert_eq!(run.status, Some(0), "{}", describe(&run));
    let line = run
        .stdout
        .lines()
        .find(|l| l.contains("[th,I]: th:"))
        .unwrap_or_else(|| panic!("{}", run.stdout));
    let q: f64 = line
        .split("quantum ≤ ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("{line}"));
    let bits = (2.0 * std::f64::consts::PI / q).log2();
    assert!(
        line.contains(&format!("= {bits:.1} bits over one turn")),
        "{line}"
    );
    // The current is not an angle: no bits beside its quantum.
    let i_part = line.split("; I:").nth(1).unwrap_or("");
    assert!(!i_part.contains("bits"), "{line}");
}

/// `lda robustness --sensors SCENARIO` analyses at the scenario's sample rate; with the
/// speed at its default 0 the friction fault is not computed (no NaN or ∞ printed) and the
/// warning names the state to set.
#[test]
fn robustness_takes_a_scenarios_rate_and_refuses_a_zero_regressor() {
    let dir = Scratch::new();
    let (model, scenario) = user_case(&dir);
    let r = json_of(&[
        "robustness",
        &model,
        "--sensors",
        &scenario,
        "--format",
        "json",
    ]);
    assert_eq!(r["robustness"]["sample_rate"], json!(5000.0));
    let mut m = load("models/dc-motor.json");
    m["states"][1]["value"] = json!(0.0);
    let zero = dir.json("zero.json", &m);
    let run = lda(&["robustness", &zero, "--sensors", &scenario]);
    assert_eq!(run.status, Some(0), "{}", describe(&run));
    for bad in ["NaN", "inf"] {
        assert!(!run.stdout.contains(bad), "{bad}: {}", run.stdout);
    }
    assert!(
        run.stdout.contains("d1: not computed: regressor ψ"),
        "{}",
        run.stdout
    );
    assert!(
        run.stdout
            .contains("set `value` of state w (now 0, $.states[1].value)"),
        "{}",
        run.stdout
    );
    assert!(
        run.stderr.contains("warning: d1: excitation `w` = 0"),
        "{}",
        run.stderr
    );
}
