//! Hostile input to the `lda` binary (issue 12): no silent wrong answer, no hang, no panic.
//!
//! Every run has a deadline (a run that blocks is killed and fails the test). Bad input gives
//! exit status 2, nothing on stdout and one line `lda: …` on stderr naming the file, the JSON
//! path (with line and column where the JSON text is at fault) and the limit or the cause.
//! Bad files are `models/servo.json`, `models/servo.paper.json` or a scenario changed in one
//! place and written into a temporary directory; expected lines and columns are computed from
//! the planted text.

use serde_json::{json, Value};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const MODEL: &str = "models/servo.json";
const REFERENCE: &str = "models/servo.paper.json";
const SCENARIO: &str = "models/scenarios/paper-constant.json";
/// The default input limit, as the messages print it.
const LIMIT: &str = "4194304 bytes (4 MiB)";
/// Longer than any run here takes; a run still going then is taken to hang.
const DEADLINE: Duration = Duration::from_secs(120);

/// What to give a run on standard input.
enum Stdin {
    Nothing,
    Text(String),
    File(PathBuf),
}

use crate::cli;
use cli::{
    assert_status, command, cut, derive_error, describe, has, input_error, load, s, text_of, Run,
    Scratch,
};

/// Run `lda args` from the package directory, killing it at the deadline.
fn lda_with<S: AsRef<std::ffi::OsStr>>(args: &[S], stdin: Stdin) -> Run {
    let started = Instant::now();
    let mut cmd = command();
    cmd.args(args).stdout(Stdio::piped()).stderr(Stdio::piped());
    cmd.stdin(match &stdin {
        Stdin::Nothing => Stdio::null(),
        Stdin::Text(_) => Stdio::piped(),
        Stdin::File(p) => Stdio::from(std::fs::File::open(p).expect("open the stdin file")),
    });
    let mut child = cmd.spawn().expect("cannot run the lda binary");
    let feeder = match (stdin, child.stdin.take()) {
        // The child may stop reading early (at the limit): a broken pipe is expected.
        (Stdin::Text(text), Some(mut pipe)) => Some(std::thread::spawn(move || {
            let _ = pipe.write_all(text.as_bytes());
        })),
        _ => None,
    };
    let out = drain(&mut child);
    let status = wait(&mut child, started);
    if let Some(f) = feeder {
        let _ = f.join();
    }
    let (stdout, stderr) = out();
    Run {
        status,
        stdout,
        stderr,
    }
}

fn lda<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> Run {
    lda_with(args, Stdin::Nothing)
}

/// Reads stdout and stderr on threads (so that a full pipe cannot stall the child).
fn drain(child: &mut Child) -> impl FnOnce() -> (String, String) {
    let read = |pipe: Option<Box<dyn Read + Send>>| {
        std::thread::spawn(move || {
            let mut bytes = Vec::new();
            if let Some(mut p) = pipe {
                let _ = p.read_to_end(&mut bytes);
            }
            String::from_utf8_lossy(&bytes).into_owned()
        })
    };
    let out = read(
        child
            .stdout
            .take()
            .map(|p| Box::new(p) as Box<dyn Read + Send>),
    );
    let err = read(
        child
            .stderr
            .take()
            .map(|p| Box::new(p) as Box<dyn Read + Send>),
    );
    move || {
        let text = |h: std::thread::JoinHandle<String>| h.join().unwrap_or_default();
        (text(out), text(err))
    }
}

/// The exit status, or a failed test if the child runs past the deadline.
fn wait(child: &mut Child, started: Instant) -> Option<i32> {
    loop {
        if let Some(status) = child.try_wait().expect("wait for lda") {
            return status.code();
        }
        if started.elapsed() > DEADLINE {
            let _ = child.kill();
            let _ = child.wait();
            panic!("lda did not finish within {DEADLINE:?}: it blocks");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// `text` with `insert` put right after the first occurrence of `anchor`; returns the new
/// text and the 1-based line of the anchor's end.
fn plant(text: &str, anchor: &str, insert: &str) -> (String, usize) {
    let at = text.find(anchor).expect("anchor in the file") + anchor.len();
    let before = &text[..at];
    let line = before.matches('\n').count() + 1;
    (format!("{before}{insert}{}", &text[at..]), line)
}

// ---------------------------------------------------------------------------------------------
// 1. Size limit, regular files only, `-` for standard input
// ---------------------------------------------------------------------------------------------

#[test]
fn a_model_file_over_the_limit_is_refused_before_it_is_read() {
    let scratch = Scratch::new();
    let big = scratch.sized("big.json", 100 << 20);
    let run = lda(&["derive", big.as_str()]);
    let line = input_error(&run);
    has(&line, &[&big, "too large", "104857600 bytes", LIMIT]);
    // Refused from its size: reading and parsing 100 MB would take seconds.

    // One byte over the limit, as the reference of `check`.
    let over = scratch.sized("reference.json", (4 << 20) + 1);
    let line = input_error(&lda(&["check", MODEL, "--reference", over.as_str()]));
    has(&line, &[&over, "4194305 bytes", LIMIT]);
}

#[test]
fn a_scenario_file_over_the_limit_is_refused() {
    let scratch = Scratch::new();
    let big = scratch.sized("scenario.json", 5 << 20);
    let out = s(&scratch.path("out"));
    let line = input_error(&lda(&["simulate", big.as_str(), "--out", out.as_str()]));
    has(&line, &[&big, "too large", "5242880 bytes", LIMIT]);
}

#[cfg(unix)]
#[test]
fn dev_zero_is_refused_at_once() {
    if !Path::new("/dev/zero").exists() {
        eprintln!("no /dev/zero: skipped");
        return;
    }
    let run = lda(&["derive", "/dev/zero"]);
    let line = input_error(&run);
    has(
        &line,
        &[
            "/dev/zero",
            "cannot read a character device",
            "regular files",
        ],
    );
}

#[test]
fn a_fifo_is_refused_without_blocking() {
    let scratch = Scratch::new();
    let fifo = s(&scratch.path("model.json"));
    let made = Command::new("mkfifo").arg(&fifo).status();
    if !made.is_ok_and(|st| st.success()) {
        eprintln!("mkfifo is not available: skipped");
        return;
    }
    // Opening a FIFO without a writer blocks: `wait` fails the test at the deadline.
    let line = input_error(&lda(&["derive", fifo.as_str()]));
    has(
        &line,
        &[
            &fifo,
            "cannot read a FIFO (named pipe)",
            "`-` for standard input",
        ],
    );
}

#[test]
fn a_directory_is_refused() {
    let scratch = Scratch::new();
    let dir = s(scratch.dir.path());
    let line = input_error(&lda(&["gains", dir.as_str()]));
    has(&line, &[&dir, "cannot read a directory"]);
}

#[test]
fn dash_reads_a_model_from_standard_input() {
    let run = lda_with(&["derive", "-"], Stdin::Text(text_of(MODEL)));
    assert_status(&run, 0);
    assert!(
        run.stdout.contains("model servo (<stdin>)"),
        "{}",
        describe(&run)
    );
    let from_file = lda(&["derive", MODEL]);
    assert_status(&from_file, 0);
    // The same derivation: only the file name differs.
    assert_eq!(run.stdout.replace("<stdin>", MODEL), from_file.stdout);

    let run = lda_with(
        &["gains", "-", "--format", "json"],
        Stdin::Text(text_of(MODEL)),
    );
    assert_status(&run, 0);
    let run = lda_with(
        &["derive", "-", "--emit", "rust"],
        Stdin::Text(text_of(MODEL)),
    );
    assert_status(&run, 0);
    assert!(run.stdout.contains("pub mod servo"), "{}", describe(&run));
    // No file to include from standard input.
    assert!(!run.stdout.contains("include_bytes"), "{}", describe(&run));
}

#[test]
fn standard_input_is_read_with_the_same_limit() {
    let run = lda_with(&["derive", "-"], Stdin::File("/dev/zero".into()));
    let line = input_error(&run);
    has(&line, &["<stdin>", "too large", LIMIT]);

    // A model followed by 5 MB of spaces: valid JSON, but over the limit.
    let padded = text_of(MODEL) + &" ".repeat(5 << 20);
    let line = input_error(&lda_with(&["derive", "-"], Stdin::Text(padded)));
    has(&line, &["<stdin>", "more than the limit of", LIMIT]);

    // Errors inside name standard input as the file.
    let mut m = load(MODEL);
    m["F"][1][1] = json!("-(k_vg + hh)/H");
    let line = input_error(&lda_with(&["derive", "-"], Stdin::Text(m.to_string())));
    has(&line, &["<stdin>: $.F[1][1]", "unknown name `hh`"]);
}

#[test]
fn dash_reads_a_reference_from_standard_input() {
    let run = lda_with(
        &["check", MODEL, "--reference", "-"],
        Stdin::Text(text_of(REFERENCE)),
    );
    assert_status(&run, 0);
    assert!(
        run.stdout.contains("reference <stdin>"),
        "{}",
        describe(&run)
    );
    // Standard input holds one file.
    let line = input_error(&lda_with(
        &["check", "-", "--reference", "-"],
        Stdin::Text(text_of(MODEL)),
    ));
    has(&line, &["both be `-`"]);
}

/// The paper's constant-fault scenario, 20 ms long, with its model given as `model`.
fn short_scenario(model: &str) -> Value {
    let mut sc = load(SCENARIO);
    sc["duration"] = json!(0.02);
    sc["model"] = json!(model);
    sc
}

#[test]
fn a_scenario_from_standard_input_resolves_its_model_against_the_current_directory() {
    let scratch = Scratch::new();
    let out = scratch.path("out");
    let args = ["simulate", "-", "--out", &s(&out)];
    // The run's directory is the package's: `models/servo.json` is found from there.
    let run = lda_with(&args, Stdin::Text(short_scenario(MODEL).to_string()));
    assert_status(&run, 0);
    assert!(out.join("metrics.json").is_file(), "{}", describe(&run));

    // `../servo.json` is right from the scenario's folder, not from the current directory.
    let run = lda_with(
        &args,
        Stdin::Text(short_scenario("../servo.json").to_string()),
    );
    let line = input_error(&run);
    has(&line, &["../servo.json", "cannot read the file"]);

    // Its `model` cannot be standard input as well.
    let line = input_error(&lda_with(
        &args,
        Stdin::Text(short_scenario("-").to_string()),
    ));
    has(&line, &["<stdin>: $.model", "`-`"]);
}

// ---------------------------------------------------------------------------------------------
// 2. Repeated JSON keys, in every kind of file
// ---------------------------------------------------------------------------------------------

#[test]
fn a_repeated_parameter_in_a_model_is_refused_at_its_line_and_column() {
    let scratch = Scratch::new();
    // A second `c` before the real one: a JSON parser would keep the last, silently.
    let planted = "\n    \"c\": { \"value\": 1.0 },";
    let (text, _) = plant(&text_of(MODEL), "\"parameters\": {", planted);
    let path = scratch.text("model.json", &text);
    let line = input_error(&lda(&["derive", path.as_str()]));
    // At the second `c`, the original, just after the key (its closing quote).
    let (at_line, at_col) = position(&text, "\"c\":", 1);
    has(
        &line,
        &[
            &path,
            &format!("line {at_line}"),
            "$.parameters.c",
            &format!("column {}", at_col + 2),
            "duplicate key `c`",
        ],
    );
}

/// 1-based (line, column) of the `nth` (0-based) occurrence of `needle` in `text`.
fn position(text: &str, needle: &str, nth: usize) -> (usize, usize) {
    let at = text
        .match_indices(needle)
        .nth(nth)
        .map(|(i, _)| i)
        .expect("the needle in the text");
    let before = &text[..at];
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (before.matches('\n').count() + 1, column)
}

#[test]
fn a_repeated_key_in_a_reference_file_is_refused() {
    let scratch = Scratch::new();
    // O1's `N` given twice.
    let (text, _) = plant(
        &text_of(REFERENCE),
        "\"N\": ",
        "[\"1\", \"0\", \"0\"], \"N\": ",
    );
    let path = scratch.text("reference.json", &text);
    let line = input_error(&lda(&["check", MODEL, "--reference", path.as_str()]));
    has(
        &line,
        &[
            &path,
            "$.observers[0].N",
            "duplicate key `N`",
            "line ",
            "column ",
        ],
    );
}

#[test]
fn a_repeated_key_in_a_scenario_file_is_refused() {
    let scratch = Scratch::new();
    let (text, line_no) = plant(&text_of(SCENARIO), "\"signals\": {", " \"q3\": \"0\",");
    let path = scratch.text("scenario.json", &text);
    let out = s(&scratch.path("out"));
    let line = input_error(&lda(&["simulate", path.as_str(), "--out", out.as_str()]));
    // The original `q3` comes after the planted one, on a later line.
    has(&line, &[&path, "$.signals.q3", "duplicate key `q3`"]);
    let at: usize = line
        .split("line ")
        .nth(1)
        .and_then(|r| r.split(':').next())
        .and_then(|n| n.parse().ok())
        .expect("a line number");
    assert!(at > line_no, "{line}");
}

#[test]
fn a_repeated_key_deep_in_a_model_is_refused_with_its_path() {
    let scratch = Scratch::new();
    // In the first fault: `regressor` twice.
    let (text, line_no) = plant(
        &text_of(MODEL),
        "\"regressor\": \"-sign(a_g_dot)/H\",",
        " \"regressor\": \"0\",",
    );
    let path = scratch.text("model.json", &text);
    let line = input_error(&lda(&["derive", path.as_str()]));
    has(
        &line,
        &[
            &path,
            &format!("line {line_no}"),
            "$.faults[0].regressor",
            "duplicate key `regressor`",
        ],
    );
}

// ---------------------------------------------------------------------------------------------
// 3. Duplicate outputs, regressors identically zero, cycles of signal derivatives
// ---------------------------------------------------------------------------------------------

#[test]
fn an_output_named_twice_is_refused() {
    derive_error(
        |m| m["outputs"] = json!(["a_g", "a_g", "I"]),
        &["$.outputs[1]", "`a_g`", "more than once"],
    );
}

#[test]
fn a_regressor_identically_zero_is_refused() {
    derive_error(
        |m| m["faults"][0]["regressor"] = json!("0"),
        &[
            "$.faults[0].regressor",
            "identically zero",
            "`0`",
            "cannot be identified",
        ],
    );
    derive_error(
        |m| m["faults"][2]["regressor"] = json!("I/L - I/L"),
        &["$.faults[2].regressor", "identically zero", "`I/L - I/L`"],
    );
    // Through a named expression.
    derive_error(
        |m| {
            m["expressions"]["Z"] = json!({ "expr": "0*H" });
            m["faults"][1]["regressor"] = json!("-sign(a_m_dot)*Z");
        },
        &["$.faults[1].regressor", "identically zero"],
    );
    // Zero at the operating point only is fine: a_g_dot = 0 there.
    let scratch = Scratch::new();
    let mut m = load(MODEL);
    m["states"][1]["value"] = json!(0.0);
    let path = scratch.json("model.json", &m);
    assert_status(&lda(&["derive", path.as_str()]), 0);
}

#[test]
fn a_cycle_of_signal_derivatives_is_refused_and_named() {
    derive_error(
        |m| m["signals"]["q1_dot"]["derivative"] = json!("q1"),
        &["$.signals.q1.derivative", "cycle", "q1 → q1_dot → q1"],
    );
    derive_error(
        |m| m["signals"]["q3_ddot"]["derivative"] = json!("q3_dot"),
        &["$.signals.q3_dot.derivative", "q3_dot → q3_ddot → q3_dot"],
    );
}

// ---------------------------------------------------------------------------------------------
// 4. Long chains of named expressions
// ---------------------------------------------------------------------------------------------

/// A one-state model whose F uses `top` times the signal `s` (with derivative `sd`), so
/// that the Φ̇x correction differentiates through the named expressions.
fn chain_model(expressions: Value, top: &str) -> Value {
    json!({
        "name": "chain",
        "states": [{ "name": "x" }, { "name": "y" }],
        "outputs": ["x"],
        "parameters": { "p": { "value": 2.0 } },
        "signals": { "s": { "value": 1.0, "derivative": "sd" }, "sd": { "value": 0.0 } },
        "expressions": expressions,
        "F": [[0, format!("{top}*s")], [0, 0]],
        "B": ["0", format!("sign({top})*y")],
        "faults": [{ "name": "d", "enters": "y", "size": "dy", "regressor": "1" }]
    })
}

/// `n` named expressions `{prefix}1 … {prefix}n`, each the previous one (the first `first`).
fn chain(prefix: &str, n: usize, first: &str) -> Vec<(String, Value)> {
    (1..=n)
        .map(|k| {
            let expr = if k == 1 {
                first.to_string()
            } else {
                format!("{prefix}{}", k - 1)
            };
            (format!("{prefix}{k}"), json!({ "expr": expr }))
        })
        .collect()
}

fn object(items: Vec<(String, Value)>) -> Value {
    Value::Object(items.into_iter().collect())
}

#[test]
fn a_chain_of_100000_named_expressions_is_refused_quickly() {
    let scratch = Scratch::new();
    let exprs = object(chain("e", 100_000, "p*s"));
    let text = serde_json::to_string(&chain_model(exprs, "e100000")).expect("JSON");
    assert!(text.len() < 4 << 20, "under the size limit: {}", text.len());
    let path = scratch.text("chain.json", &text);
    let run = lda(&["derive", path.as_str()]);
    let line = input_error(&run);
    // e1 = p*s is 2 deep, each use one more.
    has(
        &line,
        &[
            &path,
            "$.expressions.e1000.expr",
            "1001 levels",
            "limit of 1000",
        ],
    );
}

#[test]
fn a_chain_at_the_depth_limit_is_derived_without_stack_overflow() {
    let scratch = Scratch::new();
    // e999 is 1000 deep: the Φ̇x correction differentiates through all 999.
    let exprs = object(chain("e", 999, "p*s"));
    let path = scratch.json("chain.json", &chain_model(exprs, "e999"));
    let run = lda(&["derive", path.as_str(), "--symbolic"]);
    assert_status(&run, 0);
    assert!(run.stdout.contains("e999_dot = p*sd"), "{}", describe(&run));
}

#[test]
fn a_chain_using_the_previous_expression_twice_is_refused_before_it_grows() {
    // e_k = e_{k-1}*e_{k-1}: written out, e_k has 2^k − 1 operations.
    let mut items = chain("e", 60, "p*s");
    for (k, item) in items.iter_mut().enumerate().skip(1) {
        item.1 = json!({ "expr": format!("e{k}*e{k}") });
    }
    let scratch = Scratch::new();
    let path = scratch.json("doubling.json", &chain_model(object(items), "e60"));
    let run = lda(&["derive", path.as_str()]);
    let line = input_error(&run);
    // e1 = p*s has 3 nodes, e_k 2^(k+1) − 1: e13 has 16383.
    has(
        &line,
        &[
            "$.expressions.e13.expr",
            "16383 operations",
            "limit of 10000",
        ],
    );
}

// The time of validating long chains (linear in their number) is measured by
// `cargo bench --bench model_reading`, not here: tests never time things.

// ---------------------------------------------------------------------------------------------
// 5. `check` compares entries that are zero in closed form as zero
// ---------------------------------------------------------------------------------------------

/// `check` of the paper's reference with t = 78.541 s added to its trajectory, changed by
/// `change`.
fn check_at_78(change: impl FnOnce(&mut Value)) -> Run {
    let scratch = Scratch::new();
    let mut r = load(REFERENCE);
    r["trajectory"]["times"]
        .as_array_mut()
        .expect("times")
        .push(json!(78.541));
    change(&mut r);
    let path = scratch.json("reference.json", &r);
    lda(&[
        "check",
        MODEL,
        "--reference",
        path.as_str(),
        "--format",
        "json",
    ])
}

#[test]
fn entries_zero_in_closed_form_are_compared_as_zero() {
    // There the numeric O1 has Φ₃₂ ≈ 1e-12, M*₃₁ ≈ -7e-9, B*₃ ≈ -1e-11 where the printed
    // and the derived closed forms are 0.
    let run = check_at_78(|_| {});
    assert_status(&run, 0);
    let out: Value = serde_json::from_str(&run.stdout).expect("check JSON");
    assert_eq!(out["passed"], true);
    let diffs = out["differences"].as_array().expect("differences");
    // Only the two errata of the paper.
    assert_eq!(diffs.len(), 2, "{}", cut(&run.stdout));
    assert!(
        diffs.iter().all(|d| d["matrix"] == "Mstar"),
        "{}",
        cut(&run.stdout)
    );
}

#[test]
fn a_printed_nonzero_against_a_zero_closed_form_is_still_a_difference() {
    // Φ₃₂ of O1 printed 0.001 where the derived closed form is 0.
    let run = check_at_78(|r| r["observers"][0]["Phi"][2][1] = json!("0.001"));
    assert_status(&run, 1);
    let out: Value = serde_json::from_str(&run.stdout).expect("check JSON");
    let diffs = out["differences"].as_array().expect("differences");
    let phi32 = diffs
        .iter()
        .find(|d| d["matrix"] == "Phi" && d["row"] == 3 && d["col"] == 2)
        .unwrap_or_else(|| panic!("Φ₃₂ not listed: {}", cut(&run.stdout)));
    assert_eq!(phi32["derived_sym"], "0");
    // The derived values are exact zeros, not the synthesis' rounding.
    let derived = phi32["derived"].as_array().expect("derived values");
    assert!(derived.iter().all(|v| v.as_f64() == Some(0.0)), "{phi32}");
}
