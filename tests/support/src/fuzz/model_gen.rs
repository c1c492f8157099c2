//! Valid model files from the schema of `models/README.md`: random states, inputs, outputs (as
//! measured states or through C), parameters, signals with derivative chains, named
//! expressions that refer to each other (written in shuffled order), F, G, B, faults and
//! unknown inputs, with well-formed expressions over the names each place may use.

use crate::fuzz::grammar::{expression, identifier, number, prose, Choices, Vocab};
use crate::fuzz::json::Path;
use serde_json::{json, Map, Value};

/// Size caps of generated models (the synthesis and the symbolic work grow fast with them).
#[derive(Debug, Clone, Copy)]
pub struct Limits {
    /// At most this many states (at least 1).
    pub states: usize,
    /// Expression depth.
    pub depth: usize,
    /// Longest chain of named expressions a mutation adds.
    pub chain: usize,
}

/// Where an expression entry is and what it may name.
#[derive(Debug, Clone)]
pub struct Slot {
    /// Its JSON path.
    pub path: Path,
    /// F, G, fault and unknown-input columns: no states (not even through named expressions).
    pub linear: bool,
}

/// The names of a generated model, for mutations that need them.
#[derive(Debug, Clone, Default)]
pub struct Names {
    /// States, in order.
    pub states: Vec<String>,
    /// Inputs, in order.
    pub inputs: Vec<String>,
    /// Parameters (all > 0).
    pub parameters: Vec<String>,
    /// Signals, in order (signal i may name i + 1 as its derivative).
    pub signals: Vec<String>,
    /// Named expressions free of states.
    pub free_exprs: Vec<String>,
    /// Named expressions that depend on a state.
    pub state_exprs: Vec<String>,
}

/// A generated valid model: the document and what mutations need to know of it.
#[derive(Debug, Clone)]
pub struct Generated {
    /// The model file as JSON.
    pub doc: Value,
    /// Its names.
    pub names: Names,
    /// Every expression entry.
    pub slots: Vec<Slot>,
    /// `outputs` name states (no C matrix).
    pub outputs_are_states: bool,
    /// The caps it was generated under.
    pub limits: Limits,
}

/// A valid model drawn from `c`.
pub fn model(c: &mut Choices, lim: Limits) -> Generated {
    let mut g = Generated {
        doc: json!({ "name": format!("fuzz{}", c.below(1000)) }),
        names: Names::default(),
        slots: Vec::new(),
        outputs_are_states: true,
        limits: lim,
    };
    let n = c.range(1, lim.states.max(1));
    let m = c.range(0, 2);
    header(c, &mut g);
    variables(c, &mut g, n, m);
    parameters(c, &mut g);
    signals(c, &mut g);
    named_expressions(c, &mut g, lim.depth);
    outputs(c, &mut g, n);
    matrices(c, &mut g, n, m, lim.depth);
    faults(c, &mut g, n, lim.depth);
    if c.chance(30) {
        let notes: Vec<Value> = (0..c.range(0, 2)).map(|_| prose(c).into()).collect();
        put(&mut g.doc, "notes", Value::Array(notes));
    }
    g
}

fn put(doc: &mut Value, key: &str, v: Value) {
    if let Value::Object(m) = doc {
        m.insert(key.to_string(), v);
    }
}

fn header(c: &mut Choices, g: &mut Generated) {
    for key in ["description", "source"] {
        if c.chance(30) {
            put(&mut g.doc, key, prose(c).into());
        }
    }
}

/// States (with optional unit, description, value) and inputs.
fn variables(c: &mut Choices, g: &mut Generated, n: usize, m: usize) {
    g.names.states = (0..n).map(|i| identifier(c, "x", i)).collect();
    g.names.inputs = (0..m).map(|i| identifier(c, "u", i)).collect();
    let states = g.names.states.clone();
    let var = |c: &mut Choices, name: &str| {
        let mut v = json!({ "name": name });
        if c.chance(50) {
            put(&mut v, "unit", json!("rad/s"));
        }
        if c.chance(30) {
            put(&mut v, "description", prose(c).into());
        }
        if c.chance(60) {
            put(&mut v, "value", json!(c.float(-3.0, 3.0)));
        }
        v
    };
    let s: Vec<Value> = states.iter().map(|x| var(c, x)).collect();
    put(&mut g.doc, "states", Value::Array(s));
    if m > 0 || c.chance(20) {
        let u: Vec<Value> = g.names.inputs.clone().iter().map(|x| var(c, x)).collect();
        put(&mut g.doc, "inputs", Value::Array(u));
    }
}

/// A quantity object; `value` > 0 so that parameters can divide.
fn quantity(c: &mut Choices) -> Value {
    let mut q = json!({ "value": c.float(0.1, 10.0) });
    for key in ["unit", "description", "note"] {
        if c.chance(25) {
            put(&mut q, key, prose(c).into());
        }
    }
    q
}

fn parameters(c: &mut Choices, g: &mut Generated) {
    let count = c.range(0, 4);
    // One parameter may be called like a function or like `e`: names and calls are told
    // apart by the `(` after them.
    let odd = c.chance(20);
    g.names.parameters = (0..count)
        .map(|i| match (odd && i == 0, c.below(3)) {
            (true, 0) => "sin".to_string(),
            (true, 1) => "e".to_string(),
            (true, _) => "max".to_string(),
            _ => identifier(c, "p", i),
        })
        .collect();
    if count > 0 || c.chance(20) {
        let mut map = Map::new();
        for name in g.names.parameters.clone() {
            map.insert(name, quantity(c));
        }
        put(&mut g.doc, "parameters", Value::Object(map));
    }
}

/// Signals; signal i may declare signal i + 1 as its derivative (a chain, never a cycle).
fn signals(c: &mut Choices, g: &mut Generated) {
    let count = c.range(0, 3);
    g.names.signals = (0..count).map(|i| identifier(c, "s", i)).collect();
    if count == 0 && !c.chance(20) {
        return;
    }
    let mut map = Map::new();
    for (i, name) in g.names.signals.iter().enumerate() {
        let mut q = quantity(c);
        if i + 1 < count && c.chance(50) {
            put(&mut q, "derivative", json!(g.names.signals[i + 1]));
        }
        map.insert(name.clone(), q);
    }
    put(&mut g.doc, "signals", Value::Object(map));
}

/// Named expressions: expression j may use states, parameters, signals and expressions
/// before it; the file lists them rotated, so that the reader has to order them.
fn named_expressions(c: &mut Choices, g: &mut Generated, depth: usize) {
    let count = c.range(0, 3);
    let mut defined: Vec<(String, Value, bool)> = Vec::new();
    for j in 0..count {
        let name = identifier(c, "e", j);
        let with_states = c.chance(40);
        let mut names = base_names(&g.names, with_states);
        names.extend(
            defined
                .iter()
                .filter(|d| with_states || !d.2)
                .map(|d| d.0.clone()),
        );
        let vocab = Vocab {
            names: &names,
            positive: &g.names.parameters,
            full: false,
        };
        let tokens = expression(c, &vocab, depth);
        let uses_states = tokens
            .names
            .iter()
            .any(|n| g.names.states.contains(n) || defined.iter().any(|d| d.0 == *n && d.2));
        let mut e = json!({ "expr": tokens.render(c) });
        if c.chance(30) {
            put(&mut e, "unit", prose(c).into());
        }
        defined.push((name, e, uses_states));
    }
    let shift = c.below(count.max(1));
    defined.rotate_left(shift);
    let mut map = Map::new();
    for (name, e, uses_states) in defined {
        let list = if uses_states {
            &mut g.names.state_exprs
        } else {
            &mut g.names.free_exprs
        };
        list.push(name.clone());
        g.slots.push(Slot {
            path: Path::root().field("expressions").field(&name).field("expr"),
            linear: false,
        });
        map.insert(name, e);
    }
    if !map.is_empty() || c.chance(20) {
        put(&mut g.doc, "expressions", Value::Object(map));
    }
}

/// Parameters, signals and (when allowed) states.
fn base_names(names: &Names, with_states: bool) -> Vec<String> {
    let mut out: Vec<String> = names
        .parameters
        .iter()
        .chain(&names.signals)
        .cloned()
        .collect();
    if with_states {
        out.extend(names.states.iter().cloned());
    }
    out
}

/// Outputs: distinct measured states, or free names with a C matrix of nonzero rows.
fn outputs(c: &mut Choices, g: &mut Generated, n: usize) {
    let p = c.range(1, n);
    if c.chance(70) {
        let mut picks: Vec<String> = g.names.states.clone();
        picks.rotate_left(c.below(n));
        picks.truncate(p);
        put(&mut g.doc, "outputs", json!(picks));
        return;
    }
    g.outputs_are_states = false;
    let names: Vec<String> = (0..p).map(|i| format!("y{i}")).collect();
    let rows: Vec<Vec<f64>> = (0..p)
        .map(|_| {
            let mut row: Vec<f64> = (0..n).map(|_| c.float(-2.0, 2.0)).collect();
            let k = c.below(n);
            row[k] = 1.0 + c.float(0.0, 1.0);
            row
        })
        .collect();
    put(&mut g.doc, "outputs", json!(names));
    put(&mut g.doc, "C", json!(rows));
}

/// An entry at `path`: a JSON number, or an expression over the names the place allows.
fn entry(c: &mut Choices, g: &mut Generated, path: Path, linear: bool, depth: usize) -> Value {
    if c.chance(40) {
        return if c.chance(50) {
            json!(0)
        } else {
            json!(c.float(-5.0, 5.0))
        };
    }
    let mut names = base_names(&g.names, !linear);
    names.extend(g.names.free_exprs.iter().cloned());
    if !linear {
        names.extend(g.names.state_exprs.iter().cloned());
    }
    let vocab = Vocab {
        names: &names,
        positive: &g.names.parameters,
        full: false,
    };
    let text = expression(c, &vocab, depth).render(c);
    g.slots.push(Slot { path, linear });
    Value::String(text)
}

/// F (n × n), G (n × m, left out when m = 0) and B (optional, n entries).
fn matrices(c: &mut Choices, g: &mut Generated, n: usize, m: usize, depth: usize) {
    let root = Path::root();
    let grid = |c: &mut Choices, g: &mut Generated, name: &str, cols: usize| {
        let rows: Vec<Value> = (0..n)
            .map(|i| {
                let row: Vec<Value> = (0..cols)
                    .map(|j| entry(c, g, root.field(name).index(i).index(j), true, depth))
                    .collect();
                Value::Array(row)
            })
            .collect();
        Value::Array(rows)
    };
    let f = grid(c, g, "F", n);
    put(&mut g.doc, "F", f);
    if m > 0 {
        let gm = grid(c, g, "G", m);
        put(&mut g.doc, "G", gm);
    }
    if c.chance(60) {
        let b: Vec<Value> = (0..n)
            .map(|i| entry(c, g, root.field("B").index(i), false, depth))
            .collect();
        put(&mut g.doc, "B", Value::Array(b));
    }
}

/// An E or W column: `enters` a state, or `column` of n linear entries.
fn column(c: &mut Choices, g: &mut Generated, at: &Path, n: usize, depth: usize) -> Value {
    if c.chance(70) {
        let state = c.pick(&g.names.states).clone();
        return json!({ "enters": state });
    }
    let col: Vec<Value> = (0..n)
        .map(|i| entry(c, g, at.field("column").index(i), true, depth))
        .collect();
    json!({ "column": col })
}

/// Faults (at least one) and unknown inputs.
fn faults(c: &mut Choices, g: &mut Generated, n: usize, depth: usize) {
    let count = c.range(1, n.min(3));
    let list: Vec<Value> = (0..count).map(|i| fault(c, g, i, n, depth)).collect();
    put(&mut g.doc, "faults", Value::Array(list));
    if c.chance(20) {
        let at = Path::root().field("unknown_inputs").index(0);
        let mut w = column(c, g, &at, n, depth);
        put(&mut w, "name", json!("w0"));
        put(&mut g.doc, "unknown_inputs", json!([w]));
    }
}

fn fault(c: &mut Choices, g: &mut Generated, i: usize, n: usize, depth: usize) -> Value {
    let at = Path::root().field("faults").index(i);
    let mut f = column(c, g, &at, n, depth);
    put(&mut f, "name", json!(format!("d{i}")));
    put(&mut f, "size", json!(format!("dsize{i}")));
    put(&mut f, "regressor", regressor(c, g).into());
    g.slots.push(Slot {
        path: at.field("regressor"),
        linear: false,
    });
    if c.chance(30) {
        let e = entry(c, g, at.field("excitation"), false, depth);
        put(&mut f, "excitation", e);
    }
    for key in ["min_excitation", "hold_s"] {
        if c.chance(25) {
            put(&mut f, key, json!(c.float(0.0, 1.0)));
        }
    }
    feedback(c, &mut f);
    f
}

/// A regressor that is never 0: a product of positive factors, maybe of a bounded state term.
fn regressor(c: &mut Choices, g: &Generated) -> String {
    let mut factors = vec![match g.names.parameters.is_empty() || c.chance(30) {
        true => number_above_zero(c),
        false => c.pick(&g.names.parameters).clone(),
    }];
    if c.chance(50) {
        factors.push(format!("(2 + sin({}))", c.pick(&g.names.states)));
    }
    let sign = if c.chance(50) { "-" } else { "" };
    format!("{sign}{}", factors.join("*"))
}

/// A number literal that is not 0.
fn number_above_zero(c: &mut Choices) -> String {
    let n = number(c);
    if n.parse::<f64>().is_ok_and(|v| v > 0.0) {
        n
    } else {
        "1".to_string()
    }
}

/// Optional `poles` (real, a conjugate pair, or numbers the design must refuse: 0, positive,
/// at the edges of f64, unpaired complex) or `gains` (some ≤ 0 or huge). The reader parses
/// them only; the design judges them.
fn feedback(c: &mut Choices, f: &mut Value) {
    match c.below(6) {
        1 => {
            let k = c.range(1, 3);
            let poles: Vec<Value> = (0..k).map(|_| json!(-c.float(1.0, 100.0))).collect();
            put(f, "poles", Value::Array(poles));
        }
        2 => put(f, "poles", json!(["-40+30i", "-40-30i", -20.0])),
        3 => {
            let k = c.range(1, 3);
            let gains: Vec<Value> = (0..k).map(|_| json!(c.float(1e-3, 1.0))).collect();
            put(f, "gains", Value::Array(gains));
        }
        4 => {
            let odd = [
                json!(0),
                json!(5),
                json!(-1e300),
                json!(-5e-324),
                json!("-3+1e300i"),
            ];
            let poles: Vec<Value> = (0..c.range(1, 3)).map(|_| c.pick(&odd).clone()).collect();
            put(f, "poles", Value::Array(poles));
        }
        5 => {
            let odd = [0.0, -1.0, 1e300, 5e-324];
            let gains: Vec<Value> = (0..c.range(1, 3)).map(|_| json!(*c.pick(&odd))).collect();
            put(f, "gains", Value::Array(gains));
        }
        _ => {}
    }
}
