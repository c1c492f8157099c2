//! Output folders never contain an input: every command that writes a folder (simulate,
//! replay, campaign, campaign merge, paper) refuses, with status 2 and a message naming the
//! input, an --out that holds (or is) one of its inputs — an earlier output of lda that a
//! scenario, model, campaign, mapping, log or shard was put in — and leaves it as it was.

use serde_json::json;
use std::path::{Path, PathBuf};

use crate::cli;
use cli::{has, input_error, lda, load, s, Scratch};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// An earlier output of lda (the marker file) at `name` in `t`, holding `files`.
fn earlier_output(t: &Scratch, name: &str, files: &[(&str, String)]) -> PathBuf {
    let dir = t.path(name);
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{e}"));
    std::fs::write(dir.join(".lda-output"), "lda simulate\n").unwrap_or_else(|e| panic!("{e}"));
    for (f, text) in files {
        std::fs::write(dir.join(f), text).unwrap_or_else(|e| panic!("{e}"));
    }
    dir
}

/// Every file under `dir` with its bytes, sorted.
fn snapshot(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let bytes = std::fs::read(&p).unwrap_or_default();
                out.push((p, bytes));
            }
        }
    }
    out.sort();
    out
}

/// Run `args`, expect status 2 naming `input` and `what`, and `dir` unchanged.
#[track_caller]
fn refused(args: &[String], dir: &Path, input: &str, what: &str) {
    let before = snapshot(dir);
    let line = input_error(&lda(args));
    has(&line, &[input, what, "inside the output folder", "--out"]);
    assert_eq!(snapshot(dir), before, "the output folder was changed");
    let parent = dir.parent().unwrap_or(dir);
    let staged = std::fs::read_dir(parent)
        .into_iter()
        .flatten()
        .flatten()
        .any(|e| e.file_name().to_string_lossy().contains("lda-staging"));
    assert!(!staged, "a staging folder was made");
}

fn text(rel: &str) -> String {
    std::fs::read_to_string(Path::new(ROOT).join(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

/// A 0.2 s servo scenario whose model is `model`.
fn scenario(model: &str) -> String {
    let mut sc = load("models/scenarios/paper-constant.json");
    sc["model"] = json!(model);
    sc["duration"] = json!(0.2);
    sc["faults"] = json!([]);
    sc.to_string()
}

#[test]
fn simulate_refuses_an_out_that_holds_its_scenario_or_model() {
    let t = Scratch::new();
    let model = format!("{ROOT}/models/servo.json");
    let out = earlier_output(&t, "out", &[("scenario.json", scenario(&model))]);
    let sc = s(&out.join("scenario.json"));
    let args = ["simulate", &sc, "--out", &s(&out)].map(String::from);
    refused(&args, &out, &sc, "the scenario");
    // The model inside the folder, the scenario beside it.
    let out = earlier_output(&t, "out2", &[("servo.json", text("models/servo.json"))]);
    let inner = s(&out.join("servo.json"));
    let sc = t.text("scenario.json", &scenario(&inner));
    let args = ["simulate", &sc, "--out", &s(&out)].map(String::from);
    refused(&args, &out, "servo.json", "the model");
}

#[test]
fn replay_refuses_an_out_that_holds_its_mapping_or_log() {
    let t = Scratch::new();
    let mut log = String::from("t,a_g,a_m_dot,I,u,q1,q1_dot,q3,q3_dot\n");
    for k in 0..20 {
        log += &format!("{},0,0,0,0,0,0,0,0\n", k as f64 / 20_000.0);
    }
    let map = text("models/mappings/servo-columns.json");
    let out = earlier_output(&t, "out", &[("map.json", map), ("log.csv", log)]);
    let (m, l) = (s(&out.join("map.json")), s(&out.join("log.csv")));
    let model = format!("{ROOT}/models/servo.json");
    let args = ["replay", &model, &l, "--map", &m, "--out", &s(&out)].map(String::from);
    refused(&args, &out, &l, "the log");
    let outside = t.text("log.csv", &std::fs::read_to_string(&l).unwrap_or_default());
    let args = ["replay", &model, &outside, "--map", &m, "--out", &s(&out)].map(String::from);
    refused(&args, &out, &m, "the mapping");
}

fn campaign_files(t: &Scratch, dir: &Path) -> String {
    let model = format!("{ROOT}/models/servo.json");
    std::fs::write(dir.join("scenario.json"), scenario(&model)).unwrap_or_else(|e| panic!("{e}"));
    let c = json!({ "name": "c", "scenario": "scenario.json", "runs": 2 });
    let _ = t;
    let path = dir.join("campaign.json");
    std::fs::write(&path, c.to_string()).unwrap_or_else(|e| panic!("{e}"));
    s(&path)
}

#[test]
fn campaign_refuses_an_out_that_holds_its_file_or_scenario() {
    let t = Scratch::new();
    let out = earlier_output(&t, "out", &[]);
    let c = campaign_files(&t, &out);
    let args = ["campaign", &c, "--out", &s(&out)].map(String::from);
    refused(&args, &out, &c, "the campaign");
    // The campaign beside the folder, its scenario inside.
    let c2 = t.text(
        "campaign.json",
        &json!({ "name": "c", "scenario": "out/scenario.json", "runs": 2 }).to_string(),
    );
    let args = ["campaign", &c2, "--out", &s(&out)].map(String::from);
    refused(&args, &out, "scenario.json", "the scenario");
}

#[test]
fn merge_refuses_an_out_that_is_one_of_its_shards() {
    let t = Scratch::new();
    let dir = t.path("inputs");
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{e}"));
    let c = campaign_files(&t, &dir);
    let mut shards = Vec::new();
    for i in 1..=2 {
        let out = s(&t.path(&format!("s{i}")));
        let shard = format!("{i}/2");
        let run = lda(&["campaign", &c, "--shard", &shard, "--out", &out]);
        cli::assert_status(&run, 0);
        shards.push(out);
    }
    let args = [
        "campaign", "merge", &shards[0], &shards[1], "--out", &shards[0],
    ];
    let args = args.map(String::from);
    refused(&args, &t.path("s1"), &shards[0], "the shard");
    // A folder that holds a shard is refused as well.
    let args = ["campaign", "merge", &shards[0], &shards[1], "--out"].map(String::from);
    let mut args = args.to_vec();
    args.push(s(t.dir.path()));
    let line = input_error(&lda(&args));
    has(&line, &[&shards[0], "inside the output folder"]);
}

#[test]
fn paper_refuses_an_out_that_holds_its_models_folder() {
    let t = Scratch::new();
    let out = earlier_output(&t, "out", &[]);
    let models = out.join("models");
    std::fs::create_dir_all(&models).unwrap_or_else(|e| panic!("{e}"));
    std::fs::write(models.join("servo.json"), text("models/servo.json"))
        .unwrap_or_else(|e| panic!("{e}"));
    let args = ["paper", "--models", &s(&models), "--out", &s(&out)].map(String::from);
    refused(&args, &out, &s(&models), "the models folder");
}
