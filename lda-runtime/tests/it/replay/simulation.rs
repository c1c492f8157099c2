//! `replay` against the simulation it replays: a servo run's trace.csv, replayed through
//! the documented mapping (models/mappings/servo-trace.json), gives the run's estimates to
//! the last bit, and so do the same samples as Parquet and as MCAP. Then the timing rules
//! (gaps, irregular steps, duplicated and backwards time stamps) and several instances in
//! one pass.

use lda_test_support::mcap_log;

use lda_runtime::observe::bank::VariantBank;
use lda_runtime::observe::observer::{RuntimeBank, Variant};
use lda_runtime::out::output::CsvRecorder;
use lda_runtime::replay::channels::{self, InstanceChannels, Time};
use lda_runtime::replay::mapping::Mapping;
use lda_runtime::replay::parquet::ParquetWriter;
use lda_runtime::replay::run::{replay, Instance, Options, ReplayError, Summary};
use lda_runtime::replay::sink::SinkFormat;
use lda_runtime::replay::timing::TimingError;
use lda_runtime::run::cost::Limits;
use lda_runtime::run::scenario::Scenario;
use lda_runtime::run::simulate::ErrorClass;
use lda_runtime::run::simulate::{run_recorded, RunOptions};
use lda_synth::{Analysis, Design, Model};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Section 5 with constant faults, shortened to 4 s with every fault inside it.
fn scenario() -> Scenario {
    let path = root().join("models/scenarios/paper-constant.json");
    let mut s = Scenario::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
    s.duration = 4.0;
    for (f, (start, end)) in s
        .faults
        .iter_mut()
        .zip([(0.5, 2.5), (1.0, 3.0), (1.5, 3.5)])
    {
        (f.start, f.end) = (start, end);
    }
    s.variants = vec![Variant::Exact, Variant::DriftFree];
    s
}

fn design(model: &Model) -> Design {
    Analysis::of(model)
        .and_then(|a| Design::new(&a))
        .unwrap_or_else(|e| panic!("{e}"))
}

/// The simulated run's trace.csv (written once for all tests).
fn trace() -> &'static Path {
    static TRACE: OnceLock<PathBuf> = OnceLock::new();
    TRACE.get_or_init(|| {
        let s = scenario();
        let model = Model::from_file(&s.model).unwrap_or_else(|e| panic!("{e}"));
        let d = design(&model);
        let mut banks: Vec<VariantBank> = s
            .variants
            .iter()
            .map(|&v| VariantBank::new(v, RuntimeBank::new(&d, v, 1).expect("bank")))
            .collect();
        let dir = std::env::temp_dir().join(format!("lda-replay-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let path = dir.join("trace.csv");
        let mut csv = CsvRecorder::create(&path).expect("trace.csv");
        let mut go = |_| true;
        let options = RunOptions {
            limits: Limits::default(),
            decimate: 1,
            recorder: Some(&mut csv),
            progress: &mut go,
        };
        run_recorded(&s, &model, &mut banks, options).unwrap_or_else(|e| panic!("{e}"));
        path
    })
}

/// A CSV file as a header and rows of fields.
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let split = |l: &str| l.split(',').map(str::to_string).collect::<Vec<_>>();
    let head = split(lines.next().unwrap_or(""));
    (head, lines.map(split).collect())
}

/// Replay `log` through `mapping` with the runtime observers of `variants` into `out`.
fn run(
    log: &Path,
    mapping: &Path,
    variants: &[Variant],
    out: &Path,
) -> Result<Summary, ReplayError> {
    run_as(log, mapping, variants, out, SinkFormat::Csv)
}

fn run_as(
    log: &Path,
    mapping: &Path,
    variants: &[Variant],
    out: &Path,
    format: SinkFormat,
) -> Result<Summary, ReplayError> {
    let m = Mapping::from_file(mapping).unwrap_or_else(|e| panic!("{e}"));
    run_mapping(log, &m, variants, out, format)
}

/// Replay `log` through the read mapping `m`.
fn run_mapping(
    log: &Path,
    m: &Mapping,
    variants: &[Variant],
    out: &Path,
    format: SinkFormat,
) -> Result<Summary, ReplayError> {
    let columns = channels::columns(m);
    lda_runtime::replay::open(log, &columns)?;
    let servo = root().join("models/servo.json");
    let mut instances: Vec<Option<Instance>> = m
        .instances
        .iter()
        .map(|inst| {
            let model = Model::from_file(inst.model.as_deref().unwrap_or(&servo))
                .unwrap_or_else(|e| panic!("{e}"));
            let d = design(&model);
            let channels = InstanceChannels::new(&m.file, inst, &model, &columns)
                .unwrap_or_else(|e| panic!("{e}"));
            let banks = variants
                .iter()
                .map(|&v| VariantBank::new(v, RuntimeBank::new(&d, v, 1).expect("bank")))
                .collect();
            Some(Instance {
                name: inst.name.clone(),
                model,
                channels,
                banks,
            })
        })
        .collect();
    let time = Time::new(m, &columns);
    let mut go = |_, _| true;
    let options = Options {
        timing: m.timing,
        format,
        detection: m.detection.clone(),
        figures: false,
        parallel: true,
        group: GROUP_SIZE.with(|g| g.get()),
        named: out.to_path_buf(),
        progress: &mut go,
    };
    std::fs::create_dir_all(out).expect("out");
    let count = instances.len();
    replay(
        &log.display().to_string(),
        &mut || lda_runtime::replay::open(log, &columns),
        &time,
        count,
        &mut |i| Ok(instances[i].take().expect("built once")),
        out,
        options,
    )
}

thread_local! {
    /// The group size of this test's replays (a test may make it small).
    static GROUP_SIZE: std::cell::Cell<usize> = const { std::cell::Cell::new(lda_runtime::replay::run::GROUP) };
}

fn out_dir(name: &str) -> PathBuf {
    let dir = trace().with_file_name(name);
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// Every estimate column of `replayed` is the same text (so the same f64) as in `trace`.
fn assert_same_estimates(trace: &Path, replayed: &Path) {
    let (ht, rt) = read_csv(trace);
    let (hr, rr) = read_csv(replayed);
    assert_eq!(rt.len(), rr.len(), "rows");
    let est: Vec<&String> = hr
        .iter()
        .filter(|c| {
            ["size_", "d_", "r_", "excited_"]
                .iter()
                .any(|p| c.starts_with(p))
        })
        .collect();
    assert_eq!(est.len(), 8 * 3, "columns of two variants × 3 faults");
    for c in est {
        let (i, j) = (
            ht.iter().position(|h| h == c),
            hr.iter().position(|h| h == c),
        );
        let (i, j) = (i.expect("in trace"), j.expect("in replay"));
        for (k, (a, b)) in rt.iter().zip(&rr).enumerate() {
            assert_eq!(a[i], b[j], "{c}, row {}", k + 1);
        }
    }
}

fn mapping(name: &str) -> PathBuf {
    root().join("models/mappings").join(name)
}

const BOTH: [Variant; 2] = [Variant::Exact, Variant::DriftFree];

#[test]
fn the_trace_replays_to_the_last_bit() {
    let out = out_dir("csv");
    let s =
        run(trace(), &mapping("servo-trace.json"), &BOTH, &out).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.samples, 80_001);
    assert_eq!((s.gap_count, s.rate_changes), (0, 0));
    assert_eq!(s.dt_min, 1.0 / 20_000.0);
    assert_same_estimates(trace(), &out.join("estimates.csv"));
    // Every fault has its true size in the trace: metrics for both variants.
    let metrics = &s.instances[0].metrics;
    assert_eq!(metrics.len(), 2);
    assert!(
        metrics["exact"]["d3"].rms_rel < 0.01,
        "{:?}",
        metrics["exact"]["d3"]
    );
}

/// The trace's columns, as numbers.
fn trace_rows() -> (Vec<String>, Vec<Vec<f64>>) {
    let (head, rows) = read_csv(trace());
    let rows = rows
        .iter()
        .map(|r| {
            r.iter()
                .map(|v| v.parse::<f64>().expect("number"))
                .collect()
        })
        .collect();
    (head, rows)
}

#[test]
fn the_same_samples_as_parquet_replay_to_the_last_bit() {
    let (head, rows) = trace_rows();
    let path = trace().with_file_name("trace.parquet");
    let mut w = ParquetWriter::create(&path, &head).expect("parquet");
    for r in &rows {
        w.write_row(r).expect("row");
    }
    w.finish().expect("finish");
    let out = out_dir("parquet");
    run(&path, &mapping("servo-trace.json"), &BOTH, &out).unwrap_or_else(|e| panic!("{e}"));
    assert_same_estimates(trace(), &out.join("estimates.csv"));
}

#[test]
fn the_same_samples_as_mcap_replay_to_the_last_bit() {
    let (head, rows) = trace_rows();
    let col = |n: &str| head.iter().position(|h| h == n).expect("column");
    let path = trace().with_file_name("trace.mcap");
    let mut log = mcap_log::McapLog::create(&path);
    let json = [
        "t", "u", "a_g", "a_g_dot", "a_m", "a_m_dot", "I", "true_d1", "true_d2", "true_d3",
    ];
    for r in &rows {
        let t = r[col("t")];
        let ns = (t * 1e9).round() as u64;
        let stamp = ((ns / 1_000_000_000) as i32, (ns % 1_000_000_000) as u32);
        // The joint state first, in the same nanosecond as the servo's message that clocks
        // the rows: the rows see it (values at or before the row's log time).
        log.joint_state(
            "/joint_states",
            ns,
            stamp,
            &["gear", "motor"],
            &[r[col("y_a_g")], 0.0],
            &[0.0, r[col("y_a_m_dot")]],
            &[0.0, r[col("y_I")]],
        );
        let fields: Vec<(&str, f64)> = json.iter().map(|&n| (n, r[col(n)])).collect();
        log.json("/servo", ns, &fields);
    }
    log.finish();
    let out = out_dir("mcap");
    let s = run(&path, &mapping("servo-trace-mcap.json"), &BOTH, &out)
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.samples, 80_001);
    assert_same_estimates(trace(), &out.join("estimates.csv"));
}

/// Write `rows` of the trace (with `t` replaced by `time(k)`) as a CSV log.
fn write_log(
    name: &str,
    keep: impl Fn(usize) -> bool,
    time: impl Fn(usize, f64) -> f64,
) -> PathBuf {
    let (head, rows) = trace_rows();
    let mut text = head.join(",") + "\n";
    for (k, r) in rows.iter().enumerate().filter(|(k, _)| keep(*k)) {
        let mut fields: Vec<String> = r.iter().map(|v| format!("{v:?}")).collect();
        fields[0] = format!("{:?}", time(k, r[0]));
        text += &(fields.join(",") + "\n");
    }
    let path = trace().with_file_name(name);
    std::fs::write(&path, text).expect("log");
    path
}

/// A mapping file like servo-trace.json with `timing`.
fn with_timing(name: &str, timing: serde_json::Value) -> PathBuf {
    let text = std::fs::read_to_string(mapping("servo-trace.json")).expect("mapping");
    let mut m: serde_json::Value = serde_json::from_str(&text).expect("json");
    m["timing"] = timing;
    let path = trace().with_file_name(name);
    std::fs::write(&path, m.to_string()).expect("mapping");
    path
}

#[test]
fn a_gap_restarts_the_observers_or_holds_their_estimates() {
    // 0.2 s missing from t = 2 s on (rows 40 000 … 43 999).
    let log = write_log("gap.csv", |k| !(40_000..44_000).contains(&k), |_, t| t);
    let out = out_dir("gap-restart");
    let s = run(
        &log,
        &with_timing("restart.json", serde_json::json!({})),
        &BOTH,
        &out,
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.gap_count, 1);
    assert_eq!((s.gaps[0].row, s.gaps[0].t), (40_001, 2.2));
    // From the last sample before it, t = 1.99995 s.
    assert!((s.gaps[0].length_s - 0.20005).abs() < 1e-12);
    assert_eq!(s.instances[0].starts, 2, "the first sample and the gap");
    let (head, rows) = read_csv(&out.join("estimates.csv"));
    let start = head.iter().position(|h| h == "start").expect("start");
    let starts: Vec<usize> = (0..rows.len()).filter(|&k| rows[k][start] == "1").collect();
    assert_eq!(starts, vec![0, 40_000]);

    let out = out_dir("gap-hold");
    let timing = serde_json::json!({"on_gap": "hold", "hold_s": 0.05, "gap_s": 0.01});
    let s =
        run(&log, &with_timing("hold.json", timing), &BOTH, &out).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.instances[0].starts, 1);
    // Held from t = 2.2 s for 0.05 s: 1000 samples at 20 kHz, none of them excited.
    assert_eq!(s.instances[0].held_samples, 1000);
    let (head, rows) = read_csv(&out.join("estimates.csv"));
    let held = head.iter().position(|h| h == "held").expect("held");
    let excited = head
        .iter()
        .position(|h| h == "excited_exact_d1")
        .expect("excited");
    for r in rows.iter().filter(|r| r[held] == "1") {
        assert_eq!(r[excited], "0");
    }
}

#[test]
fn bad_time_stamps_name_their_row() {
    let dup = write_log(
        "dup.csv",
        |_| true,
        |k, t| if k == 1000 { 999.0 / 20_000.0 } else { t },
    );
    let e = run(&dup, &mapping("servo-trace.json"), &BOTH, &out_dir("dup")).expect_err("dup");
    assert!(
        e.to_string().contains("row 1001") && e.to_string().contains("repeats"),
        "{e}"
    );
    let back = write_log("back.csv", |_| true, |k, t| if k == 5000 { 0.1 } else { t });
    let e = run(&back, &mapping("servo-trace.json"), &BOTH, &out_dir("back")).expect_err("back");
    assert!(
        e.to_string().contains("row 5001") && e.to_string().contains("goes back"),
        "{e}"
    );
}

#[test]
fn irregular_steps_are_followed() {
    // About a third of the samples dropped, pseudo-randomly: steps of 50, 100 and 150 µs.
    let keep = |k: usize| k % 7 != 3 && k % 11 != 5 && k % 13 != 8;
    let log = write_log("irregular.csv", keep, |_, t| t);
    let out = out_dir("irregular");
    let s = run(&log, &mapping("servo-trace.json"), &BOTH, &out).unwrap_or_else(|e| panic!("{e}"));
    assert!(s.rate_changes > 1000, "{}", s.rate_changes);
    // Past a change of step a difference is the difference of the stamps (to an ulp of t).
    assert!(
        (s.dt_min * 20_000.0 - 1.0).abs() < 1e-9 && s.gap_count == 0,
        "{}",
        s.dt_min
    );
    assert!((1.5e-4..2.5e-4).contains(&s.dt_max), "{}", s.dt_max);
    // The estimates follow, at an average 14 kHz with the true steps (a replay that took
    // every step as 50 µs would integrate a third too little time).
    let m = &s.instances[0].metrics["exact"];
    for f in ["d1", "d2", "d3"] {
        assert!(m[f].rms_rel < 0.02, "{f}: {:?}", m[f]);
    }
}

#[test]
fn several_instances_run_in_one_pass_with_their_own_estimates() {
    // Two joints in one log: j1 the trace, j2 the same samples; each instance its prefix.
    let (head, rows) = read_csv(trace());
    let mut text = String::from("t");
    for p in ["j1_", "j2_"] {
        for h in &head[1..] {
            text += &format!(",{p}{h}");
        }
    }
    text += "\n";
    for r in &rows {
        text += &r[0];
        for _ in 0..2 {
            for v in &r[1..] {
                text += &format!(",{v}");
            }
        }
        text += "\n";
    }
    let log = trace().with_file_name("two.csv");
    std::fs::write(&log, text).expect("log");
    let m = std::fs::read_to_string(mapping("servo-trace.json")).expect("mapping");
    let mut m: serde_json::Value = serde_json::from_str(&m).expect("json");
    let servo = root().join("models/servo.json");
    m["instances"] = serde_json::json!([
        {"name": "j1", "prefix": "j1_", "model": servo},
        {"name": "j2", "prefix": "j2_"}
    ]);
    m["time"] = "t".into();
    let map = trace().with_file_name("two.json");
    std::fs::write(&map, m.to_string()).expect("mapping");
    let out = out_dir("two");
    let s = run(&log, &map, &BOTH, &out).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.instances.len(), 2);
    for j in ["j1", "j2"] {
        assert_same_estimates(trace(), &out.join(j).join("estimates.csv"));
    }
}

#[test]
fn a_mapping_that_misses_or_misnames_a_channel_says_which() {
    let text = std::fs::read_to_string(mapping("servo-trace.json")).expect("mapping");
    let m: serde_json::Value = serde_json::from_str(&text).expect("json");
    let cases = [
        ("/outputs/I", None, "the model's output `I` is not mapped"),
        ("/signals/q3_ddot", None, "$.signals"),
        ("/outputs/a_gg", Some("y_a_g"), "did you mean `a_g`?"),
    ];
    for (k, (pointer, value, expected)) in cases.into_iter().enumerate() {
        let mut m = m.clone();
        let (parent, key) = pointer.rsplit_once('/').expect("pointer");
        let obj = m
            .pointer_mut(parent)
            .and_then(|v| v.as_object_mut())
            .expect("object");
        match value {
            None => drop(obj.shift_remove(key)),
            Some(v) => drop(obj.insert(key.to_string(), v.into())),
        }
        let path = trace().with_file_name(format!("bad{k}.json"));
        std::fs::write(&path, m.to_string()).expect("mapping");
        let mapping = Mapping::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
        let columns = channels::columns(&mapping);
        let model = Model::from_file(&root().join("models/servo.json")).expect("servo");
        let e = InstanceChannels::new(&mapping.file, &mapping.instances[0], &model, &columns)
            .expect_err(expected);
        assert!(e.to_string().contains(expected), "{e}");
    }
}

#[test]
fn estimates_as_parquet_are_the_csv_estimates() {
    let out = out_dir("as-parquet");
    run_as(
        trace(),
        &mapping("servo-trace.json"),
        &BOTH,
        &out,
        SinkFormat::Parquet,
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let (head, rows) = read_csv(trace());
    let wanted: Vec<String> = head
        .iter()
        .filter(|h| h.starts_with("size_"))
        .cloned()
        .collect();
    let path = out.join("estimates.parquet");
    let mut source = lda_runtime::replay::open(&path, &wanted).unwrap_or_else(|e| panic!("{e}"));
    let at: Vec<usize> = wanted
        .iter()
        .map(|w| head.iter().position(|h| h == w).expect("col"))
        .collect();
    let mut row = vec![0.0; wanted.len()];
    for r in &rows {
        assert!(source.next_row(&mut row).unwrap_or_else(|e| panic!("{e}")));
        for (v, &i) in row.iter().zip(&at) {
            assert_eq!(v.to_bits(), r[i].parse::<f64>().expect("number").to_bits());
        }
    }
    assert!(!source.next_row(&mut row).unwrap_or_else(|e| panic!("{e}")));
}

#[test]
fn thresholds_in_the_mapping_give_alarms_and_detection_metrics() {
    let text = std::fs::read_to_string(mapping("servo-trace.json")).expect("mapping");
    let mut m: serde_json::Value = serde_json::from_str(&text).expect("json");
    // A threshold on |d̂| for d3 only; d1 and d2 never alarm.
    m["detection"] = serde_json::json!({"thresholds": {"d3": 1.0}, "arm_s": 0.2});
    let map = trace().with_file_name("alarms.json");
    std::fs::write(&map, m.to_string()).expect("mapping");
    let out = out_dir("alarms");
    let s = run(trace(), &map, &[Variant::Exact], &out).unwrap_or_else(|e| panic!("{e}"));
    let (head, rows) = read_csv(&out.join("estimates.csv"));
    let col = |n: &str| {
        head.iter()
            .position(|h| h == n)
            .unwrap_or_else(|| panic!("{n}"))
    };
    let (alarm, d, t) = (col("alarm_exact_d3"), col("d_exact_d3"), col("t"));
    for r in &rows {
        let (tk, dk): (f64, f64) = (r[t].parse().expect("t"), r[d].parse().expect("d"));
        // The alarm is the rule |d̂| > threshold from arm_s on, decided on every sample.
        assert_eq!(
            r[alarm] == "1",
            tk >= 0.2 && dk.abs() > 1.0,
            "t = {tk}, d̂ = {dk}"
        );
    }
    assert!(rows.iter().all(|r| r[col("alarm_exact_d1")] == "0"));
    let det = s.instances[0].metrics["exact"]["d3"]
        .detection
        .clone()
        .expect("detection");
    assert_eq!(det.missed, 0);
    assert!(det.detection_delay_s.is_some_and(|x| x < 0.1), "{det:?}");
}

#[test]
fn a_value_that_stops_being_finite_stops_the_replay_naming_row_and_instance() {
    let (head, rows) = trace_rows();
    let u = head.iter().position(|h| h == "u").expect("u");
    let mut text = head.join(",") + "\n";
    for (k, r) in rows.iter().enumerate().take(40_000) {
        let mut r = r.clone();
        // One voltage of 1e308 (finite) at row 30 001: the observers' estimates overflow.
        if k == 30_000 {
            r[u] = 1e308;
        }
        let fields: Vec<String> = r.iter().map(|v| format!("{v:?}")).collect();
        text += &(fields.join(",") + "\n");
    }
    let log = trace().with_file_name("overflow.csv");
    std::fs::write(&log, text).expect("log");
    let e = run(
        &log,
        &mapping("servo-trace.json"),
        &BOTH,
        &out_dir("overflow"),
    )
    .expect_err("overflow");
    assert_eq!(e.class(), ErrorClass::Numerical, "{e}");
    match &e {
        // Not before the bad row; within the four steps whose interpolation (over the last three
        // samples) reads it.
        ReplayError::NonFinite { row, t, what, .. } => {
            assert!((30_001..=30_005).contains(row), "{e}");
            assert!((t - (*row - 1) as f64 / 20_000.0).abs() < 1e-9, "{e}");
            assert!(
                what.contains("observer's") && what.contains("of instance"),
                "{e}"
            );
        }
        _ => panic!("{e}"),
    }
}

#[test]
fn a_gap_ends_the_step_reference_and_a_near_duplicate_is_refused() {
    // 20 kHz up to t = 2 s, 0.2 s missing, then 1 kHz (every 20th sample): one gap, and
    // the 1 ms steps after it are regular (with the 50 µs step kept as reference every one
    // of them would be a gap).
    let keep = |k: usize| k < 40_000 || (k >= 44_000 && k.is_multiple_of(20));
    let log = write_log("slower.csv", keep, |_, t| t);
    let s = run(
        &log,
        &mapping("servo-trace.json"),
        &BOTH,
        &out_dir("slower"),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.gap_count, 1);
    assert_eq!(s.instances[0].starts, 2);
    assert!((s.dt_max - 1e-3).abs() < 1e-12, "{}", s.dt_max);
    assert_eq!(s.rate_changes, 1);

    // 0.1 µs after row 1000: refused at row 1001.
    let close = write_log(
        "close.csv",
        |_| true,
        |k, t| {
            if k == 1000 {
                999.0 / 20_000.0 + 1e-7
            } else {
                t
            }
        },
    );
    let e = run(
        &close,
        &mapping("servo-trace.json"),
        &BOTH,
        &out_dir("close"),
    )
    .expect_err("near-duplicate");
    assert!(
        matches!(
            &e,
            ReplayError::Timing {
                source: TimingError::TooClose { row: 1001, .. },
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn a_gap_limit_below_the_logs_step_is_refused() {
    let timing = serde_json::json!({"gap_s": 1e-9, "on_gap": "hold"});
    let e = run(
        trace(),
        &with_timing("tiny-gap.json", timing),
        &BOTH,
        &out_dir("tiny-gap"),
    )
    .expect_err("gap_s below the step");
    assert!(
        matches!(
            &e,
            ReplayError::Timing {
                source: TimingError::GapBelowStep { row: 2, .. },
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("gap_s"), "{e}");
}

#[test]
fn many_instances_run_in_groups_with_the_estimates_of_one() {
    // Five instances in groups of two: three passes over the log, each instance's
    // estimates those of the simulation.
    GROUP_SIZE.with(|g| g.set(2));
    let text = std::fs::read_to_string(mapping("servo-trace.json")).expect("mapping");
    let mut m: serde_json::Value = serde_json::from_str(&text).expect("json");
    let names: Vec<serde_json::Value> = (0..5)
        .map(|k| serde_json::json!({"name": format!("j{k}")}))
        .collect();
    m["instances"] = serde_json::Value::Array(names);
    let map = trace().with_file_name("five.json");
    std::fs::write(&map, m.to_string()).expect("mapping");
    let out = out_dir("five");
    let s = run(trace(), &map, &BOTH, &out).unwrap_or_else(|e| panic!("{e}"));
    GROUP_SIZE.with(|g| g.set(lda_runtime::replay::run::GROUP));
    assert_eq!(s.samples, 80_001, "the samples of one pass");
    assert_eq!(s.instances.len(), 5);
    for k in [0, 3, 4] {
        let j = format!("j{k}");
        assert_eq!(s.instances[k].name.as_deref(), Some(j.as_str()));
        assert_eq!(s.instances[k].dir, out.join(&j));
        assert_same_estimates(trace(), &out.join(&j).join("estimates.csv"));
    }
}

/// servo-trace.json with `value` at the JSON pointer `at` (its parent made if missing).
fn mapping_with(name: &str, at: &str, value: serde_json::Value) -> PathBuf {
    let text = std::fs::read_to_string(mapping("servo-trace.json")).expect("mapping");
    let mut m: serde_json::Value = serde_json::from_str(&text).expect("json");
    let (parent, key) = at.rsplit_once('/').expect("pointer");
    if m.pointer(parent).is_none() {
        let (pp, pk) = parent.rsplit_once('/').expect("pointer");
        m.pointer_mut(pp).expect("grandparent")[pk] = serde_json::json!({});
    }
    m.pointer_mut(parent).expect("parent")[key] = value;
    let path = trace().with_file_name(name);
    std::fs::write(&path, m.to_string()).expect("mapping");
    path
}

#[test]
fn a_mapping_is_read_by_the_strict_schema_rule() {
    use serde_json::json;
    let cases: Vec<(&str, serde_json::Value, &[&str])> = vec![
        (
            "/outputs/a_g",
            json!({"column": "y_a_g", "scael": 2.0}),
            &["$.outputs.a_g", "scael"],
        ),
        (
            "/inputs/u",
            json!({"column": "u", "filter": 0.1}),
            &["$.inputs.u", "filter"],
        ),
        (
            "/inputs/u",
            json!({"column": "u", "expr": "u"}),
            &["$.inputs.u", "`column` and `expr` together"],
        ),
        (
            "/inputs/u",
            json!({"column": "u", "filter_s": 0.1}),
            &["$.inputs.u", "`filter_s` belongs to a `derivative`"],
        ),
        (
            "/inputs/u",
            json!({"derivative": "u", "scale": 2.0}),
            &["$.inputs.u", "do not apply to a `derivative`"],
        ),
        (
            "/inputs/u",
            json!({}),
            &["$.inputs.u", "needs `column`, `expr` or `derivative`"],
        ),
        (
            "/inputs/u",
            json!(true),
            &["$.inputs.u", "a channel: a number"],
        ),
        (
            "/inputs/u",
            json!(["u"]),
            &["$.inputs.u", "a channel: a number"],
        ),
        (
            "/signals/q3",
            json!({"derivative": null}),
            &["$.signals.q3", "a channel: a number"],
        ),
        (
            "/detection/thresholds",
            json!({"d1": -1.0}),
            &["$.detection.thresholds.d1", "> 0"],
        ),
        (
            "/detection/thresholds",
            json!({"d1": 0.0}),
            &["$.detection.thresholds.d1", "> 0"],
        ),
        (
            "/detection",
            json!({}),
            &["$.detection", "needs `thresholds`"],
        ),
        (
            "/detection",
            json!({"false_alarm": 1e-4}),
            &["$.detection.false_alarm", "not `false_alarm`"],
        ),
        (
            "/instances",
            json!([{"name": "a"}, {"name": "A"}]),
            &["$.instances[1].name", "second instance"],
        ),
        (
            "/instances",
            json!([{"name": "summary.txt"}]),
            &["$.instances[0].name", "a file of the output folder"],
        ),
    ];
    for (k, (at, value, expected)) in cases.into_iter().enumerate() {
        let path = mapping_with(&format!("strict{k}.json"), at, value.clone());
        let e = Mapping::from_file(&path).expect_err(&format!("{at} = {value}"));
        let text = e.to_string();
        for x in expected {
            assert!(
                text.contains(x),
                "{at} = {value}: expected {x:?} in\n  {text}"
            );
        }
        assert!(!text.contains("untagged"), "{text}");
    }
    // An unknown fault: refused against the instances' faults, with a suggestion.
    let path = mapping_with(
        "strict-fault.json",
        "/detection/thresholds",
        json!({"d4": 1.0}),
    );
    let m = Mapping::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
    let e = m
        .check_thresholds(["d1", "d2", "d3"])
        .expect_err("unknown fault");
    assert!(
        e.to_string().contains("$.detection.thresholds.d4") && e.to_string().contains("`d4`"),
        "{e}"
    );
    assert!(m.check_thresholds(["d1", "d4"]).is_ok());
}
