//! Poles or gains of a model file that no longer fit the observer found (the sensors changed):
//! `lda derive` warns per fault and goes on, the fault's design has no feedback and says why,
//! and what needs the feedback to run refuses, naming the fault. Poles or gains typed on the
//! command line are still checked as errors.
//!
//! The case: the servo of `models/servo.json` measuring `[a_g, a_m, I]` (a motor encoder in
//! place of the tachometer, no `C`) with the paper's feedback, d1 poles (−90, −90, −90),
//! d2 gains (T₀₂, T₃), d3 gain T₄.

use crate::cli;

use cli::{assert_status, describe, has, input_error, lda, load, Scratch};
use serde_json::{json, Value};
use std::collections::BTreeSet;

/// The servo with outputs `[a_g, a_m, I]`; without any feedback where `keep_feedback` is false.
fn encoder_servo(keep_feedback: bool) -> Value {
    let mut m = load("models/servo.json");
    m["outputs"] = json!(["a_g", "a_m", "I"]);
    if !keep_feedback {
        for f in m["faults"].as_array_mut().expect("faults") {
            let f = f.as_object_mut().expect("fault");
            f.remove("poles");
            f.remove("gains");
        }
    }
    m
}

/// The number of poles or gains the model file gives each fault.
fn given_counts(m: &Value) -> Vec<(String, usize)> {
    let faults = m["faults"].as_array().expect("faults");
    faults
        .iter()
        .map(|f| {
            let list = f.get("poles").or_else(|| f.get("gains"));
            let count = list.and_then(Value::as_array).map_or(0, Vec::len);
            (f["name"].as_str().expect("name").to_string(), count)
        })
        .collect()
}

/// Section 4: a fault entering chain row v takes v + 1 poles or gains (integral scheme,
/// polynomial T₀s^(v+1) + … + T_v s + 1, eq. 20); a first-order observer also the single
/// one of the proportional scheme (eq. 24).
fn fits(order: u64, v: u64, count: usize) -> bool {
    let count = count as u64;
    count == v + 1 || (order == 1 && count == 1)
}

/// The faults whose `lda derive` stderr has a warning line, each counted once per line.
fn warned(stderr: &str) -> Vec<String> {
    let mut out = Vec::new();
    for line in stderr.lines() {
        assert!(line.starts_with("lda: warning: "), "not a warning: {line}");
        let fault = line
            .split("fault `")
            .nth(1)
            .and_then(|rest| rest.split('`').next())
            .unwrap_or_else(|| panic!("no fault named: {line}"));
        out.push(fault.to_string());
    }
    out
}

#[test]
fn derive_warns_exactly_for_the_faults_whose_feedback_no_longer_fits() {
    let scratch = Scratch::new();
    // The orders and rows of this sensor set, from `lda derive` with the feedback removed
    // (no feedback, nothing to misfit).
    let bare = scratch.json("bare.json", &encoder_servo(false));
    let run = lda(&["derive", bare.as_str(), "--format", "json"]);
    assert_status(&run, 0);
    let v: Value = serde_json::from_str(&run.stdout).expect("json");
    let structure: Vec<(String, u64, u64)> = v["observers"]
        .as_array()
        .expect("observers")
        .iter()
        .map(|o| {
            let order = o["order"].as_u64().expect("order");
            let row = o["entry_row"].as_u64().expect("entry_row (1-based)");
            (o["fault"].as_str().expect("fault").to_string(), order, row)
        })
        .collect();
    // Hand derivation: with the motor angle measured every fault
    // enters the last row, orders 2, 2, 1; d1 has 3 poles for v = 2 (fits), d2 the 2 gains
    // written for O2 of the paper (v = 1 there) where v = 2 now needs 3, d3 the single T₄ of
    // a first-order observer (fits).
    assert_eq!(
        structure,
        [
            ("d1".into(), 2, 2),
            ("d2".into(), 2, 2),
            ("d3".into(), 1, 1)
        ],
        "{}",
        describe(&run)
    );
    let with = encoder_servo(true);
    let counts = given_counts(&with);
    let misfits: BTreeSet<String> = structure
        .iter()
        .zip(&counts)
        .filter(|((_, k, v), (_, c))| !fits(*k, *v, *c))
        .map(|((f, _, _), _)| f.clone())
        .collect();
    assert_eq!(misfits, BTreeSet::from(["d2".to_string()]));

    let path = scratch.json("servo-encoder-paper-feedback.json", &with);
    for format in ["text", "json"] {
        let run = lda(&["derive", path.as_str(), "--format", format]);
        assert_status(&run, 0);
        let faults = warned(&run.stderr);
        assert_eq!(
            faults,
            ["d2"],
            "one warning, for d2 only:\n{}",
            describe(&run)
        );
        has(
            &run.stderr,
            &[
                path.as_str(),
                "$.faults[1].gains",
                "2 gains given",
                "chain row 1",
                "order 2 with the fault in row 2",
                "needs 3 gains",
                "not identified",
            ],
        );
    }
    // JSON: the flag sits with d2's design, which has no feedback; d1 and d3 keep theirs.
    let run = lda(&["derive", path.as_str(), "--format", "json"]);
    let v: Value = serde_json::from_str(&run.stdout).expect("json");
    for o in v["design"]["observers"]
        .as_array()
        .expect("design observers")
    {
        let fault = o["fault"].as_str().expect("fault");
        let flags: Vec<&str> = o["flags"]
            .as_array()
            .expect("flags")
            .iter()
            .filter_map(Value::as_str)
            .collect();
        let misfit: Vec<&&str> = flags.iter().filter(|f| f.contains("needs")).collect();
        if fault == "d2" {
            assert!(o["feedback"].is_null(), "{o}");
            assert_eq!(misfit.len(), 1, "{flags:?}");
            has(
                misfit[0],
                &["$.faults[1].gains", "fault `d2`", "needs 3 gains"],
            );
        } else {
            assert!(o["feedback"].is_object(), "{fault}: {o}");
            assert!(misfit.is_empty(), "{fault}: {flags:?}");
        }
    }
}

#[test]
fn the_paper_servo_gets_no_warning() {
    let run = lda(&["derive", "models/servo.json"]);
    assert_status(&run, 0);
    assert!(run.stderr.is_empty(), "{}", describe(&run));
}

#[test]
fn what_needs_the_feedback_refuses_naming_the_fault() {
    let scratch = Scratch::new();
    let model = scratch.json("servo-am.json", &encoder_servo(true));
    // Generated code (`lda_macros::observers!` shares this path).
    let line = input_error(&lda(&["derive", model.as_str(), "--emit", "rust"]));
    has(
        &line,
        &["fault `d2`", "no feedback", "$.faults[1].gains", "needs 3"],
    );
    // A run.
    let mut s = load("models/scenarios/paper-constant.json");
    s["model"] = json!("servo-am.json");
    s["duration"] = json!(0.01);
    let scenario = scratch.json("run.json", &s);
    let out = scratch.path("out");
    let out = out.display().to_string();
    let run = lda(&["simulate", scenario.as_str(), "--out", out.as_str()]);
    let line = input_error(&run);
    has(
        &line,
        &["d2", "no feedback", "$.faults[1].gains", "needs 3"],
    );
}

#[test]
fn an_option_that_does_not_fit_is_still_an_error() {
    let scratch = Scratch::new();
    let model = scratch.json("servo-am.json", &encoder_servo(true));
    // Typed for this observer: two poles where v = 2 needs three.
    let line = input_error(&lda(&["gains", model.as_str(), "--poles", "d2=-90,-90"]));
    has(&line, &["fault d2", "needs 3 poles", "got 2"]);
    // Three fit, replace the file's gains, and leave nothing to warn about.
    let run = lda(&[
        "gains",
        model.as_str(),
        "--poles",
        "d2=-90,-90,-90",
        "--format",
        "json",
    ]);
    assert_status(&run, 0);
    assert!(run.stderr.is_empty(), "{}", describe(&run));
    let v: Value = serde_json::from_str(&run.stdout).expect("json");
    let fed: Vec<&str> = v["observers"]
        .as_array()
        .expect("observers")
        .iter()
        .filter_map(|o| o["fault"].as_str())
        .collect();
    assert_eq!(fed, ["d1", "d2", "d3"]);
}

#[test]
fn gains_lists_the_misfit_as_missing_with_its_reason() {
    let scratch = Scratch::new();
    let model = scratch.json("servo-am.json", &encoder_servo(true));
    let run = lda(&["gains", model.as_str(), "--format", "json"]);
    assert_status(&run, 0);
    assert_eq!(warned(&run.stderr), ["d2"]);
    let v: Value = serde_json::from_str(&run.stdout).expect("json");
    let missing = v["missing"].as_array().expect("missing");
    assert_eq!(missing.len(), 1, "{v}");
    assert_eq!(missing[0]["fault"], json!("d2"));
    has(
        missing[0]["reason"].as_str().unwrap_or(""),
        &["$.faults[1].gains", "needs 3 gains"],
    );
}
