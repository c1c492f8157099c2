//! Detection: the alarm of every observer on its d̂, from the scenario's `detection`
//! section through the run to the trace, the trace file and the metrics; and the scenario
//! files and runs it refuses.
//!
//! The model is the cart of `common` (a force fault d with regressor 1/m, m = 2 kg, a
//! first-order observer with its pole at −20 s⁻¹): a fault of 0.5 N gives d̂ → 0.25 m/s²
//! through 1/(1 + s/20), so every number below follows by hand.

use crate::common::{cart, scenario, Files};
use lda_kernel::{Alarm, AlarmError, ObserverBank};
use lda_runtime::observe::observer::{RuntimeBank, Variant};
use lda_runtime::out::output::CsvRecorder;
use lda_runtime::run::scenario::Scenario;
use lda_runtime::run::simulate::{
    run_recorded, run_with, runtime_banks, ErrorClass, Outcome, RunError, RunOptions,
};
use lda_synth::{Analysis, Design, Model};
use serde_json::{json, Value};

/// 3 s at 1 kHz, u = 2 sin 3t, the fault of 0.5 N on [1, 1.5) and [2, 2.5), and `detection`.
fn cart_scenario(detection: Option<Value>) -> Value {
    let u = json!({ "kind": "open_loop", "u": { "u": "2*sin(3*t)" } });
    let mut s = scenario("model.json", u);
    s["duration"] = json!(3.0);
    s["faults"] = json!([
        { "fault": "d", "start": 1.0, "end": 1.5, "size": "0.5" },
        { "fault": "d", "start": 2.0, "end": 2.5, "size": "0.5" }
    ]);
    if let Some(d) = detection {
        s["detection"] = d;
    }
    s
}

fn design(model: &Model) -> Design {
    Analysis::of(model)
        .and_then(|a| Design::new(&a))
        .unwrap_or_else(|e| panic!("{e}"))
}

fn try_run(s: &Scenario, model: &Model) -> Result<Outcome, RunError> {
    let mut banks = runtime_banks(s, &design(model)).unwrap_or_else(|e| panic!("{e}"));
    run_with(s, model, &mut banks, &mut |_| {})
}

fn run(detection: Option<Value>) -> Outcome {
    let f = Files::new(&cart(), &cart_scenario(detection));
    try_run(&f.scenario(), &f.model()).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn alarms_follow_the_estimate_and_the_metrics_match_a_hand_calculation() {
    let (h, arm) = (0.1, 0.5);
    let o = run(Some(json!({ "thresholds": { "d": h }, "arm_s": arm })));
    let tr = &o.trace;
    assert!(tr.alarms);
    let ob = &tr.observers[0];
    assert_eq!(ob.alarm.len(), tr.t.len());
    // Each row holds the estimate of three samples before: armed at t ≥ 0.5 + 3 ms; the
    // alarm is |d̂| > h there and nowhere before 0.5 s.
    for (k, &t) in tr.t.iter().enumerate() {
        if t < arm {
            assert!(!ob.alarm[k], "alarm at t = {t} before arming");
        } else if t > arm + 0.0035 {
            assert_eq!(ob.alarm[k], ob.additive[k].abs() > h, "t = {t}");
        }
    }
    let m = o.metrics.variants["exact"]["d"]
        .detection
        .clone()
        .unwrap_or_else(|| panic!("no detection metrics"));
    assert_eq!((m.threshold, m.arm_s), (h, arm));
    // Fault-free: the 2501 samples of [0.5, 3] but the 2 × 500 inside the windows.
    assert_eq!(m.fault_free_samples, 1501);
    // d̂ = 0.25(1 − e^{−20τ}) passes 0.1 at τ = ln(5/3)/20 = 25.5 ms: the 26th sample after
    // the onset, seen 3 samples later, 29 ms after the onset, in both windows.
    assert_eq!((m.windows, m.missed), (2, 0));
    let delay = m.detection_delay_s.unwrap_or(f64::NAN);
    assert!((delay - 0.029).abs() <= 0.0015, "delay {delay}");
    // After each end d̂ = 0.25 e^{−20τ} stays above 0.1 for ln 2.5/20 = 45.8 ms: 46
    // samples, 3 more of latency: two false-alarm episodes of 49 samples.
    assert_eq!(m.false_alarm_onsets, 2);
    assert!(
        (2 * 47..=2 * 51).contains(&m.false_alarm_samples),
        "{} false-alarm samples",
        m.false_alarm_samples
    );
    assert_eq!(
        m.false_alarm_fraction,
        m.false_alarm_samples as f64 / 1501.0
    );
}

#[test]
fn arming_keeps_the_start_transient_from_alarming() {
    // The observer starts on unknown states: d̂ swings to about −0.026 m/s² in the first
    // 50 ms. A threshold of 0.02 sees it when armed at 0, not when armed at 0.5 s.
    let first_alarm = |arm: f64| {
        let o = run(Some(json!({ "thresholds": { "d": 0.02 }, "arm_s": arm })));
        let (tr, ob) = (&o.trace, &o.trace.observers[0]);
        let k = ob.alarm.iter().position(|&a| a);
        k.map(|k| tr.t[k]).unwrap_or(f64::NAN)
    };
    let at_start = first_alarm(0.0);
    assert!(at_start < 0.1, "first alarm at {at_start} s");
    let armed = first_alarm(0.5);
    assert!(armed >= 0.5, "first alarm at {armed} s");
}

#[test]
fn without_detection_the_trace_and_the_metrics_are_as_before() {
    let o = run(None);
    assert!(!o.trace.alarms);
    assert!(o.trace.observers.iter().all(|ob| ob.alarm.is_empty()));
    let m = &o.metrics.variants["exact"]["d"];
    assert!(m.detection.is_none());
    let json = serde_json::to_string(&o.metrics).unwrap_or_default();
    assert!(
        !json.contains("detection") && !json.contains("alarm"),
        "{json}"
    );
}

/// The header and the first data row of `trace.csv` of a run of `detection`.
fn csv(detection: Option<Value>) -> (String, String) {
    let f = Files::new(&cart(), &cart_scenario(detection));
    let (s, model) = (f.scenario(), f.model());
    let mut banks = runtime_banks(&s, &design(&model)).unwrap_or_else(|e| panic!("{e}"));
    let path = f.path("trace.csv");
    let mut rec = CsvRecorder::create(&path).unwrap_or_else(|e| panic!("{e}"));
    let mut go = |_: f64| true;
    let options = RunOptions {
        limits: Default::default(),
        decimate: 1,
        recorder: Some(&mut rec),
        progress: &mut go,
    };
    run_recorded(&s, &model, &mut banks, options).unwrap_or_else(|e| panic!("{e}"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{e}"));
    let mut lines = text.lines().map(str::to_string);
    let head = lines.next().unwrap_or_default();
    // The row at 1.1 s, inside the first window, alarmed.
    let row = lines.nth(1100).unwrap_or_default();
    (head, row)
}

#[test]
fn the_trace_file_gets_alarm_columns_only_with_detection() {
    let (head, row) = csv(None);
    assert!(head.ends_with(",excited_exact_d"), "{head}");
    assert_eq!(head.split(',').count(), row.split(',').count());
    let (head, row) = csv(Some(json!({ "thresholds": { "d": 0.1 } })));
    assert!(
        head.ends_with(",size_exact_d,d_exact_d,r_exact_d,excited_exact_d,alarm_exact_d"),
        "{head}"
    );
    assert_eq!(head.split(',').count(), row.split(',').count());
    assert!(row.starts_with("1.1,") && row.ends_with(",1,1"), "{row}");
}

/// The error reading a cart scenario with `detection`: (JSON path, message).
fn file_error(detection: Value) -> (String, String) {
    let f = Files::new(&cart(), &cart_scenario(Some(detection)));
    let e = Scenario::from_file(&f.path("scenario.json"))
        .err()
        .unwrap_or_else(|| panic!("accepted"));
    assert!(e.to_string().contains("scenario.json"), "{e}");
    (e.location.path.clone().unwrap_or_default(), e.to_string())
}

#[test]
fn a_bad_detection_section_is_refused_with_its_path() {
    for (detection, path, says) in [
        (
            json!({ "false_alarm": 0.0 }),
            "$.detection.false_alarm",
            "0 < α < 1",
        ),
        (
            json!({ "false_alarm": 1.0 }),
            "$.detection.false_alarm",
            "got 1",
        ),
        (
            json!({ "thresholds": { "d": 1.0 }, "false_alarm": -0.5 }),
            "$.detection.false_alarm",
            "got -0.5",
        ),
        (
            json!({ "thresholds": { "d": 0.0 } }),
            "$.detection.thresholds.d",
            "> 0",
        ),
        (
            json!({ "thresholds": { "d": -2.0 } }),
            "$.detection.thresholds.d",
            "got -2",
        ),
        (
            json!({ "thresholds": { "d": 1.0 }, "arm_s": -1.0 }),
            "$.detection.arm_s",
            "≥ 0",
        ),
        (json!({ "arm_s": 1.0 }), "$.detection", "needs `thresholds`"),
        (
            json!({ "thresholds": { "d": 1.0 }, "alpha": 0.1 }),
            "$.detection.alpha",
            "unknown field",
        ),
    ] {
        let (p, message) = file_error(detection.clone());
        assert_eq!(p, path, "{detection}: {message}");
        assert!(message.contains(says), "{detection}: {message}");
    }
}

#[test]
fn a_threshold_for_no_fault_of_the_model_is_refused_at_the_start() {
    let f = Files::new(
        &cart(),
        &cart_scenario(Some(json!({ "thresholds": { "d": 0.1, "dd": 0.1 } }))),
    );
    let e = try_run(&f.scenario(), &f.model())
        .err()
        .unwrap_or_else(|| panic!("ran"));
    assert_eq!(e.class(), ErrorClass::Input);
    match &e {
        RunError::Name { path, message, .. } => {
            assert_eq!(path, "$.detection.thresholds.dd");
            assert!(message.contains("did you mean `d`"), "{message}");
        }
        other => panic!("{other}"),
    }
}

#[test]
fn a_fault_without_threshold_stops_the_run_until_the_caller_fills_it() {
    let f = Files::new(
        &cart(),
        &cart_scenario(Some(json!({ "false_alarm": 1e-3, "arm_s": 0.5 }))),
    );
    let (mut s, model) = (f.scenario(), f.model());
    let e = try_run(&s, &model).err().unwrap_or_else(|| panic!("ran"));
    assert_eq!(e.class(), ErrorClass::Input);
    match &e {
        RunError::Threshold { fault, path, .. } => {
            assert_eq!(
                (fault.as_str(), path.as_str()),
                ("d", "$.detection.thresholds")
            );
        }
        other => panic!("{other}"),
    }
    let text = e.to_string();
    assert!(
        text.contains("scenario.json") && text.contains("`d`") && text.contains("0.001"),
        "{text}"
    );
    // The caller turns α into thresholds (here a stand-in rule); the run then goes, with the
    // alarms of an explicit threshold of 0.1.
    let d = s
        .detection
        .as_mut()
        .unwrap_or_else(|| panic!("no detection"));
    assert_eq!(d.unresolved(["d"]), ["d"]);
    let mut asked = Vec::new();
    d.resolve(["d"], |fault, alpha| {
        asked.push((fault.to_string(), alpha));
        Ok::<f64, ()>(0.1)
    })
    .unwrap_or_else(|()| panic!("rule failed"));
    assert_eq!(asked, [("d".to_string(), 1e-3)]);
    assert!(d.unresolved(["d"]).is_empty());
    // A second resolve keeps what is there.
    d.resolve(["d"], |_, _| Err("asked again"))
        .unwrap_or_else(|e| panic!("{e}"));
    let filled = try_run(&s, &model).unwrap_or_else(|e| panic!("{e}"));
    let explicit = run(Some(json!({ "thresholds": { "d": 0.1 }, "arm_s": 0.5 })));
    assert_eq!(
        filled.trace.observers[0].alarm,
        explicit.trace.observers[0].alarm
    );
    assert!(filled.trace.observers[0].alarm.iter().any(|&a| a));
}

#[test]
fn a_threshold_the_caller_fills_must_be_positive() {
    let f = Files::new(
        &cart(),
        &cart_scenario(Some(json!({ "false_alarm": 0.01 }))),
    );
    let model = f.model();
    for (h, ok) in [
        (f64::NAN, false),
        (0.0, false),
        (-1.0, false),
        (f64::INFINITY, true),
    ] {
        let mut s = f.scenario();
        let d = s
            .detection
            .as_mut()
            .unwrap_or_else(|| panic!("no detection"));
        d.thresholds.insert("d".into(), h);
        match try_run(&s, &model) {
            Ok(o) => {
                assert!(ok, "threshold {h} accepted");
                // ∞: no alarm ever.
                assert!(o.trace.observers[0].alarm.iter().all(|&a| !a));
            }
            Err(RunError::Threshold { path, .. }) if !ok => {
                assert_eq!(path, "$.detection.thresholds.d");
            }
            Err(e) => panic!("threshold {h}: {e}"),
        }
    }
}

#[test]
fn the_runtime_bank_keeps_its_alarms_across_a_restart() {
    let f = Files::new(&cart(), &cart_scenario(None));
    let mut bank =
        RuntimeBank::new(&design(&f.model()), Variant::Exact, 1).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(bank.alarm(0), Some(Alarm::off()));
    assert_eq!(bank.alarm(1), None);
    let a = Alarm::new(0.1, 0.5);
    assert_eq!(bank.set_alarm(0, a), Ok(()));
    assert_eq!(
        bank.set_alarm(1, a),
        Err(AlarmError::NoObserver {
            observer: 1,
            observers: 1
        })
    );
    let z = [0.0, 0.0];
    bank.restart(0.0, &z, &[0.0], &[], &z)
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(bank.alarm(0), Some(a));
}
