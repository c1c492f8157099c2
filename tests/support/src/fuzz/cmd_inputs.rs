//! The cases of the command fuzzer ([`crate::fuzz::commands`]), a generator per target:
//! `replay` over mutated mappings and CSV, Parquet and MCAP logs; `campaign` over mutated
//! campaign files (and their short scenario); `sensors`, `robustness` and `simulate` over
//! mutated sensor specs (and `sensors`' own arguments); `isolability` over generated and
//! mutated models. Each case knows what the command must do with it.

use crate::fuzz::case::{Case, Expect};
use crate::fuzz::cmd_logs::{self, LogCase};
use crate::fuzz::commands::CmdCase;
use crate::fuzz::grammar::Choices;
use crate::fuzz::json::{self, Path};
use crate::fuzz::{model_gen, model_mut, mutate};
use serde_json::{json, Value};

/// The targets, in the order their shares are listed.
pub const TARGETS: [&str; 9] = [
    "replay/mapping",
    "replay/csv",
    "replay/parquet",
    "replay/mcap",
    "campaign",
    "sensors",
    "robustness",
    "simulate",
    "isolability",
];

/// The valid logs, built once (Parquet and MCAP take a writer each).
pub struct Logs {
    /// The Parquet log.
    pub parquet: Vec<u8>,
    /// The MCAP log.
    pub mcap: Vec<u8>,
}

impl Logs {
    /// Write them.
    pub fn new() -> Logs {
        Logs {
            parquet: cmd_logs::parquet(),
            mcap: cmd_logs::mcap(),
        }
    }
}

impl Default for Logs {
    fn default() -> Logs {
        Logs::new()
    }
}

/// A case of `target` drawn from `c`.
pub fn case(target: &str, c: &mut Choices, logs: &Logs) -> CmdCase {
    match target {
        "replay/mapping" => mapping_case(c),
        "replay/csv" => log_case("csv", cmd_logs::csv_case(c)),
        "replay/parquet" => log_case("parquet", cmd_logs::parquet_case(c, &logs.parquet)),
        "replay/mcap" => log_case("mcap", cmd_logs::mcap_case(c, &logs.mcap)),
        "campaign" => campaign_case(c),
        "sensors" => sensors_case(c),
        "robustness" => spec_command("robustness", c),
        "simulate" => simulate_case(c),
        _ => isolability_case(c),
    }
}

/// The servo model, as the command line names it.
const MODEL: &str = "{root}/models/servo.json";

/// The mapping of the generated CSV and Parquet logs (servo-columns.json with thresholds).
fn mapping() -> Value {
    json!({
        "time": "t",
        "outputs": { "a_g": "a_g", "a_m_dot": "a_m_dot", "I": { "column": "I", "scale": 1.0 } },
        "inputs": { "u": "u" },
        "signals": {
            "q1": "q1", "q1_dot": "q1_dot", "q3": "q3", "q3_dot": "q3_dot",
            "q3_ddot": { "derivative": "q3_dot", "filter_s": 0.002 }
        },
        "initial_state": { "a_g": "a_g", "a_m_dot": "a_m_dot", "I": "I" },
        "detection": { "thresholds": { "d1": 2e-3, "d2": 0.5, "d3": 40.0 }, "arm_s": 0.005 },
        "timing": { "gap_s": 0.01, "on_gap": "restart" }
    })
}

/// The mapping of the generated MCAP log: every column a field of the one JSON topic.
fn mcap_mapping() -> Value {
    let col = |name: &str| json!({ "column": format!("{}.{name}", cmd_logs::TOPIC) });
    let mut m = mapping();
    m["time"] = col("t");
    for (group, names) in [
        ("outputs", &["a_g", "a_m_dot", "I"][..]),
        ("inputs", &["u"]),
        ("initial_state", &["a_g", "a_m_dot", "I"]),
    ] {
        for name in names {
            m[group][name] = col(name);
        }
    }
    for name in ["q1", "q1_dot", "q3", "q3_dot"] {
        m["signals"][name] = col(name);
    }
    // A derivative's channel is a channel: a dotted MCAP name needs the `column` form.
    m["signals"]["q3_ddot"] = json!({ "derivative": col("q3_dot"), "filter_s": 0.002 });
    m
}

/// `lda replay` of `log.<ext>` under `map.json`.
fn replay_args(ext: &str) -> Vec<String> {
    let log = format!("{{dir}}/log.{ext}");
    ["replay", MODEL, log.as_str(), "--map", "{dir}/map.json"]
        .into_iter()
        .chain(["--out", "{dir}/out", "--no-figures"])
        .map(String::from)
        .collect()
}

/// A log mutation replayed under the valid mapping.
fn log_case(ext: &str, log: LogCase) -> CmdCase {
    let map = if ext == "mcap" {
        mcap_mapping()
    } else {
        mapping()
    };
    CmdCase {
        label: format!("replay/{ext} {}", log.label),
        files: vec![
            ("map.json".into(), json::text(&map).into_bytes()),
            (format!("log.{ext}"), log.bytes),
        ],
        args: replay_args(ext),
        expect: log.expect,
    }
}

/// A mapping mutation over the valid CSV log.
fn mapping_case(c: &mut Choices) -> CmdCase {
    let doc = mapping();
    let case = match c.below(4) {
        0 => Case::text("valid", json::text(&doc), Expect::Valid),
        1 | 2 => mapping_known(c, &doc),
        _ => mutate::any(c, &doc, "mapping"),
    };
    CmdCase {
        label: format!("replay/mapping {}", case.label),
        files: vec![
            ("map.json".into(), case.bytes),
            ("log.csv".into(), cmd_logs::csv()),
        ],
        args: replay_args("csv"),
        expect: case.expect,
    }
}

/// A mutation of the mapping `doc` known to make it invalid, with what its error must name.
fn mapping_known(c: &mut Choices, doc: &Value) -> Case {
    let p = |s: &[&str]| Path(s.iter().map(|k| json::Key::Field(k.to_string())).collect());
    let (at, value, mark): (Path, Value, &str) = match c.below(10) {
        0 => (p(&["outputs", "I", "zz_extra"]), json!(1), "zz_extra"),
        1 => (
            p(&["outputs", "a_g"]),
            json!({ "column": "a_g", "expr": "a_g" }),
            "a_g",
        ),
        2 => (
            p(&["outputs", "a_m_dot"]),
            json!("no_such_column"),
            "no_such_column",
        ),
        3 => {
            let h = *c.pick(&[-1.0, 0.0, -1e-300]);
            (p(&["detection", "thresholds", "d2"]), json!(h), "d2")
        }
        4 => (p(&["detection", "thresholds", "d9"]), json!(1.0), "d9"),
        5 => (p(&["detection", "thresholds"]), json!({}), "thresholds"),
        6 => (
            p(&["timing", "gap_s"]),
            json!(*c.pick(&[0.0, -0.01])),
            "gap_s",
        ),
        7 => (p(&["zz_extra"]), json!(1), "zz_extra"),
        8 => (
            p(&["signals", "q3_ddot", "filter_s"]),
            json!(-0.002),
            "filter_s",
        ),
        _ => (p(&["inputs", "no_such_input"]), json!("u"), "no_such_input"),
    };
    let label = format!("known: {value} at {at}");
    mutate::edited(doc, label, Expect::invalid(&[mark]), |d| {
        json::set(d, &at, value)
    })
}

/// A short servo scenario (20 ms at 2 kHz) with faults inside it and `sensors`.
fn scenario(sensors: Value) -> Value {
    json!({
        "name": "fuzz-short",
        "model": format!("{}/models/servo.json", crate::workspace().display()),
        "duration": 0.02, "plant_step": 5e-5, "sample_rate": 2000.0,
        "initial_state": { "a_g": 0.0, "a_g_dot": 0.5, "a_m": 0.0, "a_m_dot": 50.0, "I": 6.8 },
        "signals": { "q1": "sin(0.2*t)", "q1_dot": "0.2*cos(0.2*t)", "q3": "sin(t)",
                     "q3_dot": "cos(t)", "q3_ddot": "-sin(t)" },
        "controller": { "reference": "sin(0.5*t)", "reference_dot": "0.5*cos(0.5*t)",
                        "reference_ddot": "-0.25*sin(0.5*t)", "kp": 400.0, "kd": 40.0, "kc": 0.5 },
        "faults": [
            { "fault": "d1", "start": 0.005, "end": 0.015, "size": "0.02" },
            { "fault": "d3", "start": 0.01, "end": 0.02, "size": "0.2" }
        ],
        "sensors": sensors,
        "variants": ["exact"]
    })
}

/// The campaign over [`scenario`].
fn campaign() -> Value {
    json!({
        "name": "fuzz-campaign",
        "scenario": "scenario.json",
        "runs": 3,
        "seed": 1,
        "sensors": { "I": { "noise": { "uniform": [0.005, 0.02] } }, "a_g": { "quantum": 4.79e-5 } },
        "faults": { "d3": { "size": { "uniform": [0.1, 0.3] } } },
        "fault_free": false
    })
}

/// A campaign mutation (the file or its scenario's variants).
fn campaign_case(c: &mut Choices) -> CmdCase {
    let doc = campaign();
    let mut scen = scenario(json!({}));
    let case = match c.below(5) {
        0 => Case::text("valid", json::text(&doc), Expect::Valid),
        1 | 2 => campaign_known(c, &doc),
        3 if c.chance(40) => {
            scen["variants"] = json!(["exact", "exact"]);
            Case::text(
                "variant twice",
                json::text(&doc),
                Expect::invalid(&["exact"]),
            )
        }
        _ => distribution_marks(mutate::any(c, &doc, "campaign")),
    };
    CmdCase {
        label: format!("campaign {}", case.label),
        files: vec![
            ("campaign.json".into(), case.bytes),
            ("scenario.json".into(), json::text(&scen).into_bytes()),
        ],
        args: ["campaign", "{dir}/campaign.json", "--out", "{dir}/out"]
            .map(String::from)
            .to_vec(),
        expect: case.expect,
    }
}

/// The forms of a campaign's distributions (lda-runtime's `campaign::draw`).
const DISTRIBUTIONS: [&str; 5] = [
    "uniform",
    "normal",
    "log_uniform",
    "relative_normal",
    "choice",
];

/// `case` with each mark that is a path into a distribution's arguments cut to the
/// distribution's path: an error there names the distribution and its form.
fn distribution_marks(mut case: Case) -> Case {
    if let Expect::Invalid { marks, .. } = &mut case.expect {
        for m in marks.iter_mut() {
            let cut = DISTRIBUTIONS.iter().find_map(|d| m.find(&format!(".{d}")));
            if let Some(at) = cut {
                m.truncate(at);
            }
        }
    }
    case
}

/// A mutation of the campaign `doc` known to make it invalid.
fn campaign_known(c: &mut Choices, doc: &Value) -> Case {
    let p = |s: &[&str]| Path(s.iter().map(|k| json::Key::Field(k.to_string())).collect());
    let noise = p(&["sensors", "I", "noise", "uniform"]);
    let (at, value, mark): (Path, Value, &str) = match c.below(10) {
        0 => (p(&["runs"]), json!(0), "runs"),
        1 => (noise, json!([0.02, 0.005]), "uniform"),
        // A valid distribution whose draws a sensor refuses: named at the distribution.
        2 => (noise, json!([-0.02, -0.005]), "$.sensors.I.noise"),
        3 => (p(&["faults", "d9"]), json!({ "size": 0.1 }), "d9"),
        4 => (p(&["sensors", "zz"]), json!({ "noise": 0.1 }), "zz"),
        5 => (
            p(&["name"]),
            json!(*c.pick(&["../up", "a/b", "", "."])),
            "name",
        ),
        6 => (
            p(&["scenario"]),
            json!("no-such-scenario.json"),
            "no-such-scenario.json",
        ),
        // Every run stops (non-finite): a campaign of stopped runs is no result.
        7 => (p(&["faults", "d3", "size"]), json!(1e308), "stopped"),
        8 => (p(&["sensors", "a_g", "quantum"]), json!(-1.0), "quantum"),
        _ => (p(&["zz_extra"]), json!(1), "zz_extra"),
    };
    let label = format!("known: {value} at {at}");
    mutate::edited(doc, label, Expect::invalid(&[mark]), |d| {
        json::set(d, &at, value)
    })
}

/// The sensor spec (models/sensors/servo-realistic.json without its notes).
fn spec() -> Value {
    json!({ "sensors": {
        "a_g": { "bits": 17, "range": [-std::f64::consts::PI, std::f64::consts::PI] },
        "a_m_dot": { "noise": 0.05, "bias": 0.01 },
        "I": { "noise": 0.01, "bits": 12, "range": [-20.0, 20.0], "delay": 1 }
    }})
}

/// A mutation of the sensor spec (the `sensors` map of `doc`, which is a spec file or a
/// scenario), as a case.
fn spec_case(c: &mut Choices, doc: &Value, origin: &str) -> Case {
    match c.below(4) {
        0 => Case::text("valid", json::text(doc), Expect::Valid),
        1 | 2 => spec_known(c, doc, origin),
        _ => mutate::any(c, doc, origin),
    }
}

/// A mutation of the spec's sensors known to make it invalid (the saturation outside the
/// bits range is of unknown validity: refused or clamped, it must not panic). An output the
/// model lacks is refused in a scenario but ignored in a spec file (`origin` "spec": one
/// spec serves every candidate set, models/sensors/README.md).
fn spec_known(c: &mut Choices, doc: &Value, origin: &str) -> Case {
    let s = |out: &str, field: &str| {
        let keys = ["sensors", out, field];
        Path(
            keys.iter()
                .map(|k| json::Key::Field(k.to_string()))
                .collect(),
        )
    };
    let (at, value, mark): (Path, Value, &str) = match c.below(12) {
        0 => (s("a_m_dot", "noise"), json!(-0.05), "noise"),
        1 => (s("a_g", "bits"), json!(*c.pick(&[0, 65, 1000])), "bits"),
        2 => (s("a_g", "bits"), json!(1.5), "bits"),
        3 => (s("I", "range"), json!([20.0, -20.0]), "range"),
        4 => (s("a_m_dot", "quantum"), json!(-1e-3), "quantum"),
        5 => (s("I", "delay"), json!(*c.pick(&[-1.0, 1.5])), "delay"),
        6 => (s("I", "saturation"), json!([5.0, -5.0]), "saturation"),
        7 => {
            let at = Path(vec![json::Key::Field("sensors".into())]).field("no_such_output");
            if origin == "spec" {
                let label = format!("an output the model lacks at {at}");
                return mutate::edited(doc, label, Expect::Valid, |d| {
                    json::set(d, &at, json!({ "noise": 0.1 }))
                });
            }
            (at, json!({ "noise": 0.1 }), "no_such_output")
        }
        8 => (s("I", "zz_extra"), json!(1), "zz_extra"),
        9 => (s("a_m_dot", "noise"), json!(1e308), "noise"),
        10 => {
            let at = s("I", "saturation");
            let label = format!("saturation outside the bits range at {at}");
            return mutate::edited(doc, label, Expect::Unknown, |d| {
                json::set(d, &at, json!([30.0, 40.0]))
            });
        }
        _ => (s("a_g", "range"), json!([1.0, 1.0]), "range"),
    };
    let label = format!("known: {value} at {at}");
    mutate::edited(doc, label, Expect::invalid(&[mark]), |d| {
        json::set(d, &at, value)
    })
}

/// `lda <command> MODEL --sensors|--spec spec.json` over a mutated spec.
fn spec_command(command: &str, c: &mut Choices) -> CmdCase {
    let case = spec_case(c, &spec(), "spec");
    let flag = if command == "robustness" {
        "--sensors"
    } else {
        "--spec"
    };
    let mut args: Vec<String> = [command, MODEL, flag, "{dir}/spec.json"]
        .map(String::from)
        .to_vec();
    if command == "sensors" {
        args.extend(sensors_args(&mut Choices::new(&[])).0);
    }
    CmdCase {
        label: format!("{command} {}", case.label),
        files: vec![("spec.json".into(), case.bytes)],
        args,
        expect: case.expect,
    }
}

/// `lda sensors`' arguments besides the spec, valid or mutated: the arguments and, for a
/// mutated one, the mark of its error.
fn sensors_args(c: &mut Choices) -> (Vec<String>, Option<&'static str>) {
    let (mut sizes, mut cands, mut target) = ("d1=0.02,d2=0.02,d3=0.2", "a_g,a_m_dot,I", "5%");
    // Decision 0 (and an exhausted sequence) keeps every argument valid.
    let mark = match c.below(8) {
        0 | 7 => None,
        1 => {
            sizes = "d1=0.02,d1=0.03,d2=0.02,d3=0.2";
            Some("d1")
        }
        2 => {
            sizes = *c.pick(&[
                "d1=nan,d2=0.02,d3=0.2",
                "d1=inf,d2=0.02,d3=0.2",
                "d1=,d2=1,d3=1",
            ]);
            Some("d1")
        }
        3 => {
            sizes = "d1=0.02,d2=0.02,d3=0.2,d9=1";
            Some("d9")
        }
        4 => {
            cands = "a_g,a_g,I";
            Some("a_g")
        }
        5 => {
            cands = "a_g,zz,I";
            Some("zz")
        }
        _ => {
            target = *c.pick(&["-5%", "abc", "0", "nan"]);
            Some("target")
        }
    };
    // `--target=…`: a value such as `-5%` would otherwise read as an option.
    let target = format!("--target={target}");
    let args = ["--sizes", sizes, "--candidates", cands, target.as_str()];
    (args.map(String::from).to_vec(), mark)
}

/// `lda sensors`: a mutated spec, or the valid spec with mutated arguments.
fn sensors_case(c: &mut Choices) -> CmdCase {
    if c.chance(70) {
        return spec_command("sensors", c);
    }
    let (extra, mark) = sensors_args(c);
    let mut args: Vec<String> = ["sensors", MODEL, "--spec", "{dir}/spec.json"]
        .map(String::from)
        .to_vec();
    args.extend(extra.iter().cloned());
    let expect = mark.map_or(Expect::Valid, |m| Expect::invalid(&[m]));
    CmdCase {
        label: format!("sensors arguments {}", extra.join(" ")),
        files: vec![("spec.json".into(), json::text(&spec()).into_bytes())],
        args,
        expect,
    }
}

/// `lda simulate` of the short scenario with a mutated `sensors` map.
fn simulate_case(c: &mut Choices) -> CmdCase {
    let doc = scenario(spec()["sensors"].clone());
    let case = spec_case(c, &doc, "scenario");
    CmdCase {
        label: format!("simulate {}", case.label),
        files: vec![("scenario.json".into(), case.bytes)],
        args: ["simulate", "{dir}/scenario.json", "--out", "{dir}/out"]
            .map(String::from)
            .to_vec(),
        expect: case.expect,
    }
}

/// `lda isolability` of a generated model, valid or mutated. A valid model's analysis may
/// still refuse it (its validity for the analysis is unknown); a mutation the model reader
/// must refuse keeps its expectation.
fn isolability_case(c: &mut Choices) -> CmdCase {
    let lim = model_gen::Limits {
        states: 3,
        depth: 3,
        chain: 20,
    };
    let data: Vec<u32> = (0..600)
        .map(|_| c.below(u32::MAX as usize) as u32)
        .collect();
    let g = model_gen::model(&mut Choices::new(&data), lim);
    let case = match c.below(3) {
        0 => Case::text("generated", json::text(&g.doc), Expect::Unknown),
        1 => model_mut::known(c, &g),
        _ => mutate::any(c, &g.doc, "model"),
    };
    let expect = match case.expect {
        Expect::Valid => Expect::Unknown,
        e => e,
    };
    CmdCase {
        label: format!("isolability {}", case.label),
        files: vec![("model.json".into(), case.bytes)],
        args: vec!["isolability".into(), "{dir}/model.json".into()],
        expect,
    }
}
