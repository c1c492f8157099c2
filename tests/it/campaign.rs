//! `lda campaign` end to end, on a 2 s cut of `models/scenarios/servo-encoder-4khz.json`:
//! a campaign run as one job and as four shards merged gives the same summary byte for
//! byte; `--runs` and `--seed` override the file; bad files, options and merges give exit
//! status 2 with one line naming what is wrong; `--help` points to the format.

use serde_json::{json, Value};
use std::path::Path;

use crate::cli;
use cli::{assert_status, has, input_error, lda, load, s, Scratch};

/// The 4 kHz servo-encoder scenario cut to 2 s, d1 and d3 on [0.5, 2) s, its model by
/// absolute path, and a campaign of 4 runs drawing the current noise and d3's size.
fn scratch() -> Scratch {
    let scratch = Scratch::new();
    let mut sc = load("models/scenarios/servo-encoder-4khz.json");
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/servo-encoder.json");
    sc["model"] = json!(s(&model));
    sc["duration"] = json!(2.0);
    sc["faults"] = json!([
        { "fault": "d1", "start": 0.5, "end": 2.0, "size": "0.02" },
        { "fault": "d3", "start": 0.5, "end": 2.0, "size": "0.2" }
    ]);
    scratch.json("scenario.json", &sc);
    scratch.json("campaign.json", &campaign());
    scratch
}

fn campaign() -> Value {
    json!({
        "name": "cut",
        "scenario": "scenario.json",
        "runs": 3,
        "seed": 5,
        "sensors": { "a_g": { "quantum": 4.79e-5 }, "I": { "noise": { "uniform": [0.005, 0.02] } } },
        "faults": { "d3": { "size": { "uniform": [0.1, 0.3] } } }
    })
}

fn text(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn four_shards_merged_give_the_summary_of_one_job() {
    let t = scratch();
    let file = s(&t.path("campaign.json"));
    // --runs and --seed override the file's 3 and 5.
    let over = ["--runs", "4", "--seed", "9"];
    let one = s(&t.path("one"));
    let run = lda(&[
        &["campaign", file.as_str(), "--out", one.as_str()][..],
        &over,
    ]
    .concat());
    assert_status(&run, 0);
    has(
        &run.stdout,
        &[
            "campaign cut: 4 runs, 0 stopped",
            "exact  d3: rms_rel p05",
            "wrote",
        ],
    );
    let mut shards = Vec::new();
    for i in 1..=4 {
        let dir = s(&t.path(&format!("shard{i}")));
        let shard = format!("{i}/4");
        let args = [
            &[
                "campaign",
                file.as_str(),
                "--shard",
                shard.as_str(),
                "--out",
                dir.as_str(),
            ][..],
            &over,
        ]
        .concat();
        assert_status(&lda(&args), 0);
        shards.push(dir);
    }
    let merged = s(&t.path("merged"));
    let mut args = vec!["campaign", "merge"];
    args.extend(shards.iter().rev().map(String::as_str));
    args.extend(["--out", merged.as_str()]);
    let run = lda(&args);
    assert_status(&run, 0);
    has(&run.stdout, &["merged 4 runs of 4 folders"]);
    for name in ["summary.json", "summary.txt", "runs.jsonl"] {
        let (a, b) = (
            text(&t.path("one").join(name)),
            text(&t.path("merged").join(name)),
        );
        assert!(a == b, "{name} of the merge differs from one job's");
    }
    let summary: Value =
        serde_json::from_str(&text(&t.path("one/summary.json"))).unwrap_or_default();
    assert_eq!(summary["runs"], json!(4));
    assert_eq!(
        summary["variants"]["exact"]["d3"]["rms_rel"]["count"],
        json!(4)
    );
    let resolved: Value =
        serde_json::from_str(&text(&t.path("shard2/campaign.json"))).unwrap_or_default();
    assert_eq!(
        (&resolved["runs"], &resolved["seed"]),
        (&json!(4), &json!(9))
    );
    assert_eq!(resolved["shard"], json!({ "index": 2, "count": 4 }));
    let timing: Value = serde_json::from_str(&text(&t.path("one/timing.json"))).unwrap_or_default();
    assert!(
        timing["wall_s"].as_f64().is_some_and(|w| w > 0.0),
        "{timing}"
    );
    assert!(
        !text(&t.path("one/summary.json")).contains("wall"),
        "no time in summary.json"
    );
}

#[test]
fn bad_campaigns_options_and_merges_are_refused_in_one_line() {
    let t = scratch();
    let file = s(&t.path("campaign.json"));
    let out = s(&t.path("out"));
    let mut bad = campaign();
    bad["sensors"]["Ix"] = json!({ "noise": 0.01 });
    let bad_file = t.json("bad.json", &bad);
    let line = input_error(&lda(&[
        "campaign",
        bad_file.as_str(),
        "--out",
        out.as_str(),
    ]));
    has(
        &line,
        &[
            bad_file.as_str(),
            "$.sensors.Ix",
            "not an output",
            "did you mean `I`",
        ],
    );
    let line = input_error(&lda(&["campaign", file.as_str(), "--shard", "5/4"]));
    has(&line, &["--shard 5/4", "1 ≤ i ≤ n"]);
    let line = input_error(&lda(&["campaign", file.as_str(), "--runs", "0"]));
    has(&line, &["--runs 0", "1 to"]);
    assert!(!t.path("out").exists(), "nothing written");
    // Shard 1/2 twice, and a folder that is not a campaign's.
    let a = s(&t.path("a"));
    assert_status(
        &lda(&[
            "campaign",
            file.as_str(),
            "--shard",
            "1/2",
            "--out",
            a.as_str(),
            "--runs",
            "2",
        ]),
        0,
    );
    let m = s(&t.path("m"));
    let line = input_error(&lda(&[
        "campaign",
        "merge",
        a.as_str(),
        a.as_str(),
        "--out",
        m.as_str(),
    ]));
    has(&line, &["run 0 is in both"]);
    let line = input_error(&lda(&[
        "campaign",
        "merge",
        a.as_str(),
        "--out",
        m.as_str(),
    ]));
    has(&line, &["1 of the campaign's 2 runs", "runs 1"]);
    let line = input_error(&lda(&[
        "campaign",
        "merge",
        out.as_str(),
        "--out",
        m.as_str(),
    ]));
    has(&line, &["campaign.json", "output folder"]);
}

#[test]
fn the_help_explains_the_file_and_points_to_its_format() {
    let run = lda(&["campaign", "--help"]);
    assert_status(&run, 0);
    has(
        &run.stdout,
        &[
            "models/campaigns/README.md",
            "log_uniform",
            "--shard <i/n>",
            "merge",
            "runs.jsonl",
        ],
    );
    let run = lda(&["campaign", "merge", "--help"]);
    assert_status(&run, 0);
    has(&run.stdout, &["--out <DIR>", "different campaigns"]);
}

/// The lines of `dir`'s runs.jsonl that record a stopped run, and all of them.
fn stopped_runs(dir: &Path) -> (usize, usize) {
    let runs = text(&dir.join("runs.jsonl"));
    let all: Vec<&str> = runs.lines().collect();
    let stopped = all.iter().filter(|l| l.contains("\"failure\"")).count();
    (stopped, all.len())
}

#[test]
fn a_campaign_whose_every_run_stops_exits_4_with_the_count() {
    let t = scratch();
    let mut c = campaign();
    c["faults"]["d3"]["size"] = json!(1e308);
    let file = t.json("all.json", &c);
    let out = s(&t.path("all"));
    let run = lda(&["campaign", file.as_str(), "--out", out.as_str()]);
    assert_status(&run, 4);
    has(
        &run.stderr,
        &["every run of the campaign stopped", "3 of 3", "run 0"],
    );
    // The records say why, and they are all stopped runs.
    assert_eq!(stopped_runs(&t.path("all")), (3, 3));
    // Where only some stop, the status is 0 and the console says how many.
    c["runs"] = json!(6);
    c["faults"]["d3"]["size"] = json!({ "choice": [0.2, 1e308] });
    let file = t.json("some.json", &c);
    let out = s(&t.path("some"));
    let run = lda(&["campaign", file.as_str(), "--out", out.as_str()]);
    let (n, runs) = stopped_runs(&t.path("some"));
    assert!(0 < n && n < runs, "both kinds in 6 runs: {n} of {runs}");
    assert_status(&run, 0);
    has(
        &run.stdout,
        &[&format!("{n} of 6 runs stopped"), "summary.txt"],
    );
    has(
        &text(&t.path("some/summary.txt")),
        &[&format!("6 runs, {n} stopped")],
    );
}

#[test]
fn a_campaign_says_its_work_before_it_starts_and_refuses_more_than_max_steps() {
    let t = scratch();
    let file = s(&t.path("campaign.json"));
    let out = s(&t.path("out"));
    let line = input_error(&lda(&[
        "campaign",
        file.as_str(),
        "--out",
        out.as_str(),
        "--max-steps",
        "1000",
    ]));
    has(
        &line,
        &["3 runs", "--max-steps", "above the limit of 1.000e3"],
    );
    assert!(!t.path("out").exists(), "nothing written");
    let run = lda(&[
        "campaign",
        file.as_str(),
        "--out",
        out.as_str(),
        "--runs",
        "2",
    ]);
    assert_status(&run, 0);
    has(
        &run.stderr,
        &["campaign cut: 2 runs", "RK4 steps each", "in all"],
    );
}

#[test]
fn the_help_states_the_exit_status_of_stopped_runs() {
    let run = lda(&["campaign", "--help"]);
    assert_status(&run, 0);
    has(
        &run.stdout,
        &[
            "Exit status",
            "4 when every run",
            "some runs stopped",
            "--max-steps",
        ],
    );
}
