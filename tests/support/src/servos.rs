//! Servos side by side: the servo model (`models/servo.json`) copied once per joint into one
//! block-diagonal model, for the decomposition test (`lda-synth/tests/it/synth/decompose.rs`) and the
//! scale benchmark (`benches/scale.rs`), both.
//!
//! Joint j (0-based) gets the servo's states, outputs, named expressions (`q2`, `H`, `h`,
//! `M_E`) and faults with the suffix `_j`, and one input `u_j`; every name of a state or a
//! named expression inside an expression is renamed the same way, token by token (a whole
//! identifier, so `a_g` inside `a_g_dot` is left alone). Parameters and signals stay shared:
//! they are constants and known time functions, which couple no states. F, G and B are block
//! diagonal, so the joints are independent parts of the model.

use serde_json::{Map, Value};
use std::collections::HashSet;

/// The model of `joints` copies of the servo whose file text is `servo`, side by side.
///
/// # Panics
/// Where `servo` is not a servo-like model file (a test helper: the file is the workspace's).
pub fn side_by_side(servo: &str, joints: usize) -> String {
    let m: Value = serde_json::from_str(servo).unwrap_or_else(|e| panic!("servo file: {e}"));
    let n = m["states"].as_array().map_or(0, Vec::len);
    let mut renamed: HashSet<String> = names(&m["states"]).into_iter().collect();
    renamed.extend(
        m["expressions"]
            .as_object()
            .into_iter()
            .flatten()
            .map(|(k, _)| k.clone()),
    );
    let ren = |v: &Value, j: usize| rename_value(v, &renamed, j);
    let mut out = Map::new();
    out.insert("name".into(), Value::from(format!("servo{joints}")));
    out.insert(
        "description".into(),
        Value::from(format!("{joints} servos side by side")),
    );
    for key in ["parameters", "signals"] {
        out.insert(key.into(), m[key].clone());
    }
    let (mut states, mut inputs, mut outputs, mut faults) = (vec![], vec![], vec![], vec![]);
    let mut expressions = Map::new();
    let mut f = vec![vec![Value::from(0); n * joints]; n * joints];
    let mut g = vec![vec![Value::from(0); joints]; n * joints];
    let mut b = vec![Value::from(0); n * joints];
    for j in 0..joints {
        for s in m["states"].as_array().into_iter().flatten() {
            states.push(suffixed(s, &["name"], j));
        }
        inputs.push(serde_json::json!({ "name": format!("u_{j}"), "unit": "V" }));
        outputs.extend(
            names_of(&m["outputs"])
                .iter()
                .map(|o| Value::from(format!("{o}_{j}"))),
        );
        for (k, e) in m["expressions"].as_object().into_iter().flatten() {
            let mut e = e.clone();
            e["expr"] = ren(&e["expr"], j);
            expressions.insert(format!("{k}_{j}"), e);
        }
        for a in 0..n {
            for c in 0..n {
                f[n * j + a][n * j + c] = ren(&m["F"][a][c], j);
            }
            g[n * j + a][j] = ren(&m["G"][a][0], j);
            b[n * j + a] = ren(&m["B"][a], j);
        }
        for fault in m["faults"].as_array().into_iter().flatten() {
            let mut fault = suffixed(fault, &["name", "enters", "sensor", "size"], j);
            for key in ["regressor", "excitation"] {
                if let Some(v) = fault.get(key).cloned() {
                    fault[key] = ren(&v, j);
                }
            }
            faults.push(fault);
        }
    }
    out.insert("states".into(), Value::from(states));
    out.insert("inputs".into(), Value::from(inputs));
    out.insert("outputs".into(), Value::from(outputs));
    out.insert("expressions".into(), Value::Object(expressions));
    out.insert("F".into(), Value::from(f));
    out.insert("G".into(), Value::from(g));
    out.insert("B".into(), Value::from(b));
    out.insert("faults".into(), Value::from(faults));
    Value::Object(out).to_string()
}

/// The `name` fields of an array of objects.
fn names(v: &Value) -> Vec<String> {
    v.as_array()
        .into_iter()
        .flatten()
        .filter_map(|x| x["name"].as_str().map(str::to_string))
        .collect()
}

/// The strings of an array.
fn names_of(v: &Value) -> Vec<String> {
    v.as_array()
        .into_iter()
        .flatten()
        .filter_map(|x| x.as_str().map(str::to_string))
        .collect()
}

/// `v` (an object) with the string fields `keys` suffixed `_j`.
fn suffixed(v: &Value, keys: &[&str], j: usize) -> Value {
    let mut v = v.clone();
    for key in keys {
        if let Some(s) = v[*key].as_str() {
            v[*key] = Value::from(format!("{s}_{j}"));
        }
    }
    v
}

/// An entry (a number stays as it is) with every identifier in `names` suffixed `_j`.
fn rename_value(v: &Value, names: &HashSet<String>, j: usize) -> Value {
    match v.as_str() {
        Some(s) => Value::from(rename(s, names, j)),
        None => v.clone(),
    }
}

/// `expr` with every whole identifier in `names` suffixed `_j`. A token that starts with a
/// digit is a number (its exponent `e` included) and is copied as it is.
pub fn rename(expr: &str, names: &HashSet<String>, j: usize) -> String {
    let chars: Vec<char> = expr.chars().collect();
    let word = |c: char| c.is_ascii_alphanumeric() || c == '_';
    let mut out = String::with_capacity(expr.len() + 8);
    let mut i = 0;
    while i < chars.len() {
        if !word(chars[i]) {
            out.push(chars[i]);
            i += 1;
            continue;
        }
        let start = i;
        let number = chars[start].is_ascii_digit();
        while i < chars.len() && (word(chars[i]) || (number && chars[i] == '.')) {
            i += 1;
        }
        let token: String = chars[start..i].iter().collect();
        out.push_str(&token);
        if !number && names.contains(&token) {
            out.push_str(&format!("_{j}"));
        }
    }
    out
}
