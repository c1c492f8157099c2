//! What `lda` tells a user on the console and writes for them: the same description for
//! `lda`, `lda -h` and `lda --help`, naming every subcommand; poles on the imaginary axis
//! flagged marginal; runs labelled distinctly, one plain progress line per run of
//! `lda paper` in a pipe; no rms_rel for a fault that is never active; `--trace-every`
//! thinning trace.csv and nothing else; the `-generated` folders of `lda paper` without a
//! second trace.

use serde_json::{json, Value};
use std::path::{Path, PathBuf};

use crate::cli;
use cli::read_json;
use cli::{describe, lda, Scratch};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");
const MODEL: &str = "models/servo.json";

fn s(p: &Path) -> String {
    p.display().to_string()
}

/// The description of a help text: its lines before `Usage:`.
fn description(help: &str) -> String {
    help.lines()
        .take_while(|l| !l.starts_with("Usage:"))
        .collect::<Vec<_>>()
        .join("\n")
        .trim()
        .to_string()
}

/// The subcommands a help text lists under `Commands:` (without `help`).
fn subcommands(help: &str) -> Vec<String> {
    help.lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().next())
        .filter(|c| *c != "help")
        .map(str::to_string)
        .collect()
}

#[test]
fn lda_alone_and_lda_help_describe_lda_alike_naming_every_subcommand() {
    let bare = lda::<&str>(&[]);
    // No subcommand is a usage error, with the help.
    assert_eq!(bare.status, Some(2), "{}", describe(&bare));
    let long = lda(&["--help"]);
    let short = lda(&["-h"]);
    assert_eq!(long.status, Some(0), "{}", describe(&long));
    assert_eq!(short.status, Some(0), "{}", describe(&short));
    let text = format!("{}{}", bare.stdout, bare.stderr);
    let d = description(&text);
    assert!(!d.is_empty(), "no description:\n{text}");
    assert_eq!(d, description(&long.stdout), "lda vs lda --help");
    assert_eq!(d, description(&short.stdout), "lda vs lda -h");
    let commands = subcommands(&long.stdout);
    assert!(commands.len() >= 9, "{commands:?}");
    assert_eq!(commands, subcommands(&text));
    for c in ["derive", "check", "gains", "simulate", "paper", "replay"] {
        assert!(commands.iter().any(|x| x == c), "{c} not in {commands:?}");
    }
    for c in &commands {
        assert!(
            d.contains(&format!("`{c}`")),
            "the description does not name `{c}`:\n{d}"
        );
    }
}

/// The gains T₀, T₁, T₂ of O1 (order 3, fault in row v = 2, integral scheme) whose closed
/// loop T₀s³ + T₁s² + T₂s + 1 is (s + a)(s² + ω²)/(aω²): poles −a and ±iω.
fn o1_gains(a: f64, w: f64) -> [f64; 3] {
    // (s + a)(s² + ω²) = s³ + a s² + ω² s + a ω², divided by its constant a ω².
    let c = a * w * w;
    [1.0 / c, a / c, w * w / c]
}

fn pole_of(v: &Value) -> (f64, f64) {
    let p = v.as_array().unwrap_or_else(|| panic!("pole {v}"));
    (
        p[0].as_f64().unwrap_or_else(|| panic!("{v}")),
        p[1].as_f64().unwrap_or_else(|| panic!("{v}")),
    )
}

#[test]
fn gains_placing_poles_on_the_imaginary_axis_are_marked_marginal() {
    let mut marked = 0;
    for (a, w) in [(1.0, 1.0), (2.0, 10.0), (4.0, 10.0), (3.0, 7.0)] {
        let t = o1_gains(a, w);
        let arg = format!("d1={:e},{:e},{:e}", t[0], t[1], t[2]);
        let run = lda(&["gains", MODEL, "--from-gains", &arg, "--format", "json"]);
        if run.status == Some(2) {
            // lda-synth refuses gains whose computed pole has Re ≥ 0 exactly (rounding may
            // put ±iω on either side of the axis): then it says why.
            assert!(
                run.stderr.contains("marginally stable"),
                "{arg}: {}",
                describe(&run)
            );
            continue;
        }
        assert_eq!(run.status, Some(0), "{arg}: {}", describe(&run));
        let v: Value = serde_json::from_str(&run.stdout).unwrap_or_else(|e| panic!("{e}"));
        let o = &v["observers"][0];
        assert_eq!(o["fault"], json!("d1"));
        let poles = o["poles"].as_array().unwrap_or_else(|| panic!("{o}"));
        let status = o["pole_status"].as_array().unwrap_or_else(|| panic!("{o}"));
        assert_eq!(poles.len(), 3, "{o}");
        assert_eq!(status.len(), 3, "{o}");
        for (p, st) in poles.iter().zip(status) {
            let (re, im) = pole_of(p);
            if im.abs() < 1e-6 * w {
                assert!(
                    (re + a).abs() < 1e-9 * a,
                    "{arg}: real pole {re}, want {}",
                    -a
                );
                assert_eq!(st, &json!("stable"), "{arg}: {o}");
            } else {
                assert!((im.abs() - w).abs() < 1e-9 * w, "{arg}: {im}, want ±{w}");
                assert!(re.abs() <= 1e-9 * w, "{arg}: Re {re}");
                assert_eq!(st, &json!("marginal"), "{arg}: {o}");
            }
        }
        assert_eq!(o["marginal"], json!(true), "{o}");
        // The other observers keep the model file's (stable) poles.
        for other in v["observers"].as_array().into_iter().flatten().skip(1) {
            assert_eq!(other["marginal"], json!(false), "{other}");
            let all = other["pole_status"].as_array().into_iter().flatten();
            assert!(all.into_iter().all(|s| s == "stable"), "{other}");
        }
        let text = lda(&["gains", MODEL, "--from-gains", &arg]);
        assert_eq!(text.status, Some(0), "{}", describe(&text));
        let d1: Vec<&str> = text
            .stdout
            .lines()
            .skip_while(|l| !l.starts_with("d1:"))
            .take(2)
            .collect();
        assert!(d1[0].contains("MARGINAL"), "{}", text.stdout);
        assert!(
            d1[1].contains("marginal: on the imaginary axis"),
            "{}",
            text.stdout
        );
        marked += 1;
    }
    assert!(marked > 0, "every imaginary-axis case was refused");
    // The model file's own poles: nothing marked.
    let run = lda(&["gains", MODEL]);
    assert_eq!(run.status, Some(0), "{}", describe(&run));
    assert!(
        !run.stdout.to_lowercase().contains("marginal"),
        "{}",
        run.stdout
    );
}

/// paper-constant at 2 kHz for `duration` s with `faults`, the model by absolute path.
fn short_scenario(duration: f64, faults: Value) -> Value {
    let mut sc = read_json(&Path::new(ROOT).join("models/scenarios/paper-constant.json"));
    sc["model"] = json!(s(&Path::new(ROOT).join(MODEL)));
    sc["duration"] = json!(duration);
    sc["sample_rate"] = json!(2000.0);
    sc["plant_step"] = json!(1e-4);
    sc["faults"] = faults;
    sc
}

fn three_faults(duration: f64) -> Value {
    let f = duration / 5.0;
    json!([
        {"fault": "d1", "start": f, "end": 3.0 * f, "size": "0.02"},
        {"fault": "d2", "start": 2.0 * f, "end": 4.0 * f, "size": "0.02"},
        {"fault": "d3", "start": 3.0 * f, "end": 5.0 * f, "size": "0.2"},
    ])
}

/// metrics.json without its wall-clock times.
fn metrics_without_times(dir: &Path) -> Value {
    let mut m = read_json(&dir.join("metrics.json"));
    for k in ["run_time_s", "observer_time_s"] {
        m.as_object_mut().map(|o| o.remove(k));
    }
    m
}

#[test]
fn trace_every_thins_trace_csv_and_changes_no_metric() {
    let scratch = Scratch::new();
    let scenario = scratch.json("s.json", &short_scenario(0.5, three_faults(0.5)));
    let run = |n: &str| {
        let out = scratch.path(&format!("out-{n}"));
        let r = lda(&["simulate", &scenario, "--out", &s(&out), "--trace-every", n]);
        assert_eq!(r.status, Some(0), "{}", describe(&r));
        let trace = std::fs::read_to_string(out.join("trace.csv"))
            .unwrap_or_else(|e| panic!("trace.csv: {e}"));
        (out, trace, r.stdout)
    };
    let (full_dir, full, _) = run("1");
    let (thin_dir, thin, stdout) = run("7");
    assert!(stdout.contains("1 recorded sample in 7"), "{stdout}");

    let full: Vec<&str> = full.lines().collect();
    let thin: Vec<&str> = thin.lines().collect();
    // 0.5 s at 2 kHz: 1001 samples, of which rows 0, 7, 14, … are written.
    assert_eq!(full.len(), 1 + 1001);
    assert_eq!(thin.len(), 1 + 1001_usize.div_ceil(7));
    assert_eq!(thin[0], full[0], "header");
    for (i, row) in thin[1..].iter().enumerate() {
        assert_eq!(*row, full[1 + 7 * i], "row {i} of the thinned trace");
    }
    assert_eq!(
        metrics_without_times(&full_dir),
        metrics_without_times(&thin_dir)
    );
    let summary = |d: &Path| {
        let t = std::fs::read_to_string(d.join("summary.txt")).unwrap_or_else(|e| panic!("{e}"));
        // The first line has the run time.
        t.lines().skip(1).collect::<Vec<_>>().join("\n")
    };
    assert_eq!(summary(&full_dir), summary(&thin_dir));
    // 0 is refused as an option error.
    let r = lda(&[
        "simulate",
        &scenario,
        "--out",
        &s(&scratch.path("z")),
        "--trace-every",
        "0",
    ]);
    assert_eq!(r.status, Some(2), "{}", describe(&r));
}

#[test]
fn a_run_without_an_active_fault_warns_instead_of_printing_rms_rel() {
    let scratch = Scratch::new();
    let scenario = scratch.json("s.json", &short_scenario(0.3, json!([])));
    let out = scratch.path("out");
    let r = lda(&["simulate", &scenario, "--out", &s(&out)]);
    assert_eq!(r.status, Some(0), "{}", describe(&r));
    assert!(
        r.stdout
            .contains("no fault is active in this run: rms_rel is not defined"),
        "{}",
        r.stdout
    );
    assert!(!r.stdout.contains("rms_rel 0.000%"), "{}", r.stdout);
    // The largest fault-free |estimate| of the run is named, as metrics.json has it.
    let m = read_json(&out.join("metrics.json"));
    let mut worst = (0.0f64, String::new());
    for (v, faults) in m["variants"].as_object().into_iter().flatten() {
        for (f, fm) in faults.as_object().into_iter().flatten() {
            assert_eq!(fm["size"], json!(0.0), "{v} {f}");
            let x = fm["fault_free_max"]
                .as_f64()
                .unwrap_or_else(|| panic!("{fm}"));
            if x > worst.0 {
                worst = (x, format!("({v} {f})"));
            }
        }
    }
    assert!(
        r.stdout.contains("fault-free error max") && r.stdout.contains(&worst.1),
        "{worst:?}\n{}",
        r.stdout
    );
    // A fault that is not active beside one that is: only the active one has rms_rel.
    let one = json!([{"fault": "d2", "start": 0.1, "end": 0.25, "size": "0.02"}]);
    let scenario = scratch.json("one.json", &short_scenario(0.3, one));
    let r = lda(&["simulate", &scenario, "--out", &s(&scratch.path("one"))]);
    assert_eq!(r.status, Some(0), "{}", describe(&r));
    assert!(!r.stdout.contains("no fault is active"), "{}", r.stdout);
    for line in r
        .stdout
        .lines()
        .filter(|l| l.contains(" d1:") || l.contains(" d3:"))
    {
        assert!(line.contains("not active (rms_rel not defined)"), "{line}");
    }
    assert!(
        r.stdout.lines().any(|l| l.contains("exact  d2: rms_rel")),
        "{}",
        r.stdout
    );
}

/// A models folder for `lda paper` of the paper's files and the encoder scenarios, every
/// scenario `duration` s long (the paper's at 2 kHz).
fn short_models(dir: &Path, duration: f64) -> PathBuf {
    let short = short_scenario(duration, three_faults(duration));
    let files = ["servo.json", "servo.paper.json", "servo-encoder.json"];
    cli::models_folder(dir, &files, &cli::PAPER_SCENARIOS, |n| {
        cli::shortened(n, &short)
    })
}

#[test]
fn lda_paper_labels_every_run_counts_them_and_writes_no_second_trace() {
    let scratch = Scratch::new();
    let models = short_models(scratch.dir.path(), 0.3);
    let out = scratch.path("paper-out");
    let run = lda(&["paper", "--models", &s(&models), "--out", &s(&out)]);
    assert_eq!(run.status, Some(0), "{}", describe(&run));
    // In a pipe: no bar, one line per run, numbered 1..N of N, each label once.
    let lines: Vec<&str> = run.stderr.lines().collect();
    // The runtime and generated runs of both scenarios, the 1 kHz sweep, two encoder sets.
    let n = 4 + 1 + 2;
    assert_eq!(lines.len(), n, "{}", run.stderr);
    let mut labels = Vec::new();
    for (i, l) in lines.iter().enumerate() {
        let head = format!("[{}/{n}] ", i + 1);
        assert!(l.starts_with(&head), "{l}");
        let (label, time) = l[head.len()..]
            .rsplit_once(": done in ")
            .unwrap_or_else(|| panic!("{l}"));
        assert!(time.ends_with(" s"), "{l}");
        assert!(!labels.contains(&label), "{label} twice");
        labels.push(label);
    }
    for want in [
        "paper-constant (runtime observers)",
        "paper-constant (generated observers)",
        "paper-variable (runtime observers)",
        "paper-variable (generated observers)",
        "paper-constant, sample rate 1 kHz (exact observers)",
    ] {
        assert!(labels.contains(&want), "{want} not in {labels:?}");
    }
    // The summaries say whose they are; one overall line.
    for want in [
        "scenario paper-constant (runtime observers): run time",
        "scenario paper-constant (generated observers): run time",
    ] {
        assert!(run.stdout.contains(want), "{want}\n{}", run.stdout);
    }
    assert!(
        run.stdout.contains(&format!("lda paper: {n} runs in ")),
        "{}",
        run.stdout
    );
    for name in ["paper-constant", "paper-variable"] {
        let runtime = out.join(name);
        let generated = out.join(format!("{name}-generated"));
        for f in ["trace.csv", "metrics.json", "summary.txt", "overview.png"] {
            assert!(runtime.join(f).is_file(), "{name}/{f}");
        }
        for f in ["metrics.json", "summary.txt", "comparison.json"] {
            assert!(generated.join(f).is_file(), "{name}-generated/{f}");
        }
        assert!(
            !generated.join("trace.csv").exists(),
            "{name}-generated/trace.csv"
        );
        let c = read_json(&generated.join("comparison.json"));
        assert_eq!(c["identical"], json!(true), "{c}");
        assert_eq!(c["worst_relative_difference"], json!(0.0), "{c}");
        assert_eq!(c["samples"]["runtime"], json!(601), "{c}");
        // The default --trace-every 10: samples 0, 10, …, 600 of the 601.
        let trace =
            std::fs::read_to_string(runtime.join("trace.csv")).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(trace.lines().count(), 1 + 61, "{name}/trace.csv");
        // The metrics of both runs are the same (the observers agree to the bit).
        assert_eq!(
            metrics_without_times(&runtime),
            metrics_without_times(&generated)
        );
    }
}
