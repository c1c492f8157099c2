//! `lda derive` at scale: the analysis and design of random sparse models (see
//! `tests/common/sparse.rs`) of 30 and 200 states, 2 outputs, 2 faults, side by side.
//!
//! Run: `cargo bench --bench scale`. Each iteration is what `lda derive MODEL` computes
//! without `--symbolic`: the numeric observers at the operating point, then the design, whose
//! closed forms (for the Φ̇x correction) stop at the budget of exact work.

#[path = "../tests/common/sparse.rs"]
mod sparse;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use lda_synth::{Analysis, Design, Model};
use std::hint::black_box;
use std::time::Duration;

fn model(n: usize) -> Model {
    let text = sparse::sparse_model(n, 1, sparse::Kind::Symbolic);
    Model::from_json_str(&text, &format!("sparse{n}.json")).unwrap_or_else(|e| panic!("{e}"))
}

fn derive(c: &mut Criterion) {
    let mut group = c.benchmark_group("derive");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(10));
    for n in [30, 200] {
        let m = model(n);
        group.bench_with_input(BenchmarkId::new("sparse", n), &m, |b, m| {
            b.iter(|| {
                let analysis = Analysis::of(black_box(m)).unwrap_or_else(|e| panic!("{e}"));
                Design::new(&analysis).unwrap_or_else(|e| panic!("{e}"))
            })
        });
    }
    group.finish();
}

criterion_group!(benches, derive);
criterion_main!(benches);
