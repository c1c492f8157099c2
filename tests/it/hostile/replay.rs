//! `lda replay` as a hostile user runs it: values that stop being finite, variants listed
//! twice, instance names that are no folder, more instances than open files. Each gets its
//! documented exit status (2 bad input, 4 numerical failure) and a message naming the cause;
//! nothing is written on bad input; `replay.json` names the output folder.

use crate::cli::{assert_status, describe, has, input_error, lda, Run, Scratch};
use serde_json::{json, Value};

/// A 2 kHz log of the servo's outputs and voltage, `rows` rows, smooth and bounded; row
/// `bad` (1-based, if any) has the voltage `u_bad`.
fn log(dir: &Scratch, rows: usize, bad: Option<(usize, f64)>) -> String {
    let mut text = String::from("t,ya,yv,yi,u\n");
    for k in 0..rows {
        let t = k as f64 / 2000.0;
        let mut u = 0.5 * (3.0 * t).sin();
        if let Some((row, v)) = bad {
            if row == k + 1 {
                u = v;
            }
        }
        let (a, v, i) = (0.1 * t.sin(), 0.1 * t.cos(), 0.01 * (2.0 * t).sin());
        text += &format!("{t:?},{a:?},{v:?},{i:?},{u:?}\n");
    }
    dir.text("log.csv", &text)
}

/// The servo's channels from the columns of [`log`].
fn mapping() -> Value {
    json!({
        "outputs": {"a_g": "ya", "a_m_dot": "yv", "I": "yi"},
        "inputs": {"u": "u"},
        "signals": {"q1": "0", "q1_dot": "0", "q3": "0", "q3_dot": "0", "q3_ddot": "0"}
    })
}

fn replay(log: &str, map: &str, out: &str, extra: &[&str]) -> Run {
    let mut args = vec![
        "replay",
        "models/servo.json",
        log,
        "--map",
        map,
        "--out",
        out,
    ];
    args.extend(["--no-figures"]);
    args.extend(extra);
    lda(&args)
}

#[test]
fn a_value_that_stops_being_finite_is_a_numerical_failure_naming_row_and_channel() {
    let dir = Scratch::new();
    // Row 50: u = 1e300, scaled by 1e10 past the largest f64.
    let log = log(&dir, 200, Some((50, 1e300)));
    let mut m = mapping();
    m["inputs"]["u"] = json!({"column": "u", "scale": 1e10});
    let map = dir.json("map.json", &m);
    let out = dir.path("out").display().to_string();
    let run = replay(&log, &map, &out, &[]);
    assert_status(&run, 4);
    has(
        &run.stderr,
        &["row 50", "t = 0.0245 s", "the input u", "inf"],
    );
    assert!(!dir.path("out").exists(), "{}", describe(&run));

    // 1e308 itself is finite: the observers' estimates are what stop being finite.
    let log = self::log(&dir, 200, Some((50, 1e308)));
    let map = dir.json("map.json", &mapping());
    let run = replay(&log, &map, &out, &[]);
    assert_status(&run, 4);
    has(&run.stderr, &["observer's", "of instance servo"]);
}

#[test]
fn a_variant_listed_twice_is_refused() {
    let dir = Scratch::new();
    let log = log(&dir, 20, None);
    let map = dir.json("map.json", &mapping());
    let out = dir.path("out").display().to_string();
    let line = input_error(&replay(
        &log,
        &map,
        &out,
        &["--variants", "exact,frozen,exact"],
    ));
    has(&line, &["--variants", "`exact` is listed twice"]);
    assert!(!dir.path("out").exists());
}

#[test]
fn replay_json_names_the_output_folder() {
    let dir = Scratch::new();
    let log = log(&dir, 40, None);
    let mut m = mapping();
    m["instances"] = json!([{"name": "j1"}, {"name": "j2"}]);
    let map = dir.json("map.json", &m);
    let out = dir.path("out");
    let run = replay(&log, &map, &out.display().to_string(), &[]);
    assert_status(&run, 0);
    let text = std::fs::read_to_string(out.join("replay.json")).expect("replay.json");
    let v: Value = serde_json::from_str(&text).expect("json");
    for (k, j) in ["j1", "j2"].iter().enumerate() {
        assert_eq!(v["instances"][k]["dir"], json!(out.join(j)), "{text}");
    }
    assert!(!text.contains("lda-staging"), "{text}");
}

#[test]
fn a_bad_instance_name_is_bad_input_at_its_path_before_anything_is_written() {
    let dir = Scratch::new();
    let log = log(&dir, 20, None);
    let out = dir.path("out");
    let long = "j".repeat(300);
    for (k, bad) in [
        "a/b",
        "",
        "..",
        "replay.json",
        "x\u{0}y",
        long.as_str(),
        "J1",
    ]
    .iter()
    .enumerate()
    {
        let mut m = mapping();
        m["instances"] = json!([{"name": "j1"}, {"name": bad}]);
        let map = dir.json(&format!("map{k}.json"), &m);
        let line = input_error(&replay(&log, &map, &out.display().to_string(), &[]));
        has(
            &line,
            &["$.instances[1].name", "cannot name an instance's folder"],
        );
        assert!(!out.exists(), "{line}");
    }
}

#[test]
fn more_instances_than_the_limit_are_refused_before_the_run() {
    let dir = Scratch::new();
    let log = log(&dir, 20, None);
    let mut m = mapping();
    let names: Vec<Value> = (0..20_000)
        .map(|k| json!({"name": format!("j{k}")}))
        .collect();
    m["instances"] = Value::Array(names);
    let map = dir.json("map.json", &m);
    let out = dir.path("out");
    let line = input_error(&replay(&log, &map, &out.display().to_string(), &[]));
    has(&line, &["20000 instances", "--max-instances 1000"]);
    assert!(!out.exists());
}

#[test]
fn more_instances_than_open_files_run_in_passes() {
    // 300 instances under a limit of 256 open files: one pass holding every instance's
    // estimates file open would need more than 256; passes of 64 need about 70.
    let dir = Scratch::new();
    let log = log(&dir, 50, None);
    let mut m = mapping();
    let n = 300;
    let names: Vec<Value> = (0..n).map(|k| json!({"name": format!("j{k}")})).collect();
    m["instances"] = Value::Array(names);
    let map = dir.json("map.json", &m);
    let out = dir.path("out");
    let bin = env!("CARGO_BIN_EXE_lda");
    let script = format!(
        "ulimit -n 256 && exec '{bin}' replay models/servo.json '{log}' --map '{map}' \
         --out '{}' --no-figures --max-instances {n}",
        out.display()
    );
    let run: Run = std::process::Command::new("sh")
        .arg("-c")
        .arg(&script)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("sh")
        .into();
    assert_status(&run, 0);
    assert!(
        !run.stderr.contains("Too many open files"),
        "{}",
        describe(&run)
    );
    has(&run.stderr, &["300 instances in 5 passes"]);
    let text = std::fs::read_to_string(out.join("replay.json")).expect("replay.json");
    let v: Value = serde_json::from_str(&text).expect("json");
    assert_eq!(v["instances"].as_array().map(Vec::len), Some(n));
    // Every instance replayed every sample: its estimates have a header and 50 rows.
    for k in [0, 63, 64, 299] {
        let est = std::fs::read_to_string(out.join(format!("j{k}/estimates.csv"))).expect("est");
        assert_eq!(est.lines().count(), 51, "j{k}");
    }
}
