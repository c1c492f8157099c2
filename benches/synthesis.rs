//! Numeric and symbolic synthesis of the servo's three observers, side by side.
//!
//! Run: `cargo bench --bench synthesis`. The group `synthesis` has `numeric` (the observers at
//! the operating point by null spaces) and `symbolic` (the closed forms: the numeric structure
//! at a generic point, then the exact solution over the rational functions of the symbols).

use criterion::{criterion_group, criterion_main, Criterion};
use lda_synth::synth::closed_forms;
use lda_synth::synth::SymSystem;
use lda_synth::{synthesize_all, Model, Tolerances};
use std::hint::black_box;
use std::path::Path;

fn servo() -> Model {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/servo.json");
    Model::from_file(&path).unwrap_or_else(|e| panic!("{e}"))
}

fn synthesis(c: &mut Criterion) {
    let model = servo();
    let ev = model
        .evaluate(&model.default_point())
        .unwrap_or_else(|e| panic!("{e}"));
    let mut group = c.benchmark_group("synthesis");
    group.bench_function("numeric", |b| {
        b.iter(|| synthesize_all(black_box(&model), black_box(&ev), &Tolerances::default()))
    });
    group.bench_function("symbolic", |b| {
        b.iter(|| {
            let mut sys = SymSystem::of(black_box(&model))
                .unwrap_or_else(|| panic!("servo has closed forms"));
            closed_forms(&model, &mut sys, &Tolerances::default())
        })
    });
    group.finish();
}

criterion_group!(benches, synthesis);
criterion_main!(benches);
