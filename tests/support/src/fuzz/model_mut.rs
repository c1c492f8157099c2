//! Mutations of a generated model that break one rule of `models/README.md` in a known place,
//! each with the JSON path (and, inside an expression, the column) its error must name.

use crate::fuzz::case::{Case, Expect, Gate};
use crate::fuzz::grammar::Choices;
use crate::fuzz::json::{self, Path};
use crate::fuzz::model_gen::{Generated, Slot};
use crate::fuzz::mutate::{self, edited};
use serde_json::{json, Value};

/// Where a mutation applies and what it puts there.
type Mutation = fn(&mut Choices, &Generated) -> Option<Case>;

/// The model mutations with known validity, by name.
const MUTATIONS: [(&str, Mutation); 25] = [
    ("missing-field", missing_field),
    ("unknown-field", unknown_field),
    ("unknown-name", unknown_name),
    ("unknown-function", unknown_function),
    ("unbalanced-paren", unbalanced_paren),
    ("number-out-of-range", number_out_of_range),
    ("nesting-too-deep", nesting_too_deep),
    ("sum-too-deep", sum_too_deep),
    ("wrong-arity", wrong_arity),
    ("degree-too-high", degree_too_high),
    ("state-in-linear-part", state_in_linear_part),
    ("input-outside-g", input_outside_g),
    ("empty-array", empty_array),
    ("dimension", dimension),
    ("duplicate-name", duplicate_name),
    ("bad-identifier", bad_identifier),
    ("output-not-a-state", output_not_a_state),
    ("fault-column", fault_column),
    ("fault-fields", fault_fields),
    ("signal-derivative", signal_derivative),
    ("expression-cycle", expression_cycle),
    ("non-finite-at-point", non_finite_at_point),
    ("long-chain", long_chain),
    ("extreme-values", extreme_values),
    ("gated", gated),
];

/// One known-validity mutation of `g` (falls back to a truncation where the drawn one does not
/// apply to this model).
pub fn known(c: &mut Choices, g: &Generated) -> Case {
    crate::fuzz::mutate::known(c, g, &g.doc, "model", &MUTATIONS)
}

/// The source text of the entry at `slot`.
fn source(g: &Generated, slot: &Slot) -> String {
    crate::fuzz::mutate::source(&g.doc, &slot.path)
}

/// A random expression entry and its text.
fn slot<'g>(c: &mut Choices, g: &'g Generated, linear_only: bool) -> Option<(&'g Slot, String)> {
    let slots: Vec<&Slot> = g
        .slots
        .iter()
        .filter(|s| s.linear || !linear_only)
        .collect();
    let s = *slots.get(c.below(slots.len()))?;
    Some((s, source(g, s)))
}

/// The entry at a random slot replaced by `(src) + tail`; the error names the slot's path,
/// `marks` and, where `at_tail`, the column of the first character of `tail`.
fn appended(
    c: &mut Choices,
    g: &Generated,
    linear_only: bool,
    tail: &str,
    at_tail: bool,
    marks: &[&str],
) -> Option<Case> {
    let (s, src) = slot(c, g, linear_only)?;
    let head = format!("({src}) + ");
    let text = format!("{head}{tail}");
    let path = s.path.to_string();
    let col = format!("column {}", head.chars().count() + 1);
    let mut all = vec![path.as_str()];
    if at_tail {
        all.push(col.as_str());
    }
    all.extend_from_slice(marks);
    let label = format!("{text:?} at {path}");
    Some(edited(&g.doc, label, Expect::invalid(&all), |d| {
        json::set(d, &s.path, json!(text))
    }))
}

fn missing_field(c: &mut Choices, g: &Generated) -> Option<Case> {
    let root = Path::root();
    let mut required: Vec<Path> = ["name", "states", "outputs", "F", "faults"]
        .iter()
        .map(|k| root.field(k))
        .collect();
    required.push(root.field("states").index(0).field("name"));
    for key in ["name", "size", "regressor"] {
        required.push(root.field("faults").index(0).field(key));
    }
    for (map, names) in [
        ("parameters", &g.names.parameters),
        ("signals", &g.names.signals),
    ] {
        if let Some(name) = names.first() {
            required.push(root.field(map).field(name).field("value"));
        }
    }
    crate::fuzz::mutate::missing_field(c, &g.doc, &required)
}

fn unknown_field(c: &mut Choices, g: &Generated) -> Option<Case> {
    let root = Path::root();
    let mut objects = vec![root.clone(), root.field("states").index(0)];
    objects.push(root.field("faults").index(0));
    if let Some(p) = g.names.parameters.first() {
        objects.push(root.field("parameters").field(p));
    }
    crate::fuzz::mutate::unknown_field(c, &g.doc, &objects)
}

fn unknown_name(c: &mut Choices, g: &Generated) -> Option<Case> {
    appended(c, g, false, "zz_nope", true, &["unknown name `zz_nope`"])
}

fn unknown_function(c: &mut Choices, g: &Generated) -> Option<Case> {
    appended(c, g, false, "zz_fn(1)", true, &["unknown function `zz_fn`"])
}

fn unbalanced_paren(c: &mut Choices, g: &Generated) -> Option<Case> {
    let (s, src) = slot(c, g, false)?;
    let len = src.chars().count();
    let (text, column, what) = if c.chance(50) {
        (format!("({src}"), len + 2, "unclosed `(`")
    } else {
        (format!("{src})"), len + 1, "unexpected `)`")
    };
    let path = s.path.to_string();
    let col = format!("column {column}");
    let marks = [path.as_str(), col.as_str(), what];
    Some(edited(
        &g.doc,
        format!("{text:?} at {path}"),
        Expect::invalid(&marks),
        |d| json::set(d, &s.path, json!(text)),
    ))
}

fn number_out_of_range(c: &mut Choices, g: &Generated) -> Option<Case> {
    let n = *c.pick(&["1e999", "1e99999999999999999999", "2.5E+400"]);
    appended(c, g, false, n, true, &["out of range"])
}

fn nesting_too_deep(c: &mut Choices, g: &Generated) -> Option<Case> {
    let (s, src) = slot(c, g, false)?;
    let depth = c.range(129, 2000);
    let text = if c.chance(50) {
        format!("{}{src}{}", "(".repeat(depth), ")".repeat(depth))
    } else {
        format!("{}{src}", "-".repeat(depth))
    };
    let path = s.path.to_string();
    let marks = [path.as_str(), "nested too deeply"];
    Some(edited(
        &g.doc,
        format!("depth {depth} at {path}"),
        Expect::invalid(&marks),
        |d| json::set(d, &s.path, json!(text)),
    ))
}

fn sum_too_deep(c: &mut Choices, g: &Generated) -> Option<Case> {
    let (s, src) = slot(c, g, false)?;
    let terms = c.range(1001, 5000);
    let text = format!("({src}){}", " + 1".repeat(terms));
    let path = s.path.to_string();
    let marks = [path.as_str(), "too deep"];
    Some(edited(
        &g.doc,
        format!("{terms} terms at {path}"),
        Expect::invalid(&marks),
        |d| json::set(d, &s.path, json!(text)),
    ))
}

fn wrong_arity(c: &mut Choices, g: &Generated) -> Option<Case> {
    let call = *c.pick(&["sin(1, 2)", "min(1)", "sat(1, 2, 3)", "sign()", "max()"]);
    appended(c, g, false, call, true, &["takes"])
}

fn degree_too_high(c: &mut Choices, g: &Generated) -> Option<Case> {
    let factors = c.range(17, 40);
    let tail = vec!["sin(1)^64"; factors].join("*");
    appended(c, g, false, &tail, false, &["degree"])
}

fn state_in_linear_part(c: &mut Choices, g: &Generated) -> Option<Case> {
    let via_expr = c.chance(50) && !g.names.state_exprs.is_empty();
    let (name, mark) = if via_expr {
        let e = c.pick(&g.names.state_exprs).clone();
        (e.clone(), format!("through `{e}`"))
    } else {
        let x = c.pick(&g.names.states).clone();
        (x.clone(), format!("depends on the state `{x}`"))
    };
    appended(c, g, true, &name, true, &[&mark])
}

/// An input outside G and the faults' regressors and excitations, where inputs may be.
fn input_outside_g(c: &mut Choices, g: &Generated) -> Option<Case> {
    let u = g.names.inputs.first()?;
    let law = |s: &Slot| {
        let p = s.path.to_string();
        p.ends_with(".regressor") || p.ends_with(".excitation")
    };
    let slots: Vec<&Slot> = g.slots.iter().filter(|s| !law(s)).collect();
    let s = *slots.get(c.below(slots.len()))?;
    let head = format!("({}) + ", source(g, s));
    let path = s.path.to_string();
    let col = format!("column {}", head.chars().count() + 1);
    let marks = [path.as_str(), col.as_str(), "may enter only through G"];
    let label = format!("{head}{u:?} at {path}");
    Some(edited(&g.doc, label, Expect::invalid(&marks), |d| {
        json::set(d, &s.path, json!(format!("{head}{u}")))
    }))
}

fn empty_array(c: &mut Choices, g: &Generated) -> Option<Case> {
    let root = Path::root();
    let mut targets = vec![root.field("states"), root.field("outputs"), root.field("F")];
    for key in ["B", "G", "C"] {
        if json::get(&g.doc, &root.field(key)).is_some() {
            targets.push(root.field(key));
        }
    }
    crate::fuzz::mutate::emptied(c, &g.doc, &targets)
}

/// A row of F, G, C or B one entry short or long, or a matrix one row short.
fn dimension(c: &mut Choices, g: &Generated) -> Option<Case> {
    let root = Path::root();
    let n = g.names.states.len();
    let mut targets = vec![root.field("F"), root.field("F").index(c.below(n))];
    for key in ["G", "C"] {
        if let Some(Value::Array(rows)) = json::get(&g.doc, &root.field(key)) {
            targets.push(root.field(key).index(c.below(rows.len())));
        }
    }
    if json::get(&g.doc, &root.field("B")).is_some() {
        targets.push(root.field("B"));
    }
    let at = targets[c.below(targets.len())].clone();
    let grow = c.chance(50);
    let path = at.to_string();
    Some(edited(
        &g.doc,
        format!("{path} {}", if grow { "+1" } else { "-1" }),
        Expect::invalid(&[&path, "wrong dimensions"]),
        |d| {
            if let Some(Value::Array(a)) = json::get_mut(d, &at) {
                match (grow, a.first().cloned()) {
                    (true, Some(first)) => a.push(first),
                    _ => drop(a.pop()),
                }
            }
        },
    ))
}

/// A parameter or signal named like a state.
fn duplicate_name(c: &mut Choices, g: &Generated) -> Option<Case> {
    let x = c.pick(&g.names.states).clone();
    let map = *c.pick(&["parameters", "signals"]);
    let path = format!("$.{map}.{x}");
    let marks = [path.as_str(), "defined more than once"];
    Some(edited(&g.doc, path.clone(), Expect::invalid(&marks), |d| {
        let Value::Object(root) = d else { return };
        let entry = root.entry(map).or_insert_with(|| json!({}));
        if let Value::Object(m) = entry {
            m.insert(x, json!({ "value": 1.0 }));
        }
    }))
}

fn bad_identifier(c: &mut Choices, g: &Generated) -> Option<Case> {
    let bad = *c.pick(&["1x", "a-b", "", "é", "x y", "sin(", "_.", "x\u{0}"]);
    let i = c.below(g.names.states.len());
    let at = Path::root().field("states").index(i).field("name");
    let path = at.to_string();
    let marks = [path.as_str(), "not a valid name"];
    Some(edited(
        &g.doc,
        format!("{bad:?} at {path}"),
        Expect::invalid(&marks),
        |d| json::set(d, &at, json!(bad)),
    ))
}

fn output_not_a_state(c: &mut Choices, g: &Generated) -> Option<Case> {
    if !g.outputs_are_states {
        return None;
    }
    let Some(Value::Array(outs)) = json::get(&g.doc, &Path::root().field("outputs")) else {
        return None;
    };
    let at = Path::root().field("outputs").index(c.below(outs.len()));
    let path = at.to_string();
    let marks = [path.as_str(), "unknown name `zz_out`"];
    Some(edited(&g.doc, path.clone(), Expect::invalid(&marks), |d| {
        json::set(d, &at, json!("zz_out"))
    }))
}

/// A fault that enters an unknown state, gives both `enters` and `column`, or neither.
fn fault_column(c: &mut Choices, g: &Generated) -> Option<Case> {
    let at = Path::root().field("faults").index(0);
    let mut doc = g.doc.clone();
    let f = json::get_mut(&mut doc, &at)?.as_object_mut()?;
    let (what, marks) = match c.below(3) {
        0 => {
            f.insert("enters".into(), json!("zz_state"));
            f.shift_remove("column");
            let marks = vec![format!("{at}.enters"), "unknown name `zz_state`".into()];
            ("enters an unknown state", marks)
        }
        1 => {
            f.insert("enters".into(), json!("zz_state"));
            f.insert("column".into(), json!(vec![0; g.names.states.len()]));
            (
                "enters and column",
                vec![at.to_string(), "exactly one".into()],
            )
        }
        _ => {
            f.shift_remove("enters");
            f.shift_remove("column");
            (
                "neither enters nor column",
                vec![at.to_string(), "exactly one".into()],
            )
        }
    };
    let marks: Vec<&str> = marks.iter().map(String::as_str).collect();
    Some(Case::text(what, json::text(&doc), Expect::invalid(&marks)))
}

/// A fault named twice, with both poles and gains, a malformed pole, or a negative threshold.
fn fault_fields(c: &mut Choices, g: &Generated) -> Option<Case> {
    let count = match json::get(&g.doc, &Path::root().field("faults")) {
        Some(Value::Array(a)) => a.len(),
        _ => return None,
    };
    let i = c.below(count);
    let at = Path::root().field("faults").index(i);
    let (field, value, mark) = match c.below(5) {
        0 if count > 1 => ("name", json!("d0"), "defined more than once"),
        1 => ("gains", json!([1.0]), "not both"),
        2 => ("hold_s", json!(-c.float(0.001, 5.0)), "≥ 0"),
        3 => ("min_excitation", json!(-1.0), "≥ 0"),
        _ => (
            "poles",
            json!([*c.pick(&["-50+", "--3", "x", "", "NaN", "inf"])]),
            "poles",
        ),
    };
    let (i, at) = if field == "name" {
        (count - 1, Path::root().field("faults").index(count - 1))
    } else {
        (i, at)
    };
    let path = format!("{at}.{field}");
    let marks = [path.as_str(), mark];
    Some(edited(&g.doc, path.clone(), Expect::invalid(&marks), |d| {
        let f = &mut d["faults"][i];
        if let Some(m) = f.as_object_mut() {
            // Exactly one of the two, unless the mutation is to give both.
            match field {
                "poles" => drop(m.shift_remove("gains")),
                "gains" => drop(m.insert("poles".into(), json!([-10.0]))),
                _ => {}
            }
            m.insert(field.to_string(), value);
        }
    }))
}

/// A derivative on a parameter, or a signal derivative that is unknown or the signal itself.
fn signal_derivative(c: &mut Choices, g: &Generated) -> Option<Case> {
    let (map, name, to) = match (g.names.parameters.first(), g.names.signals.first()) {
        (Some(p), _) if c.chance(40) => ("parameters", p, "zz_sig".to_string()),
        (_, Some(s)) => {
            let to = if c.chance(50) {
                s.clone()
            } else {
                "zz_sig".into()
            };
            ("signals", s, to)
        }
        _ => return None,
    };
    let path = format!("$.{map}.{name}.derivative");
    let marks = [path.as_str()];
    Some(edited(
        &g.doc,
        format!("{path} = {to}"),
        Expect::invalid(&marks),
        |d| d[map][name]["derivative"] = json!(to),
    ))
}

/// A named expression that uses itself.
fn expression_cycle(c: &mut Choices, g: &Generated) -> Option<Case> {
    let names: Vec<&String> = g
        .names
        .free_exprs
        .iter()
        .chain(&g.names.state_exprs)
        .collect();
    let e = (*names.get(c.below(names.len()))?).clone();
    let at = Path::root().field("expressions").field(&e).field("expr");
    let src = crate::fuzz::mutate::source(&g.doc, &at);
    Some(edited(
        &g.doc,
        format!("{e} uses itself"),
        Expect::invalid(&["$.expressions.", "cycle"]),
        |d| json::set(d, &at, json!(format!("({src}) + {e}"))),
    ))
}

/// An entry of F, G or a column that is not finite at the point: the analysis refuses it.
fn non_finite_at_point(c: &mut Choices, g: &Generated) -> Option<Case> {
    let tail = *c.pick(&["1/0", "-1/0", "sqrt(-1)", "ln(0)", "0/0"]);
    let (s, src) = slot(c, g, true)?;
    let path = s.path.to_string();
    let marks = [path.as_str(), "not finite"];
    let text = format!("({src}) + {tail}");
    Some(edited(
        &g.doc,
        format!("{text:?} at {path}"),
        Expect::invalid_at_point(&marks),
        |d| json::set(d, &s.path, json!(text)),
    ))
}

/// A long chain of named expressions (listed last first) that F uses: valid. Its first link
/// using the last one instead makes it a cycle.
fn long_chain(c: &mut Choices, g: &Generated) -> Option<Case> {
    let len = c.range(20, g.limits.chain.max(20));
    let cycle = c.chance(30);
    let link = |i: usize| format!("zc{i}");
    let mut doc = g.doc.clone();
    let exprs = doc
        .as_object_mut()?
        .entry("expressions")
        .or_insert_with(|| json!({}));
    let m = exprs.as_object_mut()?;
    for i in (0..len).rev() {
        let body = match (i, cycle) {
            (0, false) => "1".to_string(),
            (0, true) => link(len - 1),
            _ => format!("{} + 1", link(i - 1)),
        };
        m.insert(link(i), json!({ "expr": body }));
    }
    doc["F"][0][0] = json!(link(len - 1));
    let expect = if cycle {
        Expect::invalid(&["cycle"])
    } else {
        Expect::Valid
    };
    let label = format!("chain of {len}{}", if cycle { " with a cycle" } else { "" });
    Some(Case::text(label, json::text(&doc), expect))
}

/// Finite numbers at the edges of f64 as values of parameters, signals and states: valid
/// for the reader, which leaves the point to the analysis (that must not panic on them).
fn extreme_values(c: &mut Choices, g: &Generated) -> Option<Case> {
    let mut doc = g.doc.clone();
    let mut places: Vec<Path> = Vec::new();
    for (map, names) in [
        ("parameters", &g.names.parameters),
        ("signals", &g.names.signals),
    ] {
        places.extend(
            names
                .iter()
                .map(|n| Path::root().field(map).field(n).field("value")),
        );
    }
    for i in 0..g.names.states.len() {
        places.push(Path::root().field("states").index(i).field("value"));
    }
    let mut changed = Vec::new();
    for _ in 0..c.range(1, 3) {
        let at = places[c.below(places.len())].clone();
        let v = *c.pick(&mutate::EXTREMES);
        json::set(&mut doc, &at, json!(v));
        changed.push(format!("{at} = {v:e}"));
    }
    Some(Case::text(
        changed.join(", "),
        json::text(&doc),
        Expect::Valid,
    ))
}

/// The mutations the readers accept today and refuse once issue 12 lands.
fn gated(c: &mut Choices, g: &Generated) -> Option<Case> {
    match c.below(4) {
        0 => crate::fuzz::mutate::duplicate_key(c, &g.doc, "model"),
        1 if g.outputs_are_states => {
            let mut doc = g.doc.clone();
            let first = doc["outputs"][0].clone();
            doc["outputs"].as_array_mut()?.push(first);
            let expect = Expect::gated(Gate::DuplicateOutput, &["$.outputs"]);
            Some(Case::text("duplicate output", json::text(&doc), expect))
        }
        2 if g.names.signals.len() >= 2 => {
            let mut doc = g.doc.clone();
            let s = &g.names.signals;
            for (i, name) in s.iter().enumerate() {
                doc["signals"][name]["derivative"] = json!(s[(i + 1) % s.len()]);
            }
            let expect = Expect::gated(Gate::DerivativeCycle, &["$.signals."]);
            Some(Case::text("derivative cycle", json::text(&doc), expect))
        }
        _ => {
            let mut doc = g.doc.clone();
            let zero = if c.chance(50) { json!(0) } else { json!("0") };
            doc["faults"][0]["regressor"] = zero;
            let expect = Expect::gated(Gate::ZeroRegressor, &["$.faults[0].regressor"]);
            Some(Case::text("zero regressor", json::text(&doc), expect))
        }
    }
}
