//! Random sparse actuator models of any size, for the scale test, the scale benchmark
//! (`benches/scale.rs`) and the CLI timings (the example `sparse_model` writes them to
//! files).
//!
//! A model has states x1 … xn with sparse linear dynamics, as a chain of coupled components
//! with its sensors at the start: every state decays (ẋᵢ = −dᵢ xᵢ + …) and is driven by one
//! to three of the three states before it; the first [`CORE`] states also feel the next one
//! and, one row in three, any other core state, while the states after the core are only
//! driven from behind (one in ten by a random earlier state), never feeding back into it.
//! Two outputs measure x3 and x6, the faults d1, d2 enter x2 and x5, one input drives x1, and
//! three rows carry a non-smooth or nonlinear term: `sign(x3)` (a measured state), `sin(x8)`
//! (an unmeasured core state, to be annihilated or reconstructed) and a `sat` downstream. So
//! the observers (of order 7–8) live on the core whatever n, while every matrix of the
//! synthesis has n columns. Coefficients have two decimals, so that their exact values are
//! small rationals. [`Kind::Symbolic`] puts two parameters and a time-varying signal (with its
//! derivative) into the core rows of F, which makes Φ move along trajectories.
//!
//! The generator is a fixed 64-bit linear congruential sequence: the same (n, seed, kind)
//! gives the same file on every platform.
//!
//! [`Kind::Chain`] adds a long path and a third output, x1 (three faults, so that an observer
//! blind to two of them exists): a third fault d3 enters the far end of a path of L states
//! x11 … x(10+L) that drives, state by state, the measured x6 (each path state also feels the
//! one after it one row in three, and one carries a `sat` of itself), so that the observer of
//! d3 has an order of about L. Its power Krylov equations are too ill-conditioned in floating
//! point for orders beyond ~20 (eq. 8's check then refuses them, order by order): the model
//! that an orthogonal (staircase) basis of the chain, not yet written, has to solve.

use crate::rng::Lcg;
use serde_json::{json, Map, Value};

/// Which symbols the coefficients use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[allow(dead_code)] // Not every includer uses both kinds.
pub enum Kind {
    /// Numbers only.
    Numeric,
    /// Numbers, two parameters `k1`, `k2` and a signal `rho` (derivative `rho_dot`).
    Symbolic,
    /// Numbers only, and a path of this many states from a third fault d3 into x6.
    Chain(usize),
}

impl Kind {
    /// The length of the long path (0 without).
    pub fn chain(self) -> usize {
        match self {
            Kind::Chain(l) => l,
            _ => 0,
        }
    }
}

/// The states of the long path of [`Kind::Chain`] (0-based), from the fault's entry (the far
/// end) to the state that drives x6.
pub fn path(len: usize) -> Vec<usize> {
    (CORE..CORE + len).rev().collect()
}

/// The two measured states (0-based), in the core.
pub fn outputs() -> [usize; 2] {
    [2, 5]
}

/// The JSON text of the sparse model with `n` ≥ 12 states (more than 11 + L for
/// [`Kind::Chain`] of length L).
pub fn sparse_model(n: usize, seed: u64, kind: Kind) -> String {
    let model = sparse_value(n, seed, kind);
    serde_json::to_string_pretty(&model).unwrap_or_else(|e| panic!("{e}"))
}

/// The state (0-based, in the core) of the third output of [`Kind::Chain`].
pub const CHAIN_OUTPUT: usize = 0;

/// Number of states in the measured core.
pub const CORE: usize = 10;

/// F: a core of [`CORE`] states coupled both ways, then a chain driven from behind.
fn dynamics(n: usize, rng: &mut Lcg) -> Vec<Vec<Value>> {
    let mut f = vec![vec![json!(0); n]; n];
    for (i, row) in f.iter_mut().enumerate() {
        row[i] = json!(-rng.coef(0.5, 2.0).abs());
        // One to three drivers among the three states before.
        for _ in 0..(1 + rng.below(3)).min(i) {
            row[i - 1 - rng.below(3.min(i))] = json!(rng.coef(0.2, 1.5));
        }
        if i < CORE {
            // The core feels the next state and, one row in three, any core state.
            if i + 1 < CORE {
                row[i + 1] = json!(rng.coef(0.2, 1.0));
            }
            if rng.below(3) == 0 {
                let j = rng.below(CORE);
                if j != i {
                    row[j] = json!(rng.coef(0.05, 0.5));
                }
            }
        } else if rng.below(10) == 0 {
            // A long path from an earlier state (never back into the core).
            row[rng.below(i)] = json!(rng.coef(0.05, 0.5));
        }
    }
    f
}

/// Replace rows CORE … CORE + len − 1 of F by the path of [`path`]: each state driven by the
/// one before it on the path (the first by nothing but the fault), one in three also by the
/// one after it, the last driving x6; the states beyond keep their drivers from behind.
fn long_path(f: &mut [Vec<Value>], len: usize, rng: &mut Lcg) {
    let n = f.len();
    let states = path(len);
    for (t, &s) in states.iter().enumerate() {
        f[s] = vec![json!(0); n];
        f[s][s] = json!(-rng.coef(0.5, 2.0).abs());
        if t > 0 {
            f[s][states[t - 1]] = json!(rng.coef(0.5, 1.5));
        }
        if t + 1 < len && rng.below(3) == 0 {
            f[s][states[t + 1]] = json!(rng.coef(0.05, 0.3));
        }
    }
    f[5][states[len - 1]] = json!(rng.coef(0.5, 1.5));
}

/// B: a term of a measured state and one of an unmeasured state in the core, one downstream.
fn nonlinear(n: usize, rng: &mut Lcg) -> Vec<Value> {
    let mut b = vec![json!(0); n];
    b[3] = json!(format!("{}*sign(x3)", rng.coef(0.05, 0.3)));
    b[7] = json!(format!("{}*sin(x8)", rng.coef(0.05, 0.3)));
    let row = CORE + rng.below(n - CORE);
    b[row] = json!(format!("{}*sat(x{})", rng.coef(0.05, 0.3), row));
    b
}

/// The model as a JSON value.
pub fn sparse_value(n: usize, seed: u64, kind: Kind) -> Value {
    assert!(
        n > CORE + 1,
        "a sparse model needs more than {} states",
        CORE + 1
    );
    let mut rng = Lcg(seed ^ 0x9e37_79b9_7f4a_7c15);
    let len = kind.chain();
    assert!(
        len == 0 || n > CORE + len + 1,
        "a chain of {len} needs more than {} states",
        CORE + len + 1
    );
    let mut f = dynamics(n, &mut rng);
    let mut b = nonlinear(n, &mut rng);
    if len > 0 {
        long_path(&mut f, len, &mut rng);
        let s = path(len)[len / 2];
        b[s] = json!(format!("{}*sat(x{})", rng.coef(0.05, 0.3), s + 1));
    }
    let states: Vec<Value> = (0..n)
        .map(|i| json!({"name": format!("x{}", i + 1), "value": rng.coef(0.1, 1.0)}))
        .collect();
    let [y1, y2] = outputs();
    let mut g = vec![json!([0]); n];
    g[0] = json!([1]);
    let mut model = Map::new();
    model.insert("name".into(), json!(format!("sparse{n}")));
    model.insert(
        "description".into(),
        json!(match len {
            0 => format!("random sparse chain, {n} states, seed {seed}"),
            _ => format!("random sparse chain, {n} states, a path of {len}, seed {seed}"),
        }),
    );
    model.insert("states".into(), json!(states));
    model.insert("inputs".into(), json!([{"name": "u"}]));
    let mut outputs = vec![format!("x{}", y1 + 1), format!("x{}", y2 + 1)];
    if len > 0 {
        // A third output, so that each observer can be blind to two faults.
        outputs.push(format!("x{}", CHAIN_OUTPUT + 1));
    }
    model.insert("outputs".into(), json!(outputs));
    if kind == Kind::Symbolic {
        symbolic_entries(&mut model, &mut f, &mut rng);
    }
    model.insert("F".into(), json!(f));
    model.insert("G".into(), json!(g));
    model.insert("B".into(), json!(b));
    let mut faults = vec![
        json!({"name": "d1", "enters": "x2", "size": "s1", "regressor": "1"}),
        json!({"name": "d2", "enters": "x5", "size": "s2", "regressor": "1"}),
    ];
    if len > 0 {
        let far = format!("x{}", path(len)[0] + 1);
        faults.push(json!({"name": "d3", "enters": far, "size": "s3", "regressor": "1"}));
    }
    model.insert("faults".into(), json!(faults));
    Value::Object(model)
}

/// Two parameters and a signal in a few entries of the first rows of F.
fn symbolic_entries(model: &mut Map<String, Value>, f: &mut [Vec<Value>], rng: &mut Lcg) {
    model.insert(
        "parameters".into(),
        json!({
            "k1": {"value": rng.coef(0.5, 2.0).abs()},
            "k2": {"value": rng.coef(0.5, 2.0).abs()}
        }),
    );
    model.insert(
        "signals".into(),
        json!({
            "rho": {"value": 0.3, "derivative": "rho_dot"},
            "rho_dot": {"value": 0.1}
        }),
    );
    f[1][0] = json!("k1");
    f[3][2] = json!("-k2");
    f[4][4] = json!("-k1*(1 + 0.2*cos(rho))");
    f[6][5] = json!("k2*k1");
}
