//! Runs a hostile user starts: scenarios beyond every limit, values that stop being finite,
//! output folders that are not lda's, writes that fail, runs interrupted at any moment,
//! feedback options that conflict or make no sense. Each gets its documented exit status
//! (2 bad input, 3 I/O failure, 4 numerical failure, 130 interrupted) and a message that
//! names the cause; no output folder is ever left half old, half new.
//!
//! Scenarios are the section-5 ones, shortened (so that a test takes seconds) and changed
//! in one thing; expected limits are computed here from the scenario's numbers.

use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;
use tempfile::TempDir;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

use crate::cli;
use cli::read_json;
use cli::{command, lda, Run};

/// paper-constant at 2 kHz for `duration` s, the faults moved into the run, the model by
/// absolute path.
fn short_scenario(duration: f64) -> Value {
    let mut s = read_json(&Path::new(ROOT).join("models/scenarios/paper-constant.json"));
    s["model"] = json!(format!("{ROOT}/models/servo.json"));
    s["duration"] = json!(duration);
    s["sample_rate"] = json!(2000.0);
    s["plant_step"] = json!(1e-4);
    let f = duration / 5.0;
    s["faults"] = json!([
        {"fault": "d1", "start": f, "end": 3.0 * f, "size": "0.02"},
        {"fault": "d2", "start": 2.0 * f, "end": 4.0 * f, "size": "0.02"},
        {"fault": "d3", "start": 3.0 * f, "end": 5.0 * f, "size": "0.2"},
    ]);
    s
}

fn write(dir: &Path, name: &str, v: &Value) -> PathBuf {
    let path = dir.join(name);
    let text = serde_json::to_string_pretty(v).unwrap_or_else(|e| panic!("{e}"));
    std::fs::write(&path, text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    path
}

/// `lda simulate SCENARIO --out OUT` with `extra` options.
fn simulate(scenario: &Path, out: &Path, extra: &[&str]) -> Run {
    let mut args: Vec<&std::ffi::OsStr> = vec!["simulate".as_ref(), scenario.as_os_str()];
    args.extend(["--out".as_ref(), out.as_os_str()]);
    args.extend(extra.iter().map(std::ffi::OsStr::new));
    lda(&args)
}

fn scratch() -> TempDir {
    tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"))
}

/// Every file under `dir` (relative path → bytes), to compare a folder before and after.
fn snapshot(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let rel = p.strip_prefix(dir).unwrap_or(&p).to_path_buf();
                out.insert(rel, std::fs::read(&p).unwrap_or_default());
            }
        }
    }
    out
}

/// Names in `dir` that are staging folders of lda.
fn staging_left(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .map(|r| {
            r.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.contains(".lda-staging."))
                .collect()
        })
        .unwrap_or_default()
}

#[test]
fn runs_beyond_the_limits_are_refused_before_they_start() {
    let tmp = scratch();
    // (field, value, the limit it must hit); samples = duration × 2000 + 1, plant steps per
    // sample = round(5e-4 / plant_step), observer steps = samples × substeps × 6.
    let cases: [(&str, Value, &str); 7] = [
        ("duration", json!(1e9), "--max-samples"),
        ("duration", json!(1e5), "--max-samples"),
        ("duration", json!(1e308), "--max-samples"),
        ("plant_step", json!(1e-9), "--max-steps"),
        ("plant_step", json!(1e-300), "--max-steps"),
        ("observer_substeps", json!(1_000_000u64), "--max-steps"),
        (
            "observer_substeps",
            json!(1_000_000_000_000_000_000u64),
            "--max-steps",
        ),
    ];
    for (field, value, limit) in cases {
        let mut s = short_scenario(2.0);
        s[field] = value.clone();
        let path = write(tmp.path(), "s.json", &s);
        let out = tmp.path().join("out");
        let r = simulate(&path, &out, &[]);
        assert_eq!(r.status, Some(2), "{field} = {value}: {}", r.stderr);
        assert!(r.stderr.contains(limit), "{field} = {value}: {}", r.stderr);
        assert!(r.stdout.is_empty() && !out.exists(), "{field} = {value}");
        assert!(staging_left(tmp.path()).is_empty());
    }
    // A limit is raised (or lowered) by its option: 2 s at 2 kHz is 4001 samples.
    let path = write(tmp.path(), "s.json", &short_scenario(2.0));
    let r = simulate(&path, &tmp.path().join("out"), &["--max-samples", "4000"]);
    assert_eq!(r.status, Some(2), "{}", r.stderr);
    assert!(r.stderr.contains("4001 samples"), "{}", r.stderr);
}

#[test]
fn values_that_stop_being_finite_stop_the_run_with_status_4() {
    let tmp = scratch();
    // sqrt(t - 1) is NaN from t = 0; the signal's name and t = 0 must be named.
    let mut s = short_scenario(1.0);
    s["signals"]["q1"] = json!("sqrt(t-1)");
    let cases = [(s, "signal q1", "t = 0 s")];
    // 1/(t-t) is infinite where the fault switches on, at t = 0.2 s.
    let mut f = short_scenario(1.0);
    f["faults"][0]["size"] = json!("1/(t-t)");
    for (scenario, what, when) in cases
        .into_iter()
        .chain([(f, "true size of d1", "t = 0.2 s")])
    {
        let path = write(tmp.path(), "s.json", &scenario);
        let out = tmp.path().join("out");
        let r = simulate(&path, &out, &[]);
        assert_eq!(r.status, Some(4), "{what}: {}", r.stderr);
        assert!(
            r.stderr.contains(what) && r.stderr.contains(when),
            "{}",
            r.stderr
        );
        assert!(!r.stdout.contains("rms_rel"), "{}", r.stdout);
        assert!(!out.exists() && staging_left(tmp.path()).is_empty());
    }
}

#[test]
fn output_folders_are_replaced_whole_and_only_when_they_are_lda_s() {
    let tmp = scratch();
    let mut s = short_scenario(0.5);
    let path = write(tmp.path(), "s.json", &s);
    let out = tmp.path().join("out");
    // A folder of someone else's files is refused and left alone.
    std::fs::create_dir(&out).unwrap_or_else(|e| panic!("{e}"));
    std::fs::write(out.join("thesis.tex"), "mine").unwrap_or_else(|e| panic!("{e}"));
    let r = simulate(&path, &out, &[]);
    assert_eq!(r.status, Some(2), "{}", r.stderr);
    assert!(r.stderr.contains("--force"), "{}", r.stderr);
    assert_eq!(
        std::fs::read_to_string(out.join("thesis.tex"))
            .ok()
            .as_deref(),
        Some("mine")
    );
    // --force replaces it whole.
    let r = simulate(&path, &out, &["--force"]);
    assert_eq!(r.status, Some(0), "{}", r.stderr);
    assert!(!out.join("thesis.tex").exists());
    assert!(out.join("fault_d1_frozen.svg").exists() && out.join(".lda-output").exists());
    // A second run without the frozen variant leaves no frozen figure of the first.
    s["variants"] = json!(["exact"]);
    write(tmp.path(), "s.json", &s);
    let r = simulate(&path, &out, &[]);
    assert_eq!(r.status, Some(0), "{}", r.stderr);
    assert!(out.join("fault_d1.svg").exists());
    assert!(
        !out.join("fault_d1_frozen.svg").exists(),
        "a stale file survived"
    );
    let metrics = read_json(&out.join("metrics.json"));
    assert!(metrics["variants"].get("frozen").is_none());
    assert!(staging_left(tmp.path()).is_empty());
}

/// `sh -c` with the file-size limit at `blocks` × 512 bytes and SIGXFSZ ignored, so that a
/// write past it fails as on a full disk.
fn lda_with_file_limit(blocks: u64, args: &[&Path]) -> Run {
    let mut cmd = Command::new("sh");
    let quoted: Vec<String> = args.iter().map(|a| format!("'{}'", a.display())).collect();
    cmd.arg("-c").arg(format!(
        "trap '' XFSZ; ulimit -f {blocks} && exec '{}' simulate {}",
        env!("CARGO_BIN_EXE_lda"),
        quoted.join(" ")
    ));
    let out = cmd
        .current_dir(ROOT)
        .output()
        .unwrap_or_else(|e| panic!("{e}"));
    Run {
        status: out.status.code(),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

#[test]
fn a_failed_write_exits_3_and_leaves_the_earlier_output() {
    let tmp = scratch();
    let path = write(tmp.path(), "s.json", &short_scenario(0.5));
    let out = tmp.path().join("out");
    let r = lda(&[
        "simulate".as_ref(),
        path.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
    ]);
    assert_eq!(r.status, Some(0), "{}", r.stderr);
    let before = snapshot(&out);
    // 0.5 s at 2 kHz writes a trace of far more than 64 kB.
    let r = lda_with_file_limit(128, &[&path, Path::new("--out"), &out]);
    assert_eq!(r.status, Some(3), "{}", r.stderr);
    assert!(r.stderr.contains("trace.csv"), "{}", r.stderr);
    assert!(snapshot(&out) == before, "the earlier output changed");
    assert!(staging_left(tmp.path()).is_empty());
}

#[test]
fn conflicting_or_unstable_feedback_options_are_refused() {
    let cases: [(&[&str], &str); 4] = [
        (
            &[
                "--poles",
                "d1=-90,-90,-90",
                "--from-gains",
                "d1=1e-6,3e-4,0.03",
            ],
            "two feedbacks for fault d1",
        ),
        (
            &["--poles", "d2=-50,-50", "--poles", "d2=-60,-60"],
            "two feedbacks for fault d2",
        ),
        // 1 − 100·s... : T = −100 puts the pole of s + T at +100.
        (&["--from-gains", "d3=-100"], "Re ≥ 0"),
        // T_0 s³ + T_1 s² + T_2 s + 1 with T_1 T_2 < T_0 fails Routh–Hurwitz.
        (&["--from-gains", "d1=1e20,1e10,1e5"], "Re ≥ 0"),
    ];
    for (extra, expected) in cases {
        let mut args = vec!["gains", "models/servo.json"];
        args.extend(extra);
        let r = lda(&args);
        assert_eq!(r.status, Some(2), "{extra:?}: {}", r.stderr);
        assert!(r.stderr.contains(expected), "{extra:?}: {}", r.stderr);
    }
}

#[test]
fn poles_of_extreme_gains_are_right_or_refused() {
    // (s² + 1)(T s + 1) = T s³ + s² + T s + 1: poles ±i... are marginal, so take
    // (s + 1)²(T s + 1) = T s³ + (2T + 1) s² + (T + 2) s + 1, poles −1, −1, −1/T.
    for t in [1e-8f64, 1e6] {
        let gains = format!("d1={t:e},{:e},{:e}", 2.0 * t + 1.0, t + 2.0);
        let r = lda(&[
            "gains",
            "models/servo.json",
            "--from-gains",
            &gains,
            "--format",
            "json",
        ]);
        assert_eq!(r.status, Some(0), "{gains}: {}", r.stderr);
        let v: Value = serde_json::from_str(&r.stdout).unwrap_or_else(|e| panic!("{e}"));
        let poles = v["observers"]
            .as_array()
            .and_then(|a| a.iter().find(|o| o["fault"] == "d1"))
            .and_then(|o| o["poles"].as_array().cloned())
            .unwrap_or_else(|| panic!("no d1 poles in {}", r.stdout));
        let mut re: Vec<f64> = poles.iter().filter_map(|p| p[0].as_f64()).collect();
        re.sort_by(f64::total_cmp);
        let mut want = vec![-1.0, -1.0, -1.0 / t];
        want.sort_by(f64::total_cmp);
        for (a, b) in re.iter().zip(&want) {
            // A double root is sensitive: sqrt(ε) relative.
            assert!(
                (a - b).abs() <= 1e-6 * b.abs(),
                "{gains}: {re:?} vs {want:?}"
            );
        }
    }
    // All gains 1e50 or 1e300: roots spanning 100 or more orders of magnitude are refused.
    for g in ["d1=1e50,1e50,1e50", "d1=1e300,1e300,1e300"] {
        let r = lda(&["gains", "models/servo.json", "--from-gains", g]);
        assert_eq!(r.status, Some(2), "{g}: {}", r.stdout);
        assert!(
            r.stderr.contains("cannot be computed reliably"),
            "{g}: {}",
            r.stderr
        );
    }
}

/// A models folder for `lda paper` whose scenarios last `duration` s (the paper's at 2 kHz).
fn short_models(dir: &Path, duration: f64) -> PathBuf {
    let short = short_scenario(duration);
    let files = ["servo.json", "servo.paper.json", "servo-encoder.json"];
    cli::models_folder(dir, &files, &cli::PAPER_SCENARIOS, |n| {
        cli::shortened(n, &short)
    })
}

#[test]
fn lda_paper_on_a_folder_of_the_paper_files_only_compares_no_other_sensor_set() {
    let tmp = scratch();
    let models = short_models(tmp.path(), 0.3);
    for f in ["servo-encoder.json", "servo-encoder-1khz.json"] {
        std::fs::remove_file(models.join("scenarios").join(f)).unwrap_or_else(|e| panic!("{e}"));
    }
    let out = tmp.path().join("paper-out");
    let run = lda(&[
        "paper",
        "--models",
        &models.display().to_string(),
        "--out",
        &out.display().to_string(),
    ]);
    assert_eq!(run.status, Some(0), "{}", run.stderr);
    let report = std::fs::read_to_string(out.join("report.md")).unwrap_or_else(|e| panic!("{e}"));
    assert!(report.contains("only the paper's set ran"), "{report}");
    assert!(
        run.stdout.contains("servo-encoder-1khz.json: not found"),
        "{}",
        run.stdout
    );
}

#[test]
fn interrupting_lda_paper_at_any_moment_leaves_the_folder_as_it_was() {
    let tmp = scratch();
    let models = short_models(tmp.path(), 0.6);
    let out = tmp.path().join("paper-out");
    let paper = || {
        let mut c = command();
        c.args(["paper", "--models"])
            .arg(&models)
            .arg("--out")
            .arg(&out);
        c.stdout(Stdio::null()).stderr(Stdio::piped());
        c
    };
    let started = Instant::now();
    let first = paper().output().unwrap_or_else(|e| panic!("{e}"));
    assert!(
        first.status.success(),
        "{}",
        String::from_utf8_lossy(&first.stderr)
    );
    let whole = started.elapsed();
    eprintln!("lda paper on the short scenarios: {whole:?}");
    let mut before = snapshot(&out);
    assert!(before.contains_key(Path::new("report.md")));
    let mut interrupted = 0;
    for fraction in [
        0.01, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.97,
    ] {
        let mut child = paper().spawn().unwrap_or_else(|e| panic!("{e}"));
        std::thread::sleep(whole.mul_f64(fraction));
        let _ = Command::new("kill")
            .args(["-INT", &child.id().to_string()])
            .status();
        let status = child.wait().unwrap_or_else(|e| panic!("{e}"));
        match status.code() {
            // 130: lda stopped and cleaned up; None: the signal came before lda had set its
            // handler, and the default action ended it.
            Some(130) | None => {
                interrupted += 1;
                assert!(
                    snapshot(&out) == before,
                    "SIGINT at {fraction} of the run changed {}",
                    out.display()
                );
            }
            // Finished before the signal: a complete new output.
            Some(0) => {
                let now = snapshot(&out);
                assert!(now.contains_key(Path::new("report.md")));
                before = now;
            }
            other => panic!("SIGINT at {fraction}: status {other:?}"),
        }
        assert!(
            staging_left(tmp.path()).is_empty(),
            "SIGINT at {fraction} left a staging folder"
        );
    }
    // Most signals land inside the run (the timing of the last ones may miss it).
    assert!(
        interrupted >= 6,
        "only {interrupted} of 12 signals interrupted the run"
    );
}

#[test]
fn controller_expression_errors_name_the_column() {
    let tmp = scratch();
    let mut s = short_scenario(0.5);
    // `cos((t`: the unclosed `(` is the 5th character, the text ends before column 7.
    s["controller"]["reference_dot"] = json!("cos((t");
    let path = write(tmp.path(), "s.json", &s);
    let r = simulate(&path, &tmp.path().join("out"), &[]);
    assert_eq!(r.status, Some(2), "{}", r.stderr);
    let want = [
        "$.controller.reference_dot",
        "column 7",
        "opened at column 5",
    ];
    assert!(want.iter().all(|w| r.stderr.contains(w)), "{}", r.stderr);
}

#[test]
fn one_sigterm_ends_a_derive_that_stages_nothing() {
    // A long synthesis (a path of 20 states, whose fault the search tries up to order 45):
    // `timeout` and Ctrl-C send one signal, and a command with nothing staged must end on it.
    use lda_test_support::sparse;
    let tmp = scratch();
    let file = tmp.path().join("chain45.json");
    let text = sparse::sparse_model(45, 7, sparse::Kind::Chain(20));
    std::fs::write(&file, text).unwrap_or_else(|e| panic!("{e}"));
    let mut child = command()
        .arg("derive")
        .arg(&file)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap_or_else(|e| panic!("{e}"));
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let running = child.try_wait().unwrap_or_else(|e| panic!("{e}")).is_none();
    assert!(
        running,
        "the derive ended within 1.5 s: the model no longer tests a long run"
    );
    let _ = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status();
    let signalled = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap_or_else(|e| panic!("{e}")) {
            break s;
        }
        if signalled.elapsed().as_secs() > 10 {
            let _ = child.kill();
            panic!("lda derive still ran 10 s after one SIGTERM");
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    };
    assert_eq!(status.code(), Some(130), "{status:?}");
}
