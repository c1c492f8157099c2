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
//! (A fully random sparse graph, with long paths into the measured states, has generic
//! observer orders near n; its Krylov equations are then too ill-conditioned in floating
//! point for orders beyond ~20, which the eq. 8 check reports order by order.)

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
}

/// The two measured states (0-based), in the core.
pub fn outputs() -> [usize; 2] {
    [2, 5]
}

/// The JSON text of the sparse model with `n` ≥ 12 states.
pub fn sparse_model(n: usize, seed: u64, kind: Kind) -> String {
    let model = sparse_value(n, seed, kind);
    serde_json::to_string_pretty(&model).unwrap_or_else(|e| panic!("{e}"))
}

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
    let mut f = dynamics(n, &mut rng);
    let b = nonlinear(n, &mut rng);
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
        json!(format!("random sparse chain, {n} states, seed {seed}")),
    );
    model.insert("states".into(), json!(states));
    model.insert("inputs".into(), json!([{"name": "u"}]));
    model.insert(
        "outputs".into(),
        json!([format!("x{}", y1 + 1), format!("x{}", y2 + 1)]),
    );
    if kind == Kind::Symbolic {
        symbolic_entries(&mut model, &mut f, &mut rng);
    }
    model.insert("F".into(), json!(f));
    model.insert("G".into(), json!(g));
    model.insert("B".into(), json!(b));
    model.insert(
        "faults".into(),
        json!([
            {"name": "d1", "enters": "x2", "size": "s1", "regressor": "1"},
            {"name": "d2", "enters": "x5", "size": "s2", "regressor": "1"}
        ]),
    );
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
