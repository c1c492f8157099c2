//! Reading and validating a model with many named expressions: the time grows linearly with
//! their number (the ordering of the expressions by use was quadratic before issue 12).
//!
//! Run: `cargo bench --bench model_reading`. The group `named_expressions` reads models with
//! 10 and 100 independent chains of 999 expressions each, written in reverse order (each
//! expression before the ones it uses, so that the ordering must search); the ratio of the
//! two times is the growth for 10 times the expressions (10 for linear work).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use lda_synth::Model;
use serde_json::{json, Map, Value};
use std::hint::black_box;

/// A two-state model with `chains` chains `c{i}_1 = p*s`, `c{i}_k = c{i}_{k-1}`.
fn model(chains: usize) -> String {
    let mut items: Vec<(String, Value)> = Vec::new();
    for c in 0..chains {
        for k in 1..=999 {
            let expr = if k == 1 {
                "p*s".to_string()
            } else {
                format!("c{c}_{}", k - 1)
            };
            items.push((format!("c{c}_{k}"), json!({ "expr": expr })));
        }
    }
    items.reverse();
    let expressions: Map<String, Value> = items.into_iter().collect();
    let m = json!({
        "name": "chains",
        "states": [{ "name": "x" }, { "name": "y" }],
        "outputs": ["x"],
        "parameters": { "p": { "value": 2.0 } },
        "signals": { "s": { "value": 1.0, "derivative": "sd" }, "sd": { "value": 0.0 } },
        "expressions": expressions,
        "F": [[0, "p*s"], [0, 0]],
        "B": ["0", "sign(p)*y"],
        "faults": [{ "name": "d", "enters": "y", "size": "dy", "regressor": "1" }]
    });
    m.to_string()
}

fn named_expressions(c: &mut Criterion) {
    let mut group = c.benchmark_group("named_expressions");
    group.sample_size(10);
    for chains in [10, 100] {
        let text = model(chains);
        group.bench_with_input(BenchmarkId::from_parameter(chains * 999), &text, |b, t| {
            b.iter(|| Model::from_json_str(black_box(t), "chains.json").map(|m| m.n()))
        });
    }
    group.finish();
}

criterion_group!(benches, named_expressions);
criterion_main!(benches);
