//! One whole 30 s section-5 scenario (plant, controller, six observers) with the generic
//! runtime observers and with the generated ones, beside the plant and controller alone, in
//! one run: `cargo bench --bench scenario`.

use criterion::{criterion_group, criterion_main, Criterion};
use lda_runtime::run::scenario::Scenario;
use lda_runtime::run::simulate::{run, run_with, Mode};
use lda_synth::{Analysis, Design, Model};
use std::path::Path;

use lda_test_support::generated::generated_banks;

fn bench(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let s =
        Scenario::from_file(&root.join("models/scenarios/paper-constant.json")).expect("scenario");
    let model = Model::from_file(&s.model).expect("model");
    let d = Design::new(&Analysis::of(&model).expect("analysis")).expect("design");
    let mut g = c.benchmark_group("scenario");
    g.sample_size(10);
    g.bench_function("full", |b| {
        b.iter(|| run(&s, &model, &d, Mode::Full, &mut |_| {}).expect("run"))
    });
    g.bench_function("full_generated", |b| {
        b.iter(|| {
            let mut banks = generated_banks(&s);
            run_with(&s, &model, &mut banks, &mut |_| {}).expect("run")
        })
    });
    g.bench_function("plant_only", |b| {
        b.iter(|| run(&s, &model, &d, Mode::PlantOnly, &mut |_| {}).expect("run"))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
