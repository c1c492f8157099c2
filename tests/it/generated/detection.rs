//! Detection with the observers `lda-macros` generates: the same alarms as the generic
//! runtime's (the same `trace.csv` byte for byte, alarm columns included), a false-alarm rate
//! turned into thresholds, and the scenario's detection errors through the command line. (The
//! generated bank's own alarms, decided without allocating, are in `tests/allocations.rs`.)

use crate::cli;

use cli::{describe, input_error, lda, load, s, Scratch};
use serde_json::{json, Value};

/// paper-constant cut to 3 s at 10 kHz, d1 on [1, 2.5), d2 on [1.5, 2.5), d3 on [2, 3), the
/// model by its absolute path, and `detection`.
fn short_servo(detection: Value) -> Value {
    let mut v = load("models/scenarios/paper-constant.json");
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    v["model"] = json!(s(&root.join("models/servo.json")));
    v["duration"] = json!(3.0);
    v["sample_rate"] = json!(10000.0);
    for (f, (a, b)) in [(1.0, 2.5), (1.5, 2.5), (2.0, 3.0)].iter().enumerate() {
        v["faults"][f]["start"] = json!(a);
        v["faults"][f]["end"] = json!(b);
    }
    v["detection"] = detection;
    v
}

/// About half of each fault's d̂ (size × regressor): d1 0.02/H ≈ 3.1e-3 rad/s², d2 0.02/J =
/// 20 rad/s², d3 0.2·I/L ≈ 9e3 A/s at the currents of this run.
fn thresholds() -> Value {
    json!({ "thresholds": { "d1": 1.5e-3, "d2": 10.0, "d3": 4e3 }, "arm_s": 0.5 })
}

/// `lda simulate` of `scenario` with `observers`: (trace.csv, metrics.json, stdout).
fn simulate(dir: &Scratch, scenario: &str, observers: &str) -> (String, Value, String) {
    let out = dir.path(observers);
    let run = lda(&[
        "simulate",
        scenario,
        "--out",
        &s(&out),
        "--observers",
        observers,
    ]);
    assert_eq!(run.status, Some(0), "{}", describe(&run));
    let text =
        |f: &str| std::fs::read_to_string(out.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
    let metrics = serde_json::from_str(&text("metrics.json")).unwrap_or_else(|e| panic!("{e}"));
    (text("trace.csv"), metrics, run.stdout)
}

/// The values of the column `name` of a CSV text.
fn column(csv: &str, name: &str) -> Vec<f64> {
    let mut lines = csv.lines();
    let head = lines.next().unwrap_or_default();
    let j = head
        .split(',')
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name} in {head}"));
    lines
        .map(|l| {
            let v = l.split(',').nth(j).unwrap_or_default();
            v.parse().unwrap_or(f64::NAN)
        })
        .collect()
}

#[test]
fn runtime_and_generated_observers_raise_the_same_alarms() {
    let dir = Scratch::new();
    let file = dir.json("s.json", &short_servo(thresholds()));
    let (a, ma, out) = simulate(&dir, &file, "runtime");
    let (b, mb, _) = simulate(&dir, &file, "generated");
    assert!(a == b, "the trace files differ");
    assert_eq!(ma["variants"], mb["variants"]);
    let t = column(&a, "t");
    for (f, (start, end)) in [("d1", (1.0, 2.5)), ("d2", (1.5, 2.5)), ("d3", (2.0, 3.0))] {
        for v in ["exact", "frozen"] {
            let alarm = column(&a, &format!("alarm_{v}_{f}"));
            assert!(alarm.iter().all(|&x| x == 0.0 || x == 1.0), "{v} {f}");
            // Never before arming.
            assert!(t.iter().zip(&alarm).all(|(&t, &x)| t >= 0.5 || x == 0.0));
        }
        // The exact observers: quiet before their fault, alarmed in it.
        let alarm = column(&a, &format!("alarm_exact_{f}"));
        let during = |from: f64, to: f64| {
            t.iter()
                .zip(&alarm)
                .filter(move |(&t, _)| t >= from && t < to)
                .map(|(_, &x)| x)
        };
        assert!(during(0.0, start).all(|x| x == 0.0), "{f} before its onset");
        assert!(
            during(start + 0.1, end).all(|x| x == 1.0),
            "{f} in its window"
        );
        let d = &ma["variants"]["exact"][f]["detection"];
        assert_eq!(d["missed"], json!(0), "{f}: {d}");
        assert_eq!(d["windows"], json!(1), "{f}: {d}");
        let delay = d["detection_delay_s"].as_f64().unwrap_or(f64::NAN);
        let settle = ma["variants"]["exact"][f]["settle_s"]
            .as_f64()
            .unwrap_or(f64::NAN);
        // Half the fault is seen before the estimate settles into 2 %.
        assert!(
            delay > 0.0 && delay < settle,
            "{f}: delay {delay}, settle {settle}"
        );
    }
    // The frozen O1 drifts far past its threshold (issue 14's table): its false alarms show.
    let frozen = &ma["variants"]["frozen"]["d1"]["detection"];
    let fraction = frozen["false_alarm_fraction"].as_f64().unwrap_or(0.0);
    assert!(fraction > 0.5, "{frozen}");
    assert!(out.contains("alarm |d̂| > 1.500e-3 from 0.5 s"), "{out}");
}

/// A rate alone: `lda simulate` turns it into the missing thresholds by the analysis
/// (the given ones kept), for both observer kinds alike.
#[test]
fn a_false_alarm_rate_alone_is_turned_into_thresholds() {
    let dir = Scratch::new();
    let detection = json!({ "thresholds": { "d2": 1.0, "d3": 1.0 }, "false_alarm": 1e-4 });
    let file = dir.json("rate.json", &short_servo(detection));
    let mut lines = Vec::new();
    for observers in ["runtime", "generated"] {
        let out = dir.path(observers);
        let run = lda(&[
            "simulate",
            &file,
            "--out",
            &s(&out),
            "--observers",
            observers,
        ]);
        assert_eq!(run.status, Some(0), "{}", run.stderr);
        let line = run
            .stdout
            .lines()
            .find(|l| l.starts_with("detection d1: threshold"))
            .map(str::to_string)
            .unwrap_or_else(|| panic!("no threshold of d1: {}", run.stdout));
        assert!(line.contains("(analysis)"), "{line}");
        assert!(
            !run.stdout.contains("detection d2"),
            "the given d2 threshold is kept"
        );
        lines.push(line);
    }
    assert_eq!(lines[0], lines[1]);
}

#[test]
fn detection_errors_through_the_command_line() {
    let dir = Scratch::new();
    for (detection, says) in [
        (
            json!({ "thresholds": { "d1": 1e-3, "d2": 1.0, "d3": 1.0, "d4": 1.0 } }),
            vec![
                "$.detection.thresholds.d4",
                "not a fault of the model",
                "did you mean",
            ],
        ),
        (
            json!({ "false_alarm": 2.0 }),
            vec!["$.detection.false_alarm", "0 < α < 1"],
        ),
    ] {
        let file = dir.json("bad.json", &short_servo(detection));
        for observers in ["runtime", "generated"] {
            let out = dir.path("out");
            let run = lda(&[
                "simulate",
                &file,
                "--out",
                &s(&out),
                "--observers",
                observers,
            ]);
            let line = input_error(&run);
            for part in &says {
                assert!(line.contains(part), "missing `{part}`: {line}");
            }
            assert!(line.contains("bad.json"), "{line}");
        }
    }
}
