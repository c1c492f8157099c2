//! Hostile sensor specs and questions to `lda robustness`, `lda sensors` and `lda simulate`
//! (issue 28): inconsistent or unphysical sensor fields refused at reading with their JSON
//! path, numbers quoted in exponent form, `--sizes` strict, the number of sets bounded and
//! said before the study starts, every sensor field counted or named as not counted.

use serde_json::{json, Value};

use crate::cli;
use cli::{describe, has, input_error, lda, load, Run, Scratch};

const MODEL: &str = "models/servo.json";
const SIZES: &str = "d1=0.02,d2=0.02,d3=0.2";

fn spec(sensors: Value) -> Value {
    json!({ "sensors": sensors })
}

/// `lda robustness` and `lda sensors` with the spec, and `lda simulate` of paper-constant
/// with the spec's sensors: all three must refuse it the same way.
fn every_reader(sensors: Value) -> Vec<String> {
    let dir = Scratch::new();
    let file = dir.json("spec.json", &spec(sensors.clone()));
    let mut scenario = load("models/scenarios/paper-constant.json");
    scenario["model"] = json!(format!("{}/{MODEL}", env!("CARGO_MANIFEST_DIR")));
    scenario["sensors"] = sensors;
    let scenario = dir.json("scenario.json", &scenario);
    let out = dir.path("out").display().to_string();
    let runs: [Run; 3] = [
        lda(&["robustness", MODEL, "--sensors", &file]),
        lda(&[
            "sensors",
            MODEL,
            "--candidates",
            "a_g,I",
            "--spec",
            &file,
            "--sizes",
            SIZES,
        ]),
        lda(&["simulate", &scenario, "--out", &out]),
    ];
    runs.iter().map(input_error).collect()
}

/// A saturation that does not overlap a converter's range left the clamp with lo > hi
/// (a panic): now every reader refuses it at its JSON path, naming both spans.
#[test]
fn a_saturation_outside_the_converter_range_is_refused_at_its_path() {
    let bad = json!({ "a_g": { "bits": 12, "range": [-1.0, 1.0], "saturation": [2.0, 3.0] } });
    for line in every_reader(bad) {
        has(
            &line,
            &["$.sensors.a_g.saturation", "[2, 3]", "[-1, 1]", "overlap"],
        );
    }
}

/// Values past any physical sensor's (whose squares overflow, "RMS NaN") and subnormal
/// ones are refused, the number in exponent form rather than 300 digits.
#[test]
fn unphysical_magnitudes_are_refused_in_exponent_form() {
    for (field, value, shown) in [
        ("noise", 1e308, "1e308"),
        ("bias", -1e300, "-1e300"),
        ("drift", 1e-320, "1e-320"),
        ("quantum", 1e13, "1e13"),
    ] {
        for line in every_reader(json!({ "I": { field: value } })) {
            has(&line, &[&format!("$.sensors.I.{field}"), shown]);
            assert!(!line.contains("0000000000"), "{line}");
        }
    }
}

/// `--sizes` gives each fault once, finite and > 0; an unknown fault is named.
#[test]
fn sizes_are_strict() {
    let ask = |sizes: &str| lda(&["sensors", MODEL, "--candidates", "a_g,I", "--sizes", sizes]);
    has(
        &input_error(&ask("d1=0.02,d1=0.5,d2=0.02,d3=0.2")),
        &["d1 is given twice"],
    );
    has(
        &input_error(&ask("d1=-0.02,d2=0.02,d3=0.2")),
        &["d1", "> 0", "-0.02"],
    );
    has(&input_error(&ask("d1=0,d2=0.02,d3=0.2")), &["d1", "> 0"]);
    has(
        &input_error(&ask("d1=inf,d2=0.02,d3=0.2")),
        &["d1", "finite"],
    );
    has(
        &input_error(&ask("d1=0.02,d2=0.02,d3=0.2,d7=1")),
        &["d7", "not a fault"],
    );
}

/// n candidates give 2ⁿ − 1 sets: past `--max-sets` the study is refused before it starts,
/// the message naming `--candidates` and `--max-sets` and how many candidates fit; within
/// it the count is said on stderr before the first set.
#[test]
fn the_number_of_sets_is_bounded_and_said_up_front() {
    // The servo has 5 states: 31 sets; at most 15 sets fit 4 candidates (2⁴ − 1).
    let run = lda(&["sensors", MODEL, "--sizes", SIZES, "--max-sets", "15"]);
    has(
        &input_error(&run),
        &[
            "5 candidates give 31 sets",
            "limit of 15",
            "--candidates",
            "--max-sets",
            "4 give at most 15",
        ],
    );
    let run = lda(&[
        "sensors",
        MODEL,
        "--candidates",
        "a_g,I",
        "--sizes",
        SIZES,
        "--format",
        "json",
    ]);
    assert_eq!(run.status, Some(0), "{}", describe(&run));
    let first = run.stderr.lines().next().unwrap_or_default();
    has(first, &["3 sets of 2 candidates"]);
    let sets: Value = serde_json::from_str(&run.stdout).unwrap_or(Value::Null);
    assert_eq!(sets["sets"].as_array().map(Vec::len), Some(3));
}

/// The case: a delay of n samples on an output predicted nothing though the table
/// gives its effect per sample. The prediction's offset and drift are now n times the
/// table's `delay_per_sample`, summed over the outputs (independent), and a saturation the
/// linear analysis cannot follow is named, not dropped.
#[test]
fn a_delay_is_predicted_from_the_table_and_a_saturation_is_named() {
    let dir = Scratch::new();
    let (da, di) = (7.0, 3.0);
    let file = dir.json(
        "spec.json",
        &spec(json!({
            "a_g": { "delay": 7 },
            "I": { "delay": 3, "saturation": 30.0 },
        })),
    );
    let run = lda(&["robustness", MODEL, "--sensors", &file, "--format", "json"]);
    assert_eq!(run.status, Some(0), "{}", describe(&run));
    let r: Value = serde_json::from_str(&run.stdout).unwrap_or(Value::Null);
    let mut any = false;
    for fault in ["d1", "d2", "d3"] {
        let (mut offset, mut drift) = (0.0, 0.0);
        for (y, n) in [("a_g", da), ("I", di)] {
            let d = &r["robustness"][fault][y]["delay_per_sample"];
            match d["kind"].as_str() {
                Some("offset") => offset += n * d["gain"].as_f64().unwrap_or(f64::NAN),
                Some("drift") => drift += n * d["rate"].as_f64().unwrap_or(f64::NAN),
                other => panic!("{fault}/{y}: {other:?}"),
            }
        }
        let p = &r["prediction"][fault];
        let got = (p["offset"].as_f64(), p["drift_rate"].as_f64());
        let close = |a: Option<f64>, b: f64| {
            a.is_some_and(|a| (a - b).abs() <= 1e-12 * b.abs().max(1e-300))
        };
        assert!(
            close(got.0, offset) && close(got.1, drift),
            "{fault}: {got:?} vs ({offset}, {drift})"
        );
        any |= offset != 0.0 || drift != 0.0;
        assert_eq!(p["unpredicted"], json!(["I.saturation"]), "{fault}");
    }
    assert!(any, "a delay moves some estimate at the operating point");
    let text = lda(&["robustness", MODEL, "--sensors", &file]);
    assert!(
        text.stdout.contains("not predicted") && text.stdout.contains("I.saturation"),
        "{}",
        describe(&text)
    );
}

/// Found by the command fuzzer: the fields the prediction does not follow were listed once
/// per fault (`a_g.range, I.range, a_g.range, …`), and an output the model lacks (ignored,
/// models/sensors/README.md) was named among the spec's sensors.
#[test]
fn the_fields_not_predicted_are_named_once_and_an_ignored_output_not_at_all() {
    let dir = Scratch::new();
    let file = dir.json(
        "spec.json",
        &spec(json!({
            "a_g": { "bits": 17, "range": [-3.2, 3.2] },
            "I": { "bits": 12, "range": [-20.0, 20.0] },
            "no_such_output": { "noise": 0.1 },
        })),
    );
    let run = lda(&["robustness", MODEL, "--sensors", &file]);
    assert_eq!(run.status, Some(0), "{}", describe(&run));
    for field in ["a_g.range", "I.range"] {
        assert_eq!(run.stdout.matches(field).count(), 1, "{}", describe(&run));
    }
    has(&run.stdout, &["predicted with the sensor spec (a_g, I):"]);
    assert!(!run.stdout.contains("no_such_output"), "{}", describe(&run));
}
