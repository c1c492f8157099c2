//! Mutations that need no schema, so they apply to every reader and to the corpus seeds:
//! known invalid (a boolean where no field takes one, a non-finite or too deep JSON value,
//! truncation, bytes that are not UTF-8, a duplicate key once issue 12 lands) and of unknown
//! validity (byte flips, a removed member, `null`, a number at the edge of f64).

use crate::fuzz::case::{Case, Expect, Gate};
use crate::fuzz::grammar::Choices;
use crate::fuzz::json::{self, Path};
use serde_json::Value;

/// Finite numbers at the edges of f64 (and 0 with both signs).
pub const EXTREMES: [f64; 10] = [
    0.0,
    -0.0,
    5e-324,
    -2.2250738585072014e-308,
    1e-300,
    1e300,
    -1e300,
    f64::MAX,
    f64::MIN,
    1.2345678901234568e29,
];

/// Numbers JSON has no value for: out of the f64 range, or not JSON at all.
const NON_FINITE: [&str; 6] = [
    "1e999",
    "-1e999",
    "NaN",
    "Infinity",
    "-Infinity",
    "1e99999999999999999999",
];

/// One schema-free mutation of `doc` (a seed or a generated file), named after `origin`.
pub fn any(c: &mut Choices, doc: &Value, origin: &str) -> Case {
    let all = json::paths(doc);
    let at = all[c.below(all.len())].clone();
    let text = json::text(doc);
    let label = |kind: &str, what: &str| format!("{origin} {kind}: {what} at {at}");
    match c.below(10) {
        // A boolean where a number, string or object belongs (the few boolean fields, such
        // as a campaign's `fault_free`, may take either value: unknown).
        0 => {
            let mut v = doc.clone();
            json::set(&mut v, &at, Value::Bool(c.chance(50)));
            let path = at.to_string();
            let expect = match json::get(doc, &at) {
                Some(Value::Bool(_)) => Expect::Unknown,
                _ => Expect::invalid(&[&path]),
            };
            Case::text(label("boolean", ""), json::text(&v), expect)
        }
        1 => {
            let raw = *c.pick(&NON_FINITE);
            let t = json::with_raw(doc, &at, raw);
            Case::text(
                label("non-finite number", raw),
                t,
                Expect::invalid(&["line"]),
            )
        }
        2 => {
            let depth = c.range(129, 3000);
            let raw = format!("{}0{}", "[".repeat(depth), "]".repeat(depth));
            let t = json::with_raw(doc, &at, &raw);
            let what = format!("depth {depth}");
            Case::text(label("deep nesting", &what), t, Expect::invalid(&["line"]))
        }
        3 => truncated(c, text.as_bytes(), origin),
        4 => not_utf8(c, text.as_bytes(), origin),
        5 => duplicate_key(c, doc, origin).unwrap_or_else(|| truncated(c, text.as_bytes(), origin)),
        6 => flipped(c, text.as_bytes(), origin),
        7 => {
            let mut v = doc.clone();
            json::remove(&mut v, &at);
            Case::text(label("removed member", ""), json::text(&v), Expect::Unknown)
        }
        8 => {
            let mut v = doc.clone();
            json::set(&mut v, &at, Value::Null);
            Case::text(label("null", ""), json::text(&v), Expect::Unknown)
        }
        _ => {
            let numbers: Vec<Path> = all
                .iter()
                .filter(|p| json::get(doc, p).is_some_and(Value::is_number))
                .cloned()
                .collect();
            let Some(at) = numbers.get(c.below(numbers.len())) else {
                return flipped(c, text.as_bytes(), origin);
            };
            let x = *c.pick(&EXTREMES);
            let mut v = doc.clone();
            json::set(&mut v, at, serde_json::json!(x));
            let what = format!("{x:e} at {at}");
            Case::text(
                format!("{origin} extreme number: {what}"),
                json::text(&v),
                Expect::Unknown,
            )
        }
    }
}

/// The text cut at a random byte: a strict prefix of a JSON object is never JSON.
pub fn truncated(c: &mut Choices, bytes: &[u8], origin: &str) -> Case {
    let at = c.below(bytes.len());
    Case {
        label: format!("{origin} truncated: at byte {at}"),
        bytes: json::truncate(bytes, at),
        expect: Expect::invalid(&[]),
    }
}

/// A byte sequence that is not UTF-8, inserted at a random byte.
pub fn not_utf8(c: &mut Choices, bytes: &[u8], origin: &str) -> Case {
    let at = c.below(bytes.len() + 1);
    let bad = *c.pick(&json::NOT_UTF8);
    Case {
        label: format!("{origin} not UTF-8: {} at byte {at}", bad.escape_ascii()),
        bytes: json::insert(bytes, at, bad),
        expect: Expect::invalid(&[]),
    }
}

/// One to eight random byte flips: validity unknown.
pub fn flipped(c: &mut Choices, bytes: &[u8], origin: &str) -> Case {
    let flips: Vec<(usize, u8)> = (0..c.range(1, 8))
        .map(|_| (c.below(bytes.len().max(1)), c.range(1, 255) as u8))
        .collect();
    Case {
        label: format!("{origin} byte flips: {flips:?}"),
        bytes: json::flip(bytes, &flips),
        expect: Expect::Unknown,
    }
}

/// An object of `doc` given its first key a second time (same value): refused once issue 12
/// lands.
pub fn duplicate_key(c: &mut Choices, doc: &Value, origin: &str) -> Option<Case> {
    let objects: Vec<Path> = json::paths(doc)
        .into_iter()
        .filter(|p| matches!(json::get(doc, p), Some(Value::Object(m)) if !m.is_empty()))
        .collect();
    let at = objects.get(c.below(objects.len()))?;
    let Some(Value::Object(m)) = json::get(doc, at) else {
        return None;
    };
    let (key, value) = m.iter().next()?;
    let text = json::with_duplicate_key(doc, at, value)?;
    Some(Case::text(
        format!("{origin} duplicate key: `{key}` at {at}"),
        text,
        Expect::gated(Gate::DuplicateKey, &[key]),
    ))
}

/// The mutations of one schema, by name, over its generated inputs `G`.
pub type Mutations<G> = [(&'static str, fn(&mut Choices, &G) -> Option<Case>)];

/// One of `mutations` applied to `g` (whose document is `doc`), labelled with `origin` and the
/// mutation's name; a truncation where the drawn one does not apply to `g`.
pub fn known<G>(
    c: &mut Choices,
    g: &G,
    doc: &Value,
    origin: &str,
    mutations: &Mutations<G>,
) -> Case {
    let (name, mutation) = mutations[c.below(mutations.len())];
    match mutation(c, g) {
        Some(mut case) => {
            case.label = format!("{origin} {name}: {}", case.label);
            case
        }
        None => truncated(c, json::text(doc).as_bytes(), origin),
    }
}

/// `doc` with `edit` applied, as a case.
pub fn edited(doc: &Value, label: String, expect: Expect, edit: impl FnOnce(&mut Value)) -> Case {
    let mut doc = doc.clone();
    edit(&mut doc);
    Case::text(label, json::text(&doc), expect)
}

/// The text of the entry at `at`, numbers as the readers print them ("0" where there is none).
pub fn source(doc: &Value, at: &Path) -> String {
    match json::get(doc, at) {
        Some(Value::String(s)) => s.clone(),
        Some(other) => other.to_string(),
        None => "0".to_string(),
    }
}

/// One of `targets` (JSON paths in `doc`) emptied to `[]`: invalid, at that path.
pub fn emptied(c: &mut Choices, doc: &Value, targets: &[Path]) -> Option<Case> {
    let at = targets.get(c.below(targets.len()))?.clone();
    let path = at.to_string();
    Some(edited(doc, path.clone(), Expect::invalid(&[&path]), |d| {
        json::set(d, &at, Value::Array(Vec::new()))
    }))
}

/// `doc` without one of its `required` members: a missing field, named at its parent.
pub fn missing_field(c: &mut Choices, doc: &Value, required: &[Path]) -> Option<Case> {
    let at = required.get(c.below(required.len()))?.clone();
    let Some(json::Key::Field(key)) = at.last().cloned() else {
        return None;
    };
    let marks = [format!("missing field `{key}`"), at.parent().to_string()];
    let marks: Vec<&str> = marks.iter().map(String::as_str).collect();
    Some(edited(doc, at.to_string(), Expect::invalid(&marks), |d| {
        json::remove(d, &at);
    }))
}

/// One of the `objects` of `doc` (records of the schema, which deny unknown fields) with a
/// member the schema does not have.
pub fn unknown_field(c: &mut Choices, doc: &Value, objects: &[Path]) -> Option<Case> {
    let at = objects.get(c.below(objects.len()))?.clone();
    let path = at.to_string();
    let marks = ["unknown field `zz_extra`", path.as_str()];
    Some(edited(doc, path.clone(), Expect::invalid(&marks), |d| {
        if let Some(Value::Object(m)) = json::get_mut(d, &at) {
            m.insert("zz_extra".into(), serde_json::json!(1));
        }
    }))
}
