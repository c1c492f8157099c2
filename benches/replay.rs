//! `lda replay` against the observers alone: what reading a log costs beside stepping the
//! observers on it, side by side in one run:
//! `cargo bench --bench replay -- --warm-up-time 1 --measurement-time 4`.
//!
//! The log: 20 000 rows (1 s at 20 kHz) of the servo trajectory of `lda_test_support::logs`
//! (`tests/support/src/trajectory.rs`: smooth, with speed reversals), written once into a temp
//! dir. Every entry is one pass over all the rows (throughput in rows), the exact variant,
//! one RK4 step per sample, no figures:
//!
//! - `csv_runtime`: the whole `lda_runtime::replay::run::replay` of the CSV log through
//!   `models/mappings/servo-columns.json` (q3_ddot the filtered derivative of q3_dot) with the
//!   generic runtime bank: opening the log, parsing its rows, the mapping's channels, the
//!   time stamps, the observers, writing `estimates.csv`;
//! - `csv_generated`: the same with the bank `lda_macros::observers!` generates from
//!   `models/servo.json` (`lda_runtime::observe::bank::generated`), as `lda replay --observers
//!   generated`;
//! - `parquet_runtime`: the same samples as Parquet (`ParquetWriter`);
//! - `mcap_runtime`: the same samples as JSON messages on one MCAP topic `/servo` (lz4
//!   chunks, written with the `mcap` crate by `lda_test_support::mcap_log`),
//!   through a mapping written beside it (servo-columns.json with `/servo.` before each
//!   column);
//! - `observers_only_runtime`, `observers_only_generated`: only the banks' `restart` and
//!   `step` over the channels' values of the same rows, computed beforehand and held in
//!   memory: what the observer time of the simulation loop measures.
//!
//! The banks (and the channels) are built outside the timed part; the model is designed
//! once. The ratio of an entry to `observers_only_*` is the replay's reading and writing
//! overhead. Before timing, the runtime and generated replays must write the same
//! estimates (to the last bit) and every format must replay all rows.

#[allow(dead_code)]
use lda_test_support::logs as long_log;
use lda_test_support::mcap_log;

mod gen {
    lda_macros::observers!("models/servo.json", module = servo);
}

use criterion::{criterion_group, criterion_main, BatchSize, Criterion, SamplingMode, Throughput};
use lda_kernel::Estimate;
use lda_runtime::observe::bank::VariantBank;
use lda_runtime::observe::observer::{RuntimeBank, Variant};
use lda_runtime::replay::channels::{self, InstanceChannels, Time};
use lda_runtime::replay::mapping::Mapping;
use lda_runtime::replay::run::{replay, Instance, Options, Summary};
use lda_runtime::replay::sink::SinkFormat;
use lda_synth::{Analysis, Design, Model};
use std::hint::black_box;
use std::path::{Path, PathBuf};

/// Rows of the log.
const ROWS: u64 = 20_000;

#[derive(Clone, Copy)]
enum Bank {
    Runtime,
    Generated,
}

/// The servo model, its observers, and a log with its mapping.
struct Fixture {
    model: Model,
    design: Design,
}

impl Fixture {
    fn bank(&self, kind: Bank) -> VariantBank {
        match kind {
            Bank::Runtime => VariantBank::new(
                Variant::Exact,
                RuntimeBank::new(&self.design, Variant::Exact, 1).expect("bank"),
            ),
            Bank::Generated => {
                lda_runtime::observe::bank::generated::<gen::servo::Cores>(Variant::Exact)
            }
        }
    }

    /// The mapping's instances (one), compiled against `columns`.
    fn instances(&self, m: &Mapping, columns: &[String], kind: Bank) -> Vec<Instance> {
        let inst = &m.instances[0];
        vec![Instance {
            name: inst.name.clone(),
            model: self.model.clone(),
            channels: InstanceChannels::new(&m.file, inst, &self.model, columns).expect("map"),
            banks: vec![self.bank(kind)],
        }]
    }
}

/// One replay of `log` through `m` into `out`.
fn run(log: &Path, m: &Mapping, instances: Vec<Instance>, out: &Path) -> Summary {
    let columns = channels::columns(m);
    let time = Time::new(m, &columns);
    let options = Options {
        timing: m.timing,
        format: SinkFormat::Csv,
        detection: m.detection.clone(),
        figures: false,
        parallel: false,
        group: lda_runtime::replay::run::GROUP,
        named: out.to_path_buf(),
        progress: &mut |_, _| true,
    };
    let count = instances.len();
    let mut instances: Vec<Option<Instance>> = instances.into_iter().map(Some).collect();
    let s = replay(
        "log",
        &mut || lda_runtime::replay::open(log, &columns),
        &time,
        count,
        &mut |i| Ok(instances[i].take().expect("built once")),
        out,
        options,
    )
    .expect("replay");
    assert_eq!(s.samples, ROWS);
    s
}

/// The channels' values of every row of `log`: (t, y, u, ρ) per row and the first x0.
type Samples = (Vec<(f64, Vec<f64>, Vec<f64>, Vec<f64>)>, Vec<f64>);

fn samples(f: &Fixture, log: &Path, m: &Mapping) -> Samples {
    let columns = channels::columns(m);
    let mut source = lda_runtime::replay::open(log, &columns).expect("log");
    let mut time = Time::new(m, &columns);
    let mut ch = InstanceChannels::new(&m.file, &m.instances[0], &f.model, &columns).expect("map");
    let (mut row, mut out, mut x0, mut last) = (vec![0.0; columns.len()], vec![], vec![], None);
    while source.next_row(&mut row).expect("row") {
        let t = time.of(&row);
        ch.eval(t, &row, last.map(|l| t - l));
        if last.is_none() {
            x0 = ch.x0.clone();
        }
        out.push((t, ch.y.clone(), ch.u.clone(), ch.rho.clone()));
        last = Some(t);
    }
    (out, x0)
}

/// The bank over the samples, as the replay steps it.
fn step_all(bank: &mut VariantBank, (rows, x0): &Samples) -> [Estimate<f64>; 3] {
    let mut e = [Estimate::default(); 3];
    let (t0, y, u, rho) = &rows[0];
    bank.bank.restart(*t0, y, u, rho, x0).expect("restart");
    for w in rows.windows(2) {
        let (t, y, u, rho) = &w[1];
        let dt = t - w[0].0;
        bank.bank
            .step(black_box(y), black_box(u), black_box(rho), dt, &mut e)
            .expect("step");
    }
    e
}

/// servo-columns.json for the MCAP log: every column `c` as `/servo.c`.
fn mcap_mapping(columns: &Path) -> serde_json::Value {
    fn prefix(v: &mut serde_json::Value) {
        match v {
            serde_json::Value::String(c) => {
                *v = serde_json::json!({ "column": format!("/servo.{c}") });
            }
            serde_json::Value::Object(o) => match o.get_mut("derivative") {
                Some(d) => prefix(d),
                None => o.values_mut().for_each(prefix),
            },
            _ => {}
        }
    }
    let text = std::fs::read_to_string(columns).expect("servo-columns.json");
    let mut m: serde_json::Value = serde_json::from_str(&text).expect("json");
    for key in ["time", "outputs", "inputs", "signals", "initial_state"] {
        prefix(&mut m[key]);
    }
    m
}

fn bench(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let model = Model::from_file(&root.join("models/servo.json")).expect("model");
    let design = Design::new(&Analysis::of(&model).expect("analysis")).expect("design");
    let f = Fixture { model, design };
    let dir = tempfile::tempdir().expect("temp dir");
    let at = |name: &str| dir.path().join(name);

    let columns_map = root.join("models/mappings/servo-columns.json");
    let mapping = Mapping::from_file(&columns_map).expect("mapping");
    long_log::write_csv(&at("log.csv"), ROWS).expect("csv");
    long_log::write_parquet(&at("log.parquet"), ROWS).expect("parquet");
    let mut mcap = mcap_log::McapLog::create(&at("log.mcap"));
    for k in 0..ROWS {
        let fields: Vec<(&str, f64)> = long_log::COLUMNS
            .into_iter()
            .zip(long_log::row(k))
            .collect();
        mcap.json("/servo", k * 50_000, &fields);
    }
    mcap.finish();
    let mcap_map = at("servo-mcap.json");
    std::fs::write(&mcap_map, mcap_mapping(&columns_map).to_string()).expect("mapping");
    let mcap_mapping = Mapping::from_file(&mcap_map).expect("mcap mapping");

    let cases: [(&str, PathBuf, &Mapping, Bank); 4] = [
        ("csv_runtime", at("log.csv"), &mapping, Bank::Runtime),
        ("csv_generated", at("log.csv"), &mapping, Bank::Generated),
        (
            "parquet_runtime",
            at("log.parquet"),
            &mapping,
            Bank::Runtime,
        ),
        ("mcap_runtime", at("log.mcap"), &mcap_mapping, Bank::Runtime),
    ];
    // Every case once: all rows, and the same estimates whatever the bank and format.
    let estimates = |name: &str| std::fs::read(at(name).join("estimates.csv")).expect("read");
    for (name, log, m, kind) in &cases {
        let columns = channels::columns(m);
        run(log, m, f.instances(m, &columns, *kind), &at(name));
    }
    for (name, ..) in &cases[1..] {
        assert!(estimates(name) == estimates("csv_runtime"), "{name}");
    }

    let mut group = c.benchmark_group("replay");
    group.sampling_mode(SamplingMode::Flat);
    group.sample_size(20);
    group.throughput(Throughput::Elements(ROWS));
    for (name, log, m, kind) in &cases {
        let (columns, out) = (channels::columns(m), at(name));
        group.bench_function(*name, |b| {
            b.iter_batched(
                || f.instances(m, &columns, *kind),
                |instances| run(log, m, instances, &out),
                BatchSize::PerIteration,
            )
        });
    }
    let data = samples(&f, &at("log.csv"), &mapping);
    assert_eq!(data.0.len() as u64, ROWS);
    for (name, kind) in [
        ("observers_only_runtime", Bank::Runtime),
        ("observers_only_generated", Bank::Generated),
    ] {
        group.bench_function(name, |b| {
            b.iter_batched(
                || f.bank(kind),
                |mut bank| step_all(&mut bank, &data),
                BatchSize::PerIteration,
            )
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
