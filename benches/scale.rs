//! `lda derive` at scale: the analysis and design of random sparse models (see
//! `tests/support/src/sparse.rs`) of 30 and 200 states, 2 outputs, 2 faults (group `derive`), and
//! of one servo against 6, 12, 24 and 48 side by side (`tests/support/src/servos.rs`: 5 states
//! and 3 faults a joint, block diagonal; group `servos`), whose cost should grow with the joints,
//! not faster: compare `joints/N` with N × `joints/1` (issue 28 asks at most 1.5 times that).
//!
//! Run: `cargo bench --bench scale` (`-- servos` for the servos alone). Each iteration is what
//! `lda derive MODEL` computes without `--symbolic`: the numeric observers at the operating
//! point, then the design, whose closed forms (for the Φ̇x correction) stop at the budget of
//! exact work; for the servos also the robustness section and the JSON report, every stage of
//! the command but the printing.

use lda_test_support::sparse;

use lda_test_support::servos;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use lda_synth::diagnose::robustness::{robustness, At, RobustnessOptions};
use lda_synth::report::{DeriveJson, DeriveReport};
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

/// `models/servo.json` itself for one joint, else `joints` servos side by side.
fn servos(joints: usize) -> Model {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/models/servo.json");
    let servo = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let text = match joints {
        1 => servo,
        _ => servos::side_by_side(&servo, joints),
    };
    Model::from_json_str(&text, &format!("servo{joints}.json")).unwrap_or_else(|e| panic!("{e}"))
}

fn servo_joints(c: &mut Criterion) {
    let mut group = c.benchmark_group("servos");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(10));
    for joints in [1, 6, 12, 24, 48] {
        let m = servos(joints);
        group.bench_with_input(BenchmarkId::new("joints", joints), &m, |b, m| {
            b.iter(|| derive_command(black_box(m)))
        });
    }
    group.finish();
}

/// What `lda derive MODEL --format json` computes: analysis, design, robustness, and the JSON
/// text of the report with the robustness after it (as the command writes it, in one pass).
fn derive_command(m: &Model) -> String {
    let analysis = Analysis::of(m).unwrap_or_else(|e| panic!("{e}"));
    let design = Design::new(&analysis).unwrap_or_else(|e| panic!("{e}"));
    let at = At::operating(m);
    let robust = robustness(m, &design, &at, &RobustnessOptions::default());
    let report = DeriveReport::new(&analysis, Some(design), false);
    let whole = DeriveJson {
        report: &report,
        robustness: robust.as_ref().ok(),
    };
    lda_synth::report::to_json_pretty(&whole).unwrap_or_else(|e| panic!("{e}"))
}

criterion_group!(benches, derive, servo_joints);
criterion_main!(benches);
