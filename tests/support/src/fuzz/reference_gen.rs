//! Reference files (`lda check`, `models/README.md`) for the servo model: valid ones with
//! random aliases, trajectories, observers of every order and errata that point at entries,
//! and mutations that break one rule in a known place.

use crate::fuzz::case::{Case, Expect};
use crate::fuzz::grammar::{expression, prose, Choices, Vocab};
use crate::fuzz::json::{self, Path};
use crate::fuzz::mutate::edited;
use lda_synth::Model;
use serde_json::{json, Map, Value};

/// The matrices of a reference observer with their sizes for order `k`: (name, rows, columns).
fn shapes(model: &Model, k: usize) -> [(&'static str, usize, usize); 6] {
    let (n, p, m) = (model.n(), model.p(), model.inputs.len());
    [
        ("N", 1, p),
        ("Phi", k, n),
        ("Fstar", k, k),
        ("Mstar", k, p),
        ("Gstar", k, m),
        ("Bstar", k, 1),
    ]
}

/// The JSON path of entry (i, j) of `matrix` of observer `o` (N and Bstar are flat lists).
fn entry_path(o: usize, matrix: &str, i: usize, j: usize) -> Path {
    let at = Path::root().field("observers").index(o).field(matrix);
    match matrix {
        "N" => at.index(j),
        "Bstar" => at.index(i),
        _ => at.index(i).index(j),
    }
}

/// A generated reference and its expression entries.
pub struct Generated {
    /// The reference file as JSON.
    pub doc: Value,
    /// Paths of every expression entry that may name model symbols and aliases (not `t`).
    pub slots: Vec<Path>,
    /// Paths of the trajectory's expressions (which may name `t`).
    pub trajectory: Vec<Path>,
}

/// The names a reference entry may use: the model's symbols and the aliases so far.
fn vocabulary(model: &Model, aliases: &[String]) -> Vec<String> {
    let mut names: Vec<String> = model.symbol_names().map(str::to_string).collect();
    names.sort();
    names.extend(aliases.iter().cloned());
    names
}

/// An entry: a JSON number or an expression over `names`.
fn entry(c: &mut Choices, names: &[String]) -> Value {
    if c.chance(40) {
        return json!(c.range(0, 3) as f64 - 1.0);
    }
    let vocab = Vocab {
        names,
        positive: &[],
        full: false,
    };
    Value::String(expression(c, &vocab, 2).render(c))
}

/// A valid reference file for `model` drawn from `c`.
pub fn reference(c: &mut Choices, model: &Model) -> Generated {
    let mut g = Generated {
        doc: json!({}),
        slots: Vec::new(),
        trajectory: Vec::new(),
    };
    let root = Path::root();
    if c.chance(50) {
        g.doc["source"] = prose(c).into();
    }
    if c.chance(50) {
        g.doc["model"] = json!(model.name);
    }
    if c.chance(30) {
        g.doc["notes"] = json!([prose(c)]);
    }
    let mut aliases = Vec::new();
    let mut symbols = Map::new();
    for i in 0..c.range(0, 3) {
        let name = format!("al{i}");
        symbols.insert(name.clone(), entry(c, &vocabulary(model, &aliases)));
        g.slots.push(root.field("symbols").field(&name));
        aliases.push(name);
    }
    if !symbols.is_empty() || c.chance(20) {
        g.doc["symbols"] = Value::Object(symbols);
    }
    let names = vocabulary(model, &aliases);
    g.doc["trajectory"] = trajectory(c, model, &names, &mut g.trajectory);
    let count = c.range(1, 3);
    let observers: Vec<(Value, usize)> = (0..count)
        .map(|o| observer(c, model, &names, o, &mut g.slots))
        .collect();
    let errata: Vec<Value> = (0..c.range(0, 2))
        .map(|e| erratum(c, model, &names, &observers, e, &mut g.slots))
        .collect();
    g.doc["observers"] = Value::Array(observers.into_iter().map(|(v, _)| v).collect());
    if !errata.is_empty() || c.chance(20) {
        g.doc["errata"] = Value::Array(errata);
    }
    g
}

/// Times and values: some parameters, signals and states as expressions of `t`.
fn trajectory(c: &mut Choices, model: &Model, names: &[String], slots: &mut Vec<Path>) -> Value {
    let times: Vec<f64> = (0..c.range(1, 4)).map(|_| c.float(0.0, 20.0)).collect();
    let settable: Vec<String> = model
        .default_point()
        .iter()
        .map(|(k, _)| k.to_string())
        .collect();
    let mut with_t = names.to_vec();
    with_t.push("t".to_string());
    let mut values = Map::new();
    for _ in 0..c.range(0, 4) {
        let name = c.pick(&settable).clone();
        slots.push(
            Path::root()
                .field("trajectory")
                .field("values")
                .field(&name),
        );
        values.insert(name, entry(c, &with_t));
    }
    let mut t = json!({ "times": times, "values": values });
    if c.chance(30) {
        t["description"] = prose(c).into();
    }
    t
}

/// Observer `o` of a random fault and order, with entries over `names`; also its order.
fn observer(
    c: &mut Choices,
    model: &Model,
    names: &[String],
    o: usize,
    slots: &mut Vec<Path>,
) -> (Value, usize) {
    let fault = c.pick(&model.faults).name.clone();
    let k = c.range(1, 3);
    let mut v = json!({ "name": format!("O{o}"), "fault": fault });
    if c.chance(40) {
        v["equation"] = json!(format!("{}", c.range(1, 30)));
    }
    for (name, rows, cols) in shapes(model, k) {
        let mut grid = Vec::new();
        for i in 0..rows {
            let row: Vec<Value> = (0..cols)
                .map(|j| {
                    slots.push(entry_path(o, name, i, j));
                    entry(c, names)
                })
                .collect();
            grid.push(Value::Array(row));
        }
        v[name] = match name {
            "N" => grid.swap_remove(0),
            "Bstar" => Value::Array(grid.into_iter().map(|mut r| r[0].take()).collect()),
            _ => Value::Array(grid),
        };
    }
    (v, k)
}

/// An erratum of a random entry of a random observer.
fn erratum(
    c: &mut Choices,
    model: &Model,
    names: &[String],
    observers: &[(Value, usize)],
    e: usize,
    slots: &mut Vec<Path>,
) -> Value {
    let o = c.below(observers.len());
    let shapes: Vec<_> = shapes(model, observers[o].1)
        .into_iter()
        .filter(|s| s.1 * s.2 > 0)
        .collect();
    let (matrix, rows, cols) = *c.pick(&shapes);
    let at = Path::root().field("errata").index(e);
    slots.push(at.field("printed"));
    slots.push(at.field("corrected"));
    let text = |c: &mut Choices| match entry(c, names) {
        Value::String(s) => s,
        other => other.to_string(),
    };
    json!({
        "observer": observers[o].0["name"],
        "matrix": matrix,
        "row": c.range(1, rows),
        "col": c.range(1, cols),
        "printed": text(c),
        "corrected": text(c),
        "reason": prose(c),
    })
}

/// Where a mutation applies and what it puts there.
type Mutation = fn(&mut Choices, &Generated) -> Option<Case>;

/// The reference mutations with known validity, by name.
const MUTATIONS: [(&str, Mutation); 10] = [
    ("alias-chain", alias_chain),
    ("missing-field", missing_field),
    ("unknown-field", unknown_field),
    ("bad-entry", bad_entry),
    ("t-outside-trajectory", t_outside_trajectory),
    ("empty", empty),
    ("dimension", dimension),
    ("names", names),
    ("erratum-nowhere", erratum_nowhere),
    ("trajectory-name", trajectory_name),
];

/// One known-validity mutation of `g`.
pub fn known(c: &mut Choices, g: &Generated) -> Case {
    crate::fuzz::mutate::known(c, g, &g.doc, "reference", &MUTATIONS)
}

fn missing_field(c: &mut Choices, g: &Generated) -> Option<Case> {
    let root = Path::root();
    let mut required = vec![root.field("trajectory"), root.field("observers")];
    required.push(root.field("trajectory").field("times"));
    required.push(root.field("trajectory").field("values"));
    let o = root.field("observers").index(0);
    for key in [
        "name", "fault", "N", "Phi", "Fstar", "Mstar", "Gstar", "Bstar",
    ] {
        required.push(o.field(key));
    }
    if json::get(&g.doc, &root.field("errata").index(0)).is_some() {
        let e = root.field("errata").index(0);
        for key in [
            "observer",
            "matrix",
            "row",
            "col",
            "printed",
            "corrected",
            "reason",
        ] {
            required.push(e.field(key));
        }
    }
    crate::fuzz::mutate::missing_field(c, &g.doc, &required)
}

fn unknown_field(c: &mut Choices, g: &Generated) -> Option<Case> {
    let root = Path::root();
    let objects = [
        root.clone(),
        root.field("trajectory"),
        root.field("observers").index(0),
    ];
    crate::fuzz::mutate::unknown_field(c, &g.doc, &objects)
}

/// An entry with an unknown name, an unbalanced parenthesis or a number out of range.
fn bad_entry(c: &mut Choices, g: &Generated) -> Option<Case> {
    let all: Vec<&Path> = g.slots.iter().chain(&g.trajectory).collect();
    let at = (*all.get(c.below(all.len()))?).clone();
    let src = crate::fuzz::mutate::source(&g.doc, &at);
    let head = format!("({src}) + ");
    let (tail, mark) = *c.pick(&[
        ("zz_nope", "unknown name `zz_nope`"),
        ("1e999", "out of range"),
        ("(1", "unclosed `(`"),
        ("1)", "unexpected `)`"),
        ("zz_fn(1)", "unknown function"),
    ]);
    let text = format!("{head}{tail}");
    let column = match tail {
        "(1" => text.chars().count() + 1,
        "1)" => text.chars().count(),
        _ => head.chars().count() + 1,
    };
    let path = at.to_string();
    let col = format!("column {column}");
    let marks = [path.as_str(), col.as_str(), mark];
    Some(edited(
        &g.doc,
        format!("{text:?} at {path}"),
        Expect::invalid(&marks),
        |d| json::set(d, &at, json!(text)),
    ))
}

/// `t` in an entry outside the trajectory.
fn t_outside_trajectory(c: &mut Choices, g: &Generated) -> Option<Case> {
    let at = g.slots.get(c.below(g.slots.len()))?.clone();
    let head = format!("({}) * ", crate::fuzz::mutate::source(&g.doc, &at));
    let col = format!("column {}", head.chars().count() + 1);
    let path = at.to_string();
    let marks = [path.as_str(), col.as_str(), "unknown name `t`"];
    Some(edited(&g.doc, path.clone(), Expect::invalid(&marks), |d| {
        json::set(d, &at, json!(format!("{head}t")))
    }))
}

/// No observers, no times, or an observer without rows.
fn empty(c: &mut Choices, g: &Generated) -> Option<Case> {
    let root = Path::root();
    let targets = [
        root.field("observers"),
        root.field("trajectory").field("times"),
        root.field("observers").index(0).field("Phi"),
    ];
    crate::fuzz::mutate::emptied(c, &g.doc, &targets)
}

/// A matrix of observer 0 with a row or an entry more or less than its order requires.
fn dimension(c: &mut Choices, g: &Generated) -> Option<Case> {
    let name = *c.pick(&["N", "Phi", "Fstar", "Mstar", "Gstar", "Bstar"]);
    let matrix = Path::root().field("observers").index(0).field(name);
    // Phi's rows are the order: one more or less would make the next matrix the wrong one.
    let row_level = matches!(name, "N" | "Bstar") || (name != "Phi" && c.chance(50));
    let at = if row_level {
        matrix.clone()
    } else {
        matrix.index(0)
    };
    let grow = c.chance(50);
    let path = matrix.to_string();
    Some(edited(
        &g.doc,
        format!("{at} {}", if grow { "+1" } else { "-1" }),
        Expect::invalid(&[&path, "wrong dimensions"]),
        |d| {
            if let Some(Value::Array(a)) = json::get_mut(d, &at) {
                match (grow, a.first().cloned()) {
                    (true, Some(first)) => a.push(first),
                    (true, None) => a.push(json!(0)),
                    _ => drop(a.pop()),
                }
            }
        },
    ))
}

/// A model name, fault or observer name that does not fit.
fn names(c: &mut Choices, g: &Generated) -> Option<Case> {
    let count = g.doc["observers"].as_array()?.len();
    let (at, value, mark) = match c.below(3) {
        0 => (Path::root().field("model"), json!("zz_model"), "zz_model"),
        1 => {
            let o = Path::root().field("observers").index(c.below(count));
            (
                o.field("fault"),
                json!("zz_fault"),
                "unknown name `zz_fault`",
            )
        }
        _ if count > 1 => {
            let o = Path::root().field("observers").index(count - 1);
            (o.field("name"), json!("O0"), "defined more than once")
        }
        _ => (Path::root().field("model"), json!(""), "not `"),
    };
    let path = at.to_string();
    let marks = [path.as_str(), mark];
    Some(edited(&g.doc, path.clone(), Expect::invalid(&marks), |d| {
        json::set(d, &at, value)
    }))
}

/// An erratum for an entry that does not exist or an observer that does not exist.
fn erratum_nowhere(c: &mut Choices, g: &Generated) -> Option<Case> {
    json::get(&g.doc, &Path::root().field("errata").index(0))?;
    let e = Path::root().field("errata").index(0);
    let (field, value, at) = match c.below(4) {
        0 => ("row", json!(0), e.clone()),
        1 => ("col", json!(c.range(6, 99)), e.clone()),
        2 => ("matrix", json!("Q"), e.clone()),
        _ => ("observer", json!("zz_obs"), e.field("observer")),
    };
    let path = at.to_string();
    Some(edited(
        &g.doc,
        format!("{e}.{field}"),
        Expect::invalid(&[&path]),
        |d| d["errata"][0][field] = value,
    ))
}

/// The longest alias chain the CI slice makes: each alias is stored with the ones it uses
/// substituted, so a chain that uses its predecessor twice doubles at every link.
pub const ALIAS_CHAIN: usize = 12;

/// Aliases that each use the one before twice (`al_k = al_{k-1}*al_{k-1}`): valid. Up to
/// `LDA_FUZZ_MAX_ALIASES` links (default [`ALIAS_CHAIN`]); longer chains than that default are
/// of unknown validity (a size limit may refuse them), but must not hang.
fn alias_chain(c: &mut Choices, g: &Generated) -> Option<Case> {
    let cap = match std::env::var("LDA_FUZZ_MAX_ALIASES") {
        Ok(v) => v.parse().unwrap_or(ALIAS_CHAIN),
        Err(_) => ALIAS_CHAIN,
    };
    let len = c.range(2, cap.max(2));
    let mut doc = g.doc.clone();
    // Added to the generated aliases, which the entries use.
    let mut symbols = match doc.get("symbols") {
        Some(Value::Object(m)) => m.clone(),
        _ => Map::new(),
    };
    symbols.insert("zz_a0".into(), json!("a_g"));
    for k in 1..len {
        symbols.insert(
            format!("zz_a{k}"),
            json!(format!("zz_a{p}*zz_a{p}", p = k - 1)),
        );
    }
    doc["symbols"] = Value::Object(symbols);
    let expect = if len <= ALIAS_CHAIN {
        Expect::Valid
    } else {
        Expect::Unknown
    };
    Some(Case::text(format!("{len} links"), json::text(&doc), expect))
}

/// A trajectory value for a name that is not a parameter, signal or state.
fn trajectory_name(c: &mut Choices, g: &Generated) -> Option<Case> {
    let name = *c.pick(&["zz_state", "H", "u", "t"]);
    let path = format!("$.trajectory.values.{name}");
    let marks = [path.as_str(), "unknown name"];
    Some(edited(&g.doc, path.clone(), Expect::invalid(&marks), |d| {
        d["trajectory"]["values"][name] = json!("1")
    }))
}
