//! Monte Carlo campaigns on the cart model: type-7 quantiles against a hand computation,
//! every distribution's sample mean and spread against its own, draws that depend on the
//! campaign seed and the run index only, drawn values that reach the run (a fault's measured
//! size is the size drawn), errors naming the file and the JSON path, shards merged into the
//! bytes one job writes, fault-free runs, failing runs recorded, and a predictor's values
//! beside the measurements.

use crate::common::{cart, scenario, Files};
use indexmap::IndexMap;
use lda_runtime::campaign::files::{self, Resolved};
use lda_runtime::campaign::summary::{quantile, summarise, Stats};
use lda_runtime::campaign::{
    Campaign, CampaignError, Distribution, Hooks, Predictor, PredictorError, Shard, Target,
};
use lda_runtime::run::scenario::Scenario;
use serde_json::{json, Value};
use std::path::Path;

/// The cart driven open loop for 2 s at 1 kHz, its force fault d of 0.3 N on [0.5, 2) s.
fn cart_scenario() -> Value {
    let mut s = scenario(
        "model.json",
        json!({ "kind": "open_loop", "u": { "u": "2*sin(3*t)" } }),
    );
    s["faults"] = json!([{ "fault": "d", "start": 0.5, "end": 2.0, "size": "0.3" }]);
    s
}

/// A campaign of the cart: noise of v, the spring k and the fault's size drawn.
fn cart_campaign() -> Value {
    json!({
        "name": "cart",
        "scenario": "scenario.json",
        "runs": 8,
        "seed": 7,
        "sensors": { "v": { "noise": { "uniform": [0.001, 0.01] } }, "x": { "quantum": 1e-4 } },
        "parameters": { "k": { "relative_normal": 0.05 } },
        "faults": { "d": { "size": { "uniform": [0.2, 0.4] } } }
    })
}

/// The model, the scenario and `campaign` as `campaign.json` in a new folder.
fn files(campaign: &Value) -> Files {
    let f = Files::new(&cart(), &cart_scenario());
    f.write("campaign.json", campaign);
    f
}

fn load(f: &Files) -> Campaign {
    Campaign::from_file(&f.path("campaign.json")).unwrap_or_else(|e| panic!("{e}"))
}

fn load_err(change: impl FnOnce(&mut Value)) -> CampaignError {
    let mut c = cart_campaign();
    change(&mut c);
    let f = files(&c);
    match Campaign::from_file(&f.path("campaign.json")) {
        Ok(_) => panic!("accepted {c}"),
        Err(e) => e,
    }
}

fn never() -> bool {
    false
}

fn nothing(_: u64) {}

const HOOKS: Hooks<'static> = Hooks {
    done: &nothing,
    stop: &never,
};

fn run(c: &Campaign, indices: &[u64], p: Option<&dyn Predictor>) -> Vec<String> {
    c.run(indices, p, &HOOKS).unwrap_or_else(|e| panic!("{e}"))
}

fn records(lines: &[String]) -> Vec<Value> {
    lines
        .iter()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect()
}

#[test]
fn quantiles_are_of_type_7_as_computed_by_hand() {
    // Sorted 1, 1, 3, 4, 5: h = 4p; p05 → h = 0.2 → 1 + 0.2·(1 − 1) = 1; p25 → x[1] = 1;
    // p50 → x[2] = 3; p75 → x[3] = 4; p95 → h = 3.8 → 4 + 0.8·(5 − 4) = 4.8.
    let s = Stats::of(&[3.0, 1.0, f64::INFINITY, 4.0, 1.0, f64::NAN, 5.0]);
    assert_eq!((s.count, s.non_finite), (5, 2));
    assert_eq!(s.mean, Some(14.0 / 5.0));
    assert_eq!((s.min, s.max), (Some(1.0), Some(5.0)));
    assert_eq!(s.p05, Some(1.0));
    assert_eq!(s.p25, Some(1.0));
    assert_eq!(s.p50, Some(3.0));
    assert_eq!(s.p75, Some(4.0));
    assert!((s.p95.unwrap_or(0.0) - 4.8).abs() < 1e-12, "{:?}", s.p95);
    // Two values: the quantile moves linearly from one to the other.
    let two = [10.0, 20.0];
    for (p, q) in [
        (0.0, 10.0),
        (0.05, 10.5),
        (0.25, 12.5),
        (0.5, 15.0),
        (0.95, 19.5),
        (1.0, 20.0),
    ] {
        assert!((quantile(&two, p) - q).abs() < 1e-12, "p = {p}");
    }
    // Nothing finite: counts only.
    let none = Stats::of(&[f64::INFINITY]);
    assert_eq!(
        (none.count, none.non_finite, none.p50, none.mean),
        (0, 1, None, None)
    );
}

/// The mean and standard deviation of 20000 draws of `d` (nominal `nominal`).
fn moments(d: &Distribution, nominal: f64) -> (f64, f64, Vec<f64>) {
    let xs: Vec<f64> = (0..20000u64)
        .map(|s| d.draw(nominal, s, "sensors.I.noise"))
        .collect();
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
    (mean, var.sqrt(), xs)
}

fn dist(v: Value) -> Distribution {
    Distribution::from_json(&v).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn each_distribution_draws_with_its_own_mean_and_spread() {
    // 20000 draws: the standard error of a mean is σ/141, of a standard deviation σ/200.
    let (m, sd, xs) = moments(&dist(json!({ "uniform": [2.0, 4.0] })), 0.0);
    assert!(
        (m - 3.0).abs() < 0.02 && (sd - 1.0 / 3f64.sqrt()).abs() < 0.02,
        "{m} {sd}"
    );
    assert!(xs.iter().all(|x| (2.0..=4.0).contains(x)));
    let (m, sd, _) = moments(&dist(json!({ "normal": [5.0, 2.0] })), 0.0);
    assert!(
        (m - 5.0).abs() < 0.06 && (sd - 2.0).abs() < 0.05,
        "{m} {sd}"
    );
    let e2 = 2f64.exp();
    let (_, _, xs) = moments(&dist(json!({ "log_uniform": [1.0, e2] })), 0.0);
    let logs: Vec<f64> = xs.iter().map(|x| x.ln()).collect();
    let lm = logs.iter().sum::<f64>() / logs.len() as f64;
    assert!((lm - 1.0).abs() < 0.02, "mean of ln: {lm}");
    assert!(xs.iter().all(|x| (1.0..=e2).contains(x)));
    let (m, sd, _) = moments(&dist(json!({ "relative_normal": 0.1 })), 10.0);
    assert!(
        (m - 10.0).abs() < 0.03 && (sd - 1.0).abs() < 0.03,
        "{m} {sd}"
    );
    let (_, _, xs) = moments(&dist(json!({ "choice": [1.0, 2.0, 7.0] })), 0.0);
    for v in [1.0, 2.0, 7.0] {
        let share = xs.iter().filter(|&&x| x == v).count() as f64 / xs.len() as f64;
        assert!((share - 1.0 / 3.0).abs() < 0.02, "{v}: {share}");
    }
    assert!(xs.iter().all(|x| [1.0, 2.0, 7.0].contains(x)));
    assert_eq!(dist(json!(0.25)).draw(3.0, 9, "k"), 0.25);
}

#[test]
fn a_distribution_that_cannot_be_drawn_says_why() {
    let err = |v: Value| {
        Distribution::from_json(&v)
            .err()
            .unwrap_or_else(|| panic!("{v}"))
            .to_string()
    };
    assert!(err(json!({ "uniform": [3, 1] })).contains("lo ≤ hi"));
    assert!(err(json!({ "uniform": [1] })).contains("two numbers"));
    assert!(err(json!({ "normal": [0, -1] })).contains("sd ≥ 0"));
    assert!(err(json!({ "log_uniform": [0, 1] })).contains("0 < lo"));
    assert!(err(json!({ "choice": [] })).contains("non-empty"));
    assert!(err(json!({ "relative_normal": "x" })).contains("one number"));
    assert!(err(json!({ "gauss": [0, 1] })).contains("unknown distribution `gauss`"));
    assert!(err(json!({ "uniform": [0, 1], "normal": [0, 1] })).contains("expected a number"));
    assert!(err(json!("0.1")).contains("expected a number"));
}

#[test]
fn a_run_draws_from_the_campaign_seed_and_its_index_only() {
    let f = files(&cart_campaign());
    let mut c = load(&f);
    let seen: Vec<(u64, Value)> = (0..8)
        .map(|i| {
            c.plan(i)
                .map(|p| (p.seed, p.drawn))
                .unwrap_or_else(|e| panic!("{e}"))
        })
        .collect();
    // More runs, or a shard: the same run i.
    c.set_runs(1000).unwrap_or_else(|e| panic!("{e}"));
    for i in Shard::parse("2/4")
        .map(|s| s.indices(8))
        .unwrap_or_default()
    {
        let p = c.plan(i).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!((p.seed, p.drawn), seen[i as usize]);
    }
    assert_ne!(seen[0], seen[1], "runs draw apart");
    assert!(
        seen.iter().all(|(s, _)| *s < 1 << 53),
        "seeds a JSON reader keeps exactly"
    );
    // Another draw in the file leaves the others' values as they were.
    let mut more = cart_campaign();
    more["sensors"]["x"]["bias"] = json!({ "normal": [0.0, 0.01] });
    let g = files(&more);
    let p = load(&g).plan(3).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(p.drawn["faults"]["d"], seen[3].1["faults"]["d"]);
    assert_eq!(p.drawn["sensors"]["v"], seen[3].1["sensors"]["v"]);
    // Another campaign seed: other draws.
    c.seed = 8;
    assert_ne!(c.plan(3).map(|p| p.drawn).ok(), Some(seen[3].1.clone()));
}

#[test]
fn shards_share_the_indices_out_round_robin() {
    let s = |t: &str| Shard::parse(t).map(|s| s.indices(10));
    assert_eq!(s("1/4"), Ok(vec![0, 4, 8]));
    assert_eq!(s("2/4"), Ok(vec![1, 5, 9]));
    assert_eq!(s("4/4"), Ok(vec![3, 7]));
    assert_eq!(s("1/1"), Ok((0..10).collect()));
    for bad in ["0/4", "5/4", "1", "a/b", "1/0", "-1/2"] {
        assert!(s(bad).is_err(), "{bad}");
    }
}

#[test]
fn the_drawn_values_are_the_ones_the_run_runs() {
    let f = files(&cart_campaign());
    let c = load(&f);
    let recs = records(&run(&c, &[0, 1, 2], None));
    for (i, r) in recs.iter().enumerate() {
        assert_eq!(r["index"], json!(i));
        let p = c.plan(i as u64).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(r["seed"], json!(p.seed));
        assert_eq!(
            p.scenario.seed, p.seed,
            "the run's sensors have the run's seed"
        );
        let size = r["drawn"]["faults"]["d"]["size"]
            .as_f64()
            .unwrap_or(f64::NAN);
        assert!((0.2..=0.4).contains(&size), "{size}");
        // The fault's size in the metrics is the largest true size: the size drawn.
        assert_eq!(r["metrics"]["exact"]["d"]["size"].as_f64(), Some(size));
        let noise = r["drawn"]["sensors"]["v"]["noise"].as_f64();
        assert_eq!(p.scenario.sensors.get("v").map(|s| s.noise), noise);
        assert_eq!(p.scenario.sensors.get("x").map(|s| s.quantum), Some(1e-4));
        let k = r["drawn"]["parameters"]["k"].as_f64();
        assert_eq!(p.scenario.plant.parameters.get("k").copied(), k);
        assert_ne!(k, Some(4.0), "k = 4·(1 + 0.05·N(0, 1)) is drawn");
    }
}

#[test]
fn a_drawn_sensor_the_sensors_refuse_is_named_with_its_run() {
    let mut c = cart_campaign();
    c["sensors"]["v"]["noise"] = json!({ "normal": [0.0, 1.0] });
    let f = files(&c);
    let c = load(&f);
    let e = match c.run(&(0..8).collect::<Vec<_>>(), None, &HOOKS) {
        Ok(_) => panic!("a negative noise was run"),
        Err(e) => e,
    };
    let first = (0..8)
        .find(|&i| c.plan(i).is_err())
        .unwrap_or_else(|| panic!("no draw below 0 in 8 runs"));
    let text = e.to_string();
    for part in [
        "campaign.json",
        "$.sensors.v.noise: ",
        &format!("run {first}:"),
        "refused: noise: must be 0 or between 1e-12 and 1e12",
    ] {
        assert!(text.contains(part), "{part:?} in {text}");
    }
}

/// The JSON path an input error names.
fn path_of(e: &CampaignError) -> String {
    match e {
        CampaignError::Input(e) => e.location.path.clone().unwrap_or_default(),
        other => panic!("not an input error: {other}"),
    }
}

#[test]
fn a_campaign_file_that_does_not_fit_its_scenario_says_where() {
    // A change of the file, the JSON path it is refused at, a part of the message.
    type Case = (Box<dyn FnOnce(&mut Value)>, &'static str, &'static str);
    let cases: Vec<Case> = vec![
        (
            Box::new(|c| c["sensors"]["w"] = json!({ "noise": 1.0 })),
            "$.sensors.w",
            "not an output",
        ),
        (
            Box::new(|c| c["sensors"]["v"] = json!({ "bits": 8 })),
            "$.sensors.v.bits",
            "unknown field",
        ),
        (
            Box::new(|c| c["parameters"]["kk"] = json!(1.0)),
            "$.parameters.kk",
            "`k`",
        ),
        (
            Box::new(|c| c["faults"]["e"] = json!({ "size": 1.0 })),
            "$.faults.e",
            "schedules no fault",
        ),
        (
            Box::new(|c| c["fault_free"] = json!(true)),
            "$.faults",
            "fault-free",
        ),
        (
            Box::new(|c| c["sensors"]["v"] = json!({ "bias": { "relative_normal": 0.1 } })),
            "$.sensors.v.bias",
            "is 0",
        ),
        (
            Box::new(|c| c["faults"]["d"]["size"] = json!({ "uniform": [1, 0] })),
            "$.faults.d.size",
            "lo ≤ hi",
        ),
        (Box::new(|c| c["runs"] = json!(0)), "$.runs", "1 to"),
        (
            Box::new(|c| c["name"] = json!("../up")),
            "$.name",
            "output folder",
        ),
        (
            Box::new(|c| c["scenario"] = json!("-")),
            "$.scenario",
            "standard input",
        ),
        (
            Box::new(|c| c["sensor"] = json!({})),
            "$.sensor",
            "unknown field",
        ),
    ];
    for (change, path, part) in cases {
        let e = load_err(change);
        assert_eq!(path_of(&e), path, "{e}");
        let text = e.to_string();
        assert!(
            text.contains("campaign.json") && text.contains(part),
            "{part:?} in {text}"
        );
    }
}

#[test]
fn a_fault_of_varying_size_cannot_be_drawn() {
    let mut s = cart_scenario();
    s["faults"][0]["size"] = json!("0.3*sin(t)");
    let f = Files::new(&cart(), &s);
    f.write("campaign.json", &cart_campaign());
    let e = Campaign::from_file(&f.path("campaign.json"))
        .err()
        .unwrap_or_else(|| panic!("accepted"));
    assert_eq!(path_of(&e), "$.faults.d");
    assert!(e.to_string().contains("varies in time"), "{e}");
}

/// Write the output files of `lines` into a new folder under `root`.
fn write(root: &Path, name: &str, resolved: &Resolved, lines: &[String]) -> std::path::PathBuf {
    let dir = root.join(name);
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{e}"));
    files::write(&dir, resolved, lines).unwrap_or_else(|e| panic!("{e}"));
    dir
}

fn bytes(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn four_shards_merge_into_the_files_of_one_job() {
    let f = files(&cart_campaign());
    let c = load(&f);
    let all: Vec<u64> = (0..c.runs).collect();
    let one = write(
        f.dir.path(),
        "one",
        &Resolved::of(&c, None),
        &run(&c, &all, None),
    );
    let mut dirs = Vec::new();
    for i in 1..=4 {
        let shard = Shard { index: i, count: 4 };
        let lines = run(&c, &shard.indices(c.runs), None);
        dirs.push(write(
            f.dir.path(),
            &format!("s{i}"),
            &Resolved::of(&c, Some(shard)),
            &lines,
        ));
    }
    // Given in any order.
    dirs.swap(0, 3);
    let (resolved, lines) = files::merge(&dirs).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(resolved, Resolved::of(&c, None));
    let merged = write(f.dir.path(), "merged", &resolved, &lines);
    for name in [
        "summary.json",
        "summary.txt",
        "runs.jsonl",
        "campaign.json",
        "rms_rel_exact.svg",
    ] {
        assert!(
            bytes(&one.join(name)) == bytes(&merged.join(name)),
            "{name} differs"
        );
    }
    let shard_summary = bytes(&dirs[0].join("summary.json"));
    assert!(
        shard_summary != bytes(&one.join("summary.json")),
        "a shard has its runs only"
    );
    let s: Value = serde_json::from_slice(&bytes(&one.join("summary.json"))).unwrap_or_default();
    assert_eq!(s["runs"], json!(8));
    assert_eq!(s["variants"]["exact"]["d"]["rms_rel"]["count"], json!(8));
}

fn merge_err(dirs: &[std::path::PathBuf]) -> String {
    match files::merge(dirs) {
        Ok(_) => panic!("merged"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn shards_that_overlap_leave_gaps_or_are_of_other_campaigns_are_not_merged() {
    let f = files(&cart_campaign());
    let mut c = load(&f);
    c.set_runs(4).unwrap_or_else(|e| panic!("{e}"));
    let shard = |i| Shard { index: i, count: 2 };
    let half = |c: &Campaign, i, name: &str| {
        let lines = run(c, &shard(i).indices(c.runs), None);
        write(f.dir.path(), name, &Resolved::of(c, Some(shard(i))), &lines)
    };
    let (a, b) = (half(&c, 1, "a"), half(&c, 2, "b"));
    let twice = merge_err(&[a.clone(), b.clone(), a.clone()]);
    assert!(
        twice.contains("run 0 is in both") && twice.contains("merge each shard once"),
        "{twice}"
    );
    let gap = merge_err(std::slice::from_ref(&a));
    assert!(
        gap.contains("2 of the campaign's 4 runs") && gap.contains("runs 1, 3"),
        "{gap}"
    );
    c.seed += 1;
    let other = half(&c, 2, "other");
    let e = merge_err(&[a.clone(), other]);
    assert!(
        e.contains("different campaigns") && e.contains("seed 7 against 8"),
        "{e}"
    );
    let e = merge_err(&[a, f.dir.path().join("nowhere")]);
    assert!(e.contains("nowhere") && e.contains("campaign.json"), "{e}");
}

#[test]
fn a_fault_free_campaign_runs_without_faults() {
    let mut c = cart_campaign();
    c["fault_free"] = json!(true);
    c.as_object_mut().map(|o| o.remove("faults"));
    let f = files(&c);
    let c = load(&f);
    assert!(c
        .plan(0)
        .map(|p| p.scenario.faults.is_empty())
        .unwrap_or(false));
    for r in records(&run(&c, &[0, 1], None)) {
        let m = &r["metrics"]["exact"]["d"];
        assert_eq!(
            (m["size"].as_f64(), m["samples"].as_u64()),
            (Some(0.0), Some(0)),
            "{m}"
        );
        let ffm = m["fault_free_max"].as_f64().unwrap_or(f64::NAN);
        assert!(
            ffm.is_finite() && ffm > 0.0,
            "noise moves the estimate: {ffm}"
        );
    }
}

#[test]
fn a_run_whose_values_stop_being_finite_is_recorded_and_the_others_summarised() {
    let mut c = cart_campaign();
    c["faults"]["d"]["size"] = json!({ "choice": [0.3, 1e308] });
    let f = files(&c);
    let c = load(&f);
    let recs = records(&run(&c, &(0..8).collect::<Vec<_>>(), None));
    let failed: Vec<u64> = recs
        .iter()
        .filter(|r| r["failure"].is_string())
        .map(|r| r["index"].as_u64().unwrap_or(99))
        .collect();
    assert!(
        !failed.is_empty() && failed.len() < 8,
        "both kinds in 8 runs: {failed:?}"
    );
    for r in &recs {
        let huge = r["drawn"]["faults"]["d"]["size"] == json!(1e308);
        assert_eq!(r["failure"].is_string(), huge, "{r}");
        assert_eq!(r["metrics"].is_null(), huge);
    }
    let s = summarise("cart", &recs);
    let listed: Vec<u64> = s.failed.iter().map(|f| f.index).collect();
    assert_eq!(listed, failed);
    assert!(s.failed[0].failure.contains("not finite") || s.failed[0].failure.contains("is inf"));
    assert_eq!(s.variants["exact"]["d"]["rms_rel"].count, 8 - failed.len());
    assert_eq!(s.drawn["faults.d.size"].count, 8);
}

/// Predicts 3 times the noise of the v sensor for d.
struct Threefold;

impl Predictor for Threefold {
    fn predict(&self, s: &Scenario) -> Result<IndexMap<String, f64>, PredictorError> {
        let noise = s.sensors.get("v").map_or(0.0, |v| v.noise);
        Ok(IndexMap::from([("d".to_string(), 3.0 * noise)]))
    }
}

#[test]
fn a_predictor_puts_its_prediction_beside_each_measurement() {
    let f = files(&cart_campaign());
    let mut c = load(&f);
    c.set_runs(5).unwrap_or_else(|e| panic!("{e}"));
    let recs = records(&run(&c, &[0, 1, 2, 3, 4], Some(&Threefold)));
    let mut ratios = Vec::new();
    for r in &recs {
        let noise = r["drawn"]["sensors"]["v"]["noise"]
            .as_f64()
            .unwrap_or(f64::NAN);
        let p = r["predicted_rms_error"]["d"].as_f64().unwrap_or(f64::NAN);
        // Both read back from the record's text (serde_json's reading is within an ulp).
        assert!(
            (p - 3.0 * noise).abs() <= 1e-15 * p,
            "{p} against 3·{noise}"
        );
        ratios.push(
            r["metrics"]["exact"]["d"]["rms_error"]
                .as_f64()
                .unwrap_or(f64::NAN)
                / p,
        );
    }
    ratios.sort_by(f64::total_cmp);
    let s = summarise("cart", &recs);
    let q = &s.prediction["d"];
    assert_eq!(
        q["measured_over_predicted"].p50,
        Some(ratios[2]),
        "the median of five"
    );
    assert_eq!(q["measured_over_predicted"].min, Some(ratios[0]));
    assert_eq!(q["predicted_rms_error"].count, 5);
    // The figure marks the median prediction.
    let dir = write(
        f.dir.path(),
        "out",
        &Resolved::of(&c, None),
        &run(&c, &[0, 1], Some(&Threefold)),
    );
    let svg = String::from_utf8(bytes(&dir.join("rms_rel_exact.svg"))).unwrap_or_default();
    assert!(
        svg.contains("predicted (median over the runs)"),
        "no marker in the legend"
    );
    // Without a predictor, no prediction.
    assert!(summarise("cart", &records(&run(&c, &[0], None)))
        .prediction
        .is_empty());
}

#[test]
fn a_predictor_that_fails_stops_the_campaign_naming_the_run() {
    struct Refuses;
    impl Predictor for Refuses {
        fn predict(&self, _: &Scenario) -> Result<IndexMap<String, f64>, PredictorError> {
            Err("no model of this".into())
        }
    }
    let f = files(&cart_campaign());
    let e = load(&f)
        .run(&[2], Some(&Refuses), &HOOKS)
        .err()
        .map(|e| e.to_string());
    assert_eq!(
        e.as_deref(),
        Some("run 2: the prediction failed: no model of this")
    );
}

#[test]
fn a_campaign_asked_to_stop_stops() {
    let f = files(&cart_campaign());
    let stop = || true;
    let hooks = Hooks {
        done: &nothing,
        stop: &stop,
    };
    let e = load(&f).run(&[0, 1, 2], None, &hooks);
    assert!(matches!(e, Err(CampaignError::Stopped)));
}

#[test]
fn the_summary_walks_every_numeric_field_of_the_metrics() {
    // A metric added later (nested or not) is summarised; text and flags are not.
    let rec = |i: u64, delay: Value| {
        json!({ "index": i, "seed": 0, "drawn": {},
                "metrics": { "exact": { "d": { "rms_rel": 0.1 * (i + 1) as f64, "note": "x",
                    "alarm": true, "detection": { "delay_s": delay } } } } })
    };
    let s = summarise(
        "t",
        &[rec(0, json!(0.5)), rec(1, Value::Null), rec(2, json!(1.5))],
    );
    let m = &s.variants["exact"]["d"];
    let keys: Vec<&str> = m.keys().map(String::as_str).collect();
    assert_eq!(keys, ["rms_rel", "detection.delay_s"]);
    let d = &m["detection.delay_s"];
    assert_eq!(
        (d.count, d.non_finite, d.mean, d.p50),
        (2, 1, Some(1.0), Some(1.0))
    );
    assert!((m["rms_rel"].p50.unwrap_or(0.0) - 0.2).abs() < 1e-15);
}

#[test]
fn the_campaign_of_the_model_library_reads_and_draws_within_its_ranges() {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/campaigns/servo-encoder-4khz.json");
    let c = Campaign::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        (c.runs, c.scenario.sample_rate, c.scenario.duration),
        (100, 4000.0, 30.0)
    );
    let sensor = |p: &lda_runtime::campaign::RunPlan, o: &str| p.scenario.sensors.get(o).cloned();
    for i in 0..c.runs {
        let p = c.plan(i).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(sensor(&p, "a_g").map(|s| s.quantum), Some(4.79e-5));
        let noise = sensor(&p, "I").map_or(0.0, |s| s.noise);
        assert!((0.005..=0.02).contains(&noise), "{noise}");
        let d3 = p.scenario.faults.iter().find(|f| f.fault == "d3");
        let size = d3.and_then(|f| f.size.eval(&|_| None).ok()).unwrap_or(0.0);
        assert!((0.1..=0.3).contains(&size), "{size}");
    }
    assert!(c
        .quantities
        .iter()
        .any(|q| q.target == Target::FaultSize("d3".into())));
}

#[test]
fn the_example_of_the_campaign_readme_reads() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models");
    let readme = std::fs::read_to_string(root.join("campaigns/README.md")).unwrap_or_default();
    let block = readme
        .split("```json\n")
        .nth(1)
        .and_then(|b| b.split("```").next())
        .unwrap_or_else(|| panic!("no JSON example"));
    let mut c: Value = serde_json::from_str(block).unwrap_or_else(|e| panic!("{e}"));
    // Its scenario, from a folder elsewhere.
    let scenario = root.join("scenarios/servo-encoder-4khz.json");
    c["scenario"] = json!(scenario.display().to_string());
    let f = Files::new(&cart(), &cart_scenario());
    f.write("example.json", &c);
    let c = Campaign::from_file(&f.path("example.json")).unwrap_or_else(|e| panic!("{e}"));
    let keys: Vec<&str> = c.quantities.iter().map(|q| q.key.as_str()).collect();
    assert_eq!(
        keys,
        [
            "sensors.I.noise",
            "sensors.a_g.quantum",
            "parameters.R",
            "faults.d3.size"
        ]
    );
    let r = c
        .quantities
        .iter()
        .find(|q| q.key == "parameters.R")
        .map(|q| q.nominal);
    assert_eq!(r, Some(0.5), "relative to the plant's R");
}

/// A small generator of test values (an LCG; the values' order matters, not their quality).
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        // Few distinct values (ties), both zeros, and an occasional non-finite one.
        match (self.0 >> 33) % 50 {
            0 => f64::NAN,
            1 => -0.0,
            2 => 0.0,
            k => (k as f64 - 25.0) * 0.37,
        }
    }
}

/// Run record `i` with two drawn values and one metric (null where not finite).
fn synthetic(i: u64, g: &mut Lcg) -> (Value, [f64; 3]) {
    let v = [g.next(), g.next(), g.next()];
    let j = |x: f64| if x.is_finite() { json!(x) } else { Value::Null };
    let r = json!({
        "index": i, "seed": i,
        "drawn": { "sensors": { "v": { "noise": j(v[0]) } }, "faults": { "d": { "size": j(v[1]) } } },
        "metrics": { "exact": { "d": { "rms_rel": j(v[2]) } } }
    });
    (r, v)
}

#[test]
fn a_summary_streams_in_memory_that_does_not_grow_with_the_runs_and_stays_exact() {
    use lda_runtime::campaign::summary::Accumulator;
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let chunk = 64;
    let mut acc = Accumulator::new("synthetic", Some(dir.path().join("spill")), chunk);
    let mut g = Lcg(11);
    let mut columns: [Vec<f64>; 3] = Default::default();
    let mut held = Vec::new();
    for i in 0..5000u64 {
        let (r, v) = synthetic(i, &mut g);
        acc.push(&r).unwrap_or_else(|e| panic!("{e}"));
        for (c, x) in columns.iter_mut().zip(v) {
            c.push(x);
        }
        if i == 999 || i == 4999 {
            held.push(acc.held());
        }
    }
    // Three columns of at most `chunk` values each, after 1000 runs as after 5000.
    assert_eq!(held[0], held[1]);
    assert!(held[1] <= 3 * chunk * 8, "{held:?}");
    let s = acc.finish().unwrap_or_else(|e| panic!("{e}"));
    // Against every value held and sorted at once (Stats::of), bit for bit.
    assert_eq!(s.drawn["sensors.v.noise"], Stats::of(&columns[0]));
    assert_eq!(s.drawn["faults.d.size"], Stats::of(&columns[1]));
    assert_eq!(s.variants["exact"]["d"]["rms_rel"], Stats::of(&columns[2]));
    let st = &s.drawn["sensors.v.noise"];
    assert_eq!(st.count + st.non_finite, 5000);
    assert!(st.non_finite > 0 && st.count > 4000, "{st:?}");
}

#[test]
fn a_campaign_hands_its_records_over_as_batches_end() {
    use std::sync::atomic::{AtomicU64, Ordering};
    let mut c = cart_campaign();
    c["runs"] = json!(130);
    let f = files(&c);
    let c = load(&f);
    let finished = AtomicU64::new(0);
    let done = |_: u64| {
        finished.fetch_add(1, Ordering::SeqCst);
    };
    let hooks = Hooks {
        done: &done,
        stop: &never,
    };
    let mut first_seen_after = None;
    let mut indices = Vec::new();
    let all: Vec<u64> = (0..130).collect();
    c.run_each(&all, None, &hooks, &mut |l| {
        first_seen_after.get_or_insert(finished.load(Ordering::SeqCst));
        indices.push(records(&[l])[0]["index"].as_u64().unwrap_or(999));
        Ok(())
    })
    .unwrap_or_else(|e| panic!("{e}"));
    // The first record is handed over when its batch ends, not when every run has.
    let batch = lda_runtime::campaign::BATCH.max(8 * lda_runtime::campaign::threads()) as u64;
    assert!(
        batch < 130,
        "the test needs more runs than a batch ({batch})"
    );
    assert_eq!(first_seen_after, Some(batch));
    assert_eq!(indices, all);
}

#[test]
fn the_work_of_a_campaign_is_known_and_bounded_before_it_starts() {
    let f = files(&cart_campaign());
    let c = load(&f);
    // 2 s at 1 kHz: 2001 samples; plant step 1 ms: one plant step a sample; one observer
    // (fault d, variant exact) of one substep.
    let w = c.work(8, lda_runtime::campaign::MAX_STEPS);
    let w = w.unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(w.per_run.steps, 2001.0 * 1.0 + 2001.0 * 1.0 * 1.0);
    assert_eq!(w.steps, 8.0 * 4002.0);
    let e = c.work(8, 30_000.0).err().map(|e| e.to_string());
    let e = e.unwrap_or_default();
    assert!(e.contains("--max-steps") && e.contains("3.202e4"), "{e}");
}

#[test]
fn a_name_too_long_for_an_output_folder_is_refused_at_its_json_path() {
    // 231 bytes fit beside `.<name>.lda-staging.<pid>` in a file name; 232 do not.
    let e = load_err(|c| c["name"] = json!("n".repeat(232)));
    assert_eq!(path_of(&e), "$.name");
    assert!(matches!(
        e.class(),
        lda_runtime::run::simulate::ErrorClass::Input
    ));
    let mut ok = cart_campaign();
    ok["name"] = json!("n".repeat(231));
    assert!(Campaign::from_file(&files(&ok).path("campaign.json")).is_ok());
}

#[test]
fn a_scenario_of_a_model_without_signals_needs_no_signals_field() {
    let mut s = cart_scenario();
    s.as_object_mut().map(|o| o.remove("signals"));
    let f = Files::new(&cart(), &s);
    let sc = Scenario::from_file(&f.path("scenario.json")).unwrap_or_else(|e| panic!("{e}"));
    assert!(sc.signals.is_empty());
}

/// Two shards of a 4-run cart campaign, written; their folders.
fn two_shards(f: &Files) -> (Campaign, Vec<std::path::PathBuf>) {
    let mut c = load(f);
    c.set_runs(4).unwrap_or_else(|e| panic!("{e}"));
    let dirs = (1..=2)
        .map(|i| {
            let shard = Shard { index: i, count: 2 };
            let lines = run(&c, &shard.indices(4), None);
            write(
                f.dir.path(),
                &format!("h{i}"),
                &Resolved::of(&c, Some(shard)),
                &lines,
            )
        })
        .collect();
    (c, dirs)
}

/// Change line `n` (from 1) of `dir`'s runs.jsonl.
fn edit_line(dir: &Path, n: usize, change: impl FnOnce(&mut Value)) {
    let path = dir.join("runs.jsonl");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{e}"));
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let mut v: Value = serde_json::from_str(&lines[n - 1]).unwrap_or_else(|e| panic!("{e}"));
    change(&mut v);
    lines[n - 1] = v.to_string();
    std::fs::write(&path, lines.join("\n") + "\n").unwrap_or_else(|e| panic!("{e}"));
}

#[test]
fn merge_refuses_records_that_lda_does_not_write_naming_file_line_and_field() {
    type Change = Box<dyn Fn(&mut Value)>;
    let cases: Vec<(Change, &str)> = vec![
        (
            Box::new(|v| v["drawn"]["sensors"]["v"]["noise"] = json!("NaN")),
            "$.drawn.sensors.v.noise: \"NaN\" is not a number",
        ),
        (
            Box::new(|v| v["metrics"]["exact"]["d"]["rms_error"] = json!("inf")),
            "$.metrics.exact.d.rms_error: \"inf\" is not a number",
        ),
        (
            Box::new(|v| v["seed"] = json!(12345)),
            "$.seed: 12345 is not run 2's seed",
        ),
        (
            Box::new(|v| v["drawn"]["parameters"] = json!({})),
            "$.drawn.parameters.k: missing",
        ),
        (Box::new(|v| v["extra"] = json!(1)), "$.extra: not a field"),
    ];
    for (change, expected) in cases {
        let f = files(&cart_campaign());
        let (_, dirs) = two_shards(&f);
        // Line 2 of shard 1 (runs 0, 2) is run 2.
        edit_line(&dirs[0], 2, change);
        let e = merge_err(&dirs);
        let at = format!("{}: line 2: ", dirs[0].join("runs.jsonl").display());
        assert!(e.contains(&at) && e.contains(expected), "{e}");
    }
}

#[test]
fn merge_refuses_repeated_runs_non_finite_numbers_and_other_campaigns() {
    let f = files(&cart_campaign());
    let (c, dirs) = two_shards(&f);
    let runs = dirs[0].join("runs.jsonl");
    let text = std::fs::read_to_string(&runs).unwrap_or_default();
    let first = text.lines().next().unwrap_or_default().to_string();
    // Run 0 twice in one shard (same index and seed): the second is out of order.
    std::fs::write(&runs, format!("{text}{first}\n")).unwrap_or_else(|e| panic!("{e}"));
    let e = merge_err(&dirs);
    assert!(
        e.contains("line 3") && e.contains("run 0 after run 2"),
        "{e}"
    );
    // A number JSON cannot hold as a finite f64.
    let huge = first.replacen("\"index\":0", "\"index\":0,\"x\":1e999", 1);
    std::fs::write(&runs, format!("{huge}\n")).unwrap_or_else(|e| panic!("{e}"));
    let e = merge_err(&dirs);
    assert!(
        e.contains("line 1") && e.contains("not a run record"),
        "{e}"
    );
    // Shards of campaigns whose files differ (another model hash).
    std::fs::write(&runs, &text).unwrap_or_else(|e| panic!("{e}"));
    let cj = dirs[1].join("campaign.json");
    let mut r: Value = serde_json::from_slice(&bytes(&cj)).unwrap_or_default();
    r["hashes"]["model"] = json!("0000000000000000");
    std::fs::write(&cj, r.to_string()).unwrap_or_else(|e| panic!("{e}"));
    let e = merge_err(&dirs);
    assert!(
        e.contains("different campaigns") && e.contains("hashes"),
        "{e}"
    );
    assert_eq!(c.runs, 4);
}
