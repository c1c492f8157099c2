//! Scenario files (`models/scenarios/README.md`) on the servo model: valid ones with random
//! durations, steps and rates that fit, signals and the controller's reference as expressions
//! of `t`, fault schedules, sensors and variants; and mutations that break one rule in a
//! known place.

use crate::fuzz::case::{Case, Expect};
use crate::fuzz::grammar::{expression, prose, Choices, Vocab};
use crate::fuzz::json::{self, Path};
use crate::fuzz::mutate::edited;
use lda_synth::Model;
use serde_json::{json, Map, Value};

/// A generated scenario and its expression entries.
pub struct Generated {
    /// The scenario file as JSON.
    pub doc: Value,
    /// Paths of the expressions whose errors carry a column (signals, fault sizes).
    pub slots: Vec<Path>,
}

/// An expression of `t`.
fn of_t(c: &mut Choices) -> String {
    let names = ["t".to_string()];
    let vocab = Vocab {
        names: &names,
        positive: &[],
        full: false,
    };
    expression(c, &vocab, 3).render(c)
}

/// A valid scenario for `model` drawn from `c`.
pub fn scenario(c: &mut Choices, model: &Model) -> Generated {
    let mut g = Generated {
        doc: json!({ "name": format!("fuzz-{}", c.below(100)) }),
        slots: Vec::new(),
    };
    if c.chance(30) {
        g.doc["description"] = prose(c).into();
    }
    g.doc["model"] = json!(*c.pick(&["../servo.json", "servo.json", "/nowhere/ü.json", ""]));
    g.doc["duration"] = json!(c.float(0.001, 60.0));
    timing(c, &mut g.doc);
    if c.chance(50) {
        let mut init = Map::new();
        for s in &model.states {
            if c.chance(50) {
                init.insert(s.name.clone(), json!(c.float(-10.0, 10.0)));
            }
        }
        g.doc["initial_state"] = Value::Object(init);
    }
    let mut signals = Map::new();
    for s in &model.signals {
        if c.below(10) > 0 {
            g.slots.push(Path::root().field("signals").field(&s.name));
            signals.insert(s.name.clone(), json!(of_t(c)));
        }
    }
    g.doc["signals"] = Value::Object(signals);
    g.doc["controller"] = controller(c, model);
    if c.chance(20) {
        let q = c.pick(&model.parameters);
        g.doc["plant"] = json!({ "parameters": { q.name.clone(): c.float(-10.0, 10.0) } });
    }
    if c.chance(20) {
        g.doc["seed"] = json!(c.below(1000));
    }
    faults(c, model, &mut g);
    sensors(c, model, &mut g.doc);
    if c.chance(15) {
        g.doc["controller_inputs"] = json!(*c.pick(&["measured", "true"]));
    }
    if c.chance(15) {
        let f = c.pick(&model.faults);
        g.doc["detection"] = json!({
            "thresholds": { f.name.clone(): c.float(1e-6, 10.0) },
            "false_alarm": c.float(1e-4, 0.1),
            "arm_s": c.float(0.0, 1.0),
        });
    }
    if c.chance(50) {
        let v = *c.pick(&[
            &["exact"][..],
            &["frozen"],
            &["exact", "frozen"],
            &["frozen", "exact"],
        ]);
        g.doc["variants"] = json!(v);
    }
    if c.chance(30) {
        g.doc["notes"] = json!([prose(c)]);
    }
    g
}

/// The servo cascade (no `kind` or `"kind": "servo"`), or an open-loop or expressions
/// controller on the model's inputs and outputs.
fn controller(c: &mut Choices, model: &Model) -> Value {
    let u = |c: &mut Choices, e: &dyn Fn(&mut Choices) -> String| -> Value {
        let map: Map<String, Value> = model
            .inputs
            .iter()
            .map(|i| (i.name.clone(), json!(e(c))))
            .collect();
        Value::Object(map)
    };
    match c.below(4) {
        0 => json!({ "kind": "open_loop", "u": u(c, &of_t) }),
        1 => {
            let y = c.pick(&model.outputs).clone();
            let law = move |c: &mut Choices| format!("{} - {y}*({})", of_t(c), of_t(c));
            json!({ "kind": "expressions", "states": { "z": { "update": "z + dt" } }, "u": u(c, &law) })
        }
        k => {
            let mut v = json!({
                "reference": of_t(c), "reference_dot": of_t(c), "reference_ddot": of_t(c),
                "kp": c.float(0.0, 1000.0), "kd": c.float(0.0, 100.0), "kc": c.float(0.0, 2.15),
            });
            if k == 3 {
                v["kind"] = json!("servo");
            }
            v
        }
    }
}

/// `sample_rate` and `plant_step` (each optional) such that whole plant steps fit a sample
/// interval: the defaults are 1000 Hz and 1e-4 s.
fn timing(c: &mut Choices, doc: &mut Value) {
    let rate = *c.pick(&[1000.0, 100.0, 2000.0, 10000.0, 20000.0, 1.0]);
    let step = 1.0 / rate / c.range(1, 10) as f64;
    match c.below(4) {
        1 => doc["sample_rate"] = json!(rate),
        2 => doc["plant_step"] = json!(step.min(1e-3)),
        3 => {
            doc["sample_rate"] = json!(rate);
            doc["plant_step"] = json!(step);
        }
        _ => {}
    }
    if rate > 10000.0 && doc.get("plant_step").is_none() && doc.get("sample_rate").is_some() {
        doc["plant_step"] = json!(step);
    }
    if c.chance(30) {
        doc["observer_substeps"] = json!(c.range(1, 4));
    }
}

fn faults(c: &mut Choices, model: &Model, g: &mut Generated) {
    let count = c.range(0, 3);
    let list: Vec<Value> = (0..count)
        .map(|i| {
            let start = c.float(0.0, 30.0);
            g.slots
                .push(Path::root().field("faults").index(i).field("size"));
            json!({
                "fault": c.pick(&model.faults).name,
                "start": start,
                "end": start + c.float(0.001, 30.0),
                "size": of_t(c),
            })
        })
        .collect();
    if count > 0 || c.chance(30) {
        g.doc["faults"] = Value::Array(list);
    }
}

fn sensors(c: &mut Choices, model: &Model, doc: &mut Value) {
    if !c.chance(50) {
        return;
    }
    let mut map = Map::new();
    for y in &model.outputs {
        let mut s = Map::new();
        for (key, lo) in [
            ("noise", 0.0),
            ("bias", -1.0),
            ("quantum", 0.0),
            ("drift", 0.0),
        ] {
            if c.chance(50) {
                s.insert(key.into(), json!(c.float(lo, 1.0)));
            }
        }
        if c.chance(20) {
            s.insert("delay".into(), json!(c.below(5)));
        }
        if c.chance(20) {
            // lo ≤ 0 < hi: the limits overlap any converter range [-1, 1] below, as valid
            // sensors must.
            let lo = c.float(-10.0, 0.0);
            s.insert("saturation".into(), json!([lo, c.float(0.1, 10.0)]));
        }
        if c.chance(20) && !s.contains_key("quantum") {
            s.insert("bits".into(), json!(c.range(1, 24)));
            s.insert("range".into(), json!([-1.0, 1.0]));
        }
        map.insert(y.clone(), Value::Object(s));
    }
    doc["sensors"] = Value::Object(map);
}

/// Where a mutation applies and what it puts there.
type Mutation = fn(&mut Choices, &Generated) -> Option<Case>;

/// The scenario mutations with known validity, by name.
const MUTATIONS: [(&str, Mutation); 9] = [
    ("missing-field", missing_field),
    ("unknown-field", unknown_field),
    ("bad-expression", bad_expression),
    ("bad-controller", bad_controller),
    ("bad-number", bad_number),
    ("fault-window", fault_window),
    ("bad-variant", bad_variant),
    ("bad-controller-inputs", bad_controller_inputs),
    ("bad-false-alarm", bad_false_alarm),
];

/// One known-validity mutation of `g`.
pub fn known(c: &mut Choices, g: &Generated) -> Case {
    crate::fuzz::mutate::known(c, g, &g.doc, "scenario", &MUTATIONS)
}

/// Whether the generated controller is the servo cascade.
fn is_servo(g: &Generated) -> bool {
    g.doc["controller"]["kind"]
        .as_str()
        .is_none_or(|k| k == "servo")
}

fn missing_field(c: &mut Choices, g: &Generated) -> Option<Case> {
    let root = Path::root();
    let mut required: Vec<Path> = ["name", "model", "duration", "signals", "controller"]
        .iter()
        .map(|k| root.field(k))
        .collect();
    let servo_keys = [
        "reference",
        "reference_dot",
        "reference_ddot",
        "kp",
        "kd",
        "kc",
    ];
    for key in servo_keys.iter().filter(|_| is_servo(g)) {
        required.push(root.field("controller").field(key));
    }
    if json::get(&g.doc, &root.field("faults").index(0)).is_some() {
        for key in ["fault", "start", "end", "size"] {
            required.push(root.field("faults").index(0).field(key));
        }
    }
    crate::fuzz::mutate::missing_field(c, &g.doc, &required)
}

fn unknown_field(c: &mut Choices, g: &Generated) -> Option<Case> {
    let root = Path::root();
    let mut objects = vec![root.clone(), root.field("controller")];
    if json::get(&g.doc, &root.field("faults").index(0)).is_some() {
        objects.push(root.field("faults").index(0));
    }
    crate::fuzz::mutate::unknown_field(c, &g.doc, &objects)
}

/// A signal or fault size with a name other than `t` or a parse error, at its column.
fn bad_expression(c: &mut Choices, g: &Generated) -> Option<Case> {
    let at = g.slots.get(c.below(g.slots.len()))?.clone();
    let src = match json::get(&g.doc, &at) {
        Some(Value::String(s)) => s.clone(),
        _ => return None,
    };
    let head = format!("({src}) - ");
    let (tail, mark) = *c.pick(&[
        ("q3", "may use only `t`"),
        ("zz_fn(t)", "unknown function"),
        ("1e999", "out of range"),
        ("max(t)", "takes"),
        ("t $", "unexpected character"),
    ]);
    let offset = if tail == "t $" { 2 } else { 0 };
    let text = format!("{head}{tail}");
    let col = format!("column {}", head.chars().count() + 1 + offset);
    let path = at.to_string();
    let marks = [path.as_str(), col.as_str(), mark];
    Some(edited(
        &g.doc,
        format!("{text:?} at {path}"),
        Expect::invalid(&marks),
        |d| json::set(d, &at, json!(text)),
    ))
}

/// A controller gain out of range or a reference that names something else than `t`. (The
/// controller's expression errors name the path but, unlike the others, no column.)
fn bad_controller(c: &mut Choices, g: &Generated) -> Option<Case> {
    if !is_servo(g) {
        return None;
    }
    let (field, value, mark) = match c.below(5) {
        0 => ("kc", json!(2.16 + c.float(0.0, 10.0)), "unstable"),
        1 => ("kp", json!(-c.float(0.001, 10.0)), "≥ 0"),
        2 => ("kd", json!(-1.0), "≥ 0"),
        3 => ("reference", json!("sin(0.5*q)"), "only `t`"),
        _ => ("reference_dot", json!("cos(t"), "unclosed"),
    };
    let path = format!("$.controller.{field}");
    let marks = [path.as_str(), mark];
    Some(edited(&g.doc, path.clone(), Expect::invalid(&marks), |d| {
        d["controller"][field] = value
    }))
}

/// A duration, step or rate ≤ 0, a plant step longer than the sample interval, a bad sensor
/// value or a fractional substep count.
fn bad_number(c: &mut Choices, g: &Generated) -> Option<Case> {
    let (at, value) = match c.below(6) {
        0 => (Path::root().field("duration"), json!(-c.float(0.0, 5.0))),
        1 => (Path::root().field("plant_step"), json!(0.0)),
        2 => (Path::root().field("sample_rate"), json!(-1000.0)),
        3 => (Path::root().field("observer_substeps"), json!(1.5)),
        4 => (Path::root().field("observer_substeps"), json!(-1)),
        _ => {
            let y = Path::root().field("sensors").field("a_g");
            let what = *c.pick(&["noise", "quantum"]);
            return Some(edited(
                &g.doc,
                format!("{y}.{what} < 0"),
                Expect::invalid(&[&format!("{y}.{what}")]),
                |d| {
                    let s = &mut d["sensors"];
                    if !s.is_object() {
                        *s = json!({});
                    }
                    s["a_g"] = json!({});
                    s["a_g"][what] = json!(-0.5);
                },
            ));
        }
    };
    let path = at.to_string();
    Some(edited(
        &g.doc,
        path.clone(),
        Expect::invalid(&[&path]),
        |d| json::set(d, &at, value),
    ))
}

/// A fault schedule that ends before it starts.
fn fault_window(c: &mut Choices, g: &Generated) -> Option<Case> {
    json::get(&g.doc, &Path::root().field("faults").index(0))?;
    let start = c.float(0.0, 30.0);
    let end = start - c.float(0.0, 5.0);
    Some(edited(
        &g.doc,
        format!("start {start}, end {end}"),
        Expect::invalid(&["$.faults[0]", "start < end"]),
        |d| {
            d["faults"][0]["start"] = json!(start);
            d["faults"][0]["end"] = json!(end);
        },
    ))
}

fn bad_variant(c: &mut Choices, g: &Generated) -> Option<Case> {
    let v = *c.pick(&["Exact", "fast", "", "frozen "]);
    Some(edited(
        &g.doc,
        format!("variant {v:?}"),
        Expect::invalid(&["$.variants[0]", "unknown variant"]),
        |d| d["variants"] = json!([v]),
    ))
}

fn bad_controller_inputs(c: &mut Choices, g: &Generated) -> Option<Case> {
    let v = *c.pick(&["True", "ideal", "", "measured "]);
    Some(edited(
        &g.doc,
        format!("controller_inputs {v:?}"),
        Expect::invalid(&["$.controller_inputs", "unknown variant"]),
        |d| d["controller_inputs"] = json!(v),
    ))
}

fn bad_false_alarm(c: &mut Choices, g: &Generated) -> Option<Case> {
    let v = *c.pick(&[0.0, 1.0, 2.0, -0.5]);
    Some(edited(
        &g.doc,
        format!("false_alarm {v}"),
        Expect::invalid(&["$.detection.false_alarm", "0 < α < 1"]),
        |d| d["detection"] = json!({ "false_alarm": v }),
    ))
}
