//! A structure-aware grammar fuzzer of the four readers: models (`Model::from_json_str`, then
//! `Analysis::of` and `Design::new`), reference files (`Reference::from_file` on the servo),
//! scenarios (`Scenario::from_file`) and expressions (`Expr::parse`).
//!
//! Cases are valid inputs generated from the grammars of `models/README.md` and
//! `models/scenarios/README.md`, mutations that make them invalid in a known place (a missing
//! or unknown field, a wrong type, an unknown name, unbalanced parentheses, numbers out of
//! range, empty arrays, deep nesting, long chains of named expressions, bytes that are not
//! UTF-8, truncation …) and mutations of unknown validity (byte flips of the corpus in
//! `tests/fuzz/corpus/`). Every case runs under `catch_unwind` and a watchdog
//! (`tests/support/src/fuzz/harness.rs`): a panic fails the test with the minimised input, a case past
//! 10 s prints its input and aborts, cases past 1 s are listed. Valid inputs must be
//! accepted; known-invalid ones refused with a message that names the file and, where the
//! mutation is localised, the JSON path and the column.
//!
//! The CI slice runs 512 cases in all, on a fixed seed, so every run is the same (about 1 s
//! once built):
//!
//! ```sh
//! cargo test -p lda --test it fuzz::
//! ```
//!
//! A campaign runs more cases, on another seed (`random` prints the one it drew), and prints
//! per reader what the cases came to and which were slow (20 000 cases: 25–35 s here, two
//! cores shared):
//!
//! ```sh
//! LDA_FUZZ_CASES=20000 LDA_FUZZ_SEED=random LDA_FUZZ_OUT=fuzz-out \
//!     cargo test -p lda --test it fuzz:: -- --nocapture
//! ```
//!
//! (the test profile optimises the readers). `LDA_FUZZ_CASES` is shared out 40 % to models
//! and 20 % to each other reader. `LDA_FUZZ_OUT` is a folder where slow and hanging inputs
//! are saved in full, for the ignored `replay` test (`LDA_FUZZ_REPLAY=file`).
//! `LDA_FUZZ_STRICT=1` judges the mutations of `LENIENT` and the seeds of `OPEN_FINDINGS`
//! strictly without editing them.
//! `LDA_FUZZ_MAX_STATES` (default 3), `LDA_FUZZ_DEPTH` (expression depth, 3),
//! `LDA_FUZZ_MAX_CHAIN` (named-expression chains, 200) and `LDA_FUZZ_MAX_ALIASES` (reference
//! alias chains, 12) cap the generated inputs. A failing case, minimised by proptest, belongs
//! in the corpus (`tests/support/src/fuzz/corpus.rs` says how files are named) as a regression seed.

use lda_test_support::fuzz::case;
use lda_test_support::fuzz::corpus;
use lda_test_support::fuzz::expr_gen;
use lda_test_support::fuzz::grammar;
use lda_test_support::fuzz::harness;
use lda_test_support::fuzz::json;
use lda_test_support::fuzz::model_gen;
use lda_test_support::fuzz::model_mut;
use lda_test_support::fuzz::mutate;
use lda_test_support::fuzz::readers;
use lda_test_support::fuzz::reference_gen;
use lda_test_support::fuzz::scenario_gen;

use case::{judge, Case, Expect, Gate, Verdict};
use grammar::Choices;
use lda_synth::Model;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed, TestCaseError, TestRunner};
use readers::{Read, Scratch};
use std::collections::{BTreeMap, BTreeSet};
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// The gates whose mutations the readers may still accept. Empty: every check of issue 12
/// (duplicate keys and outputs, zero regressors, derivative cycles) has landed, so their
/// mutations must be refused.
const LENIENT: &[Gate] = &[];

/// Corpus files (`kind/name`) on which a reader still fails: findings of the fuzzer that are
/// reported and not fixed yet. Their replay prints the failure instead of failing, and they
/// are not mutated, so that the CI slice passes on today's code; make the replay strict with
/// `const OPEN_FINDINGS: &[&str] = &[];` once they are fixed (or under `LDA_FUZZ_STRICT=1`).
const OPEN_FINDINGS: &[&str] = &[];

/// Cases of one CI run, over all readers.
const CI_CASES: u32 = 512;

/// The seed of the CI slice.
const CI_SEED: u64 = 12;

/// `LDA_FUZZ_STRICT=1` is set.
fn strict() -> bool {
    std::env::var("LDA_FUZZ_STRICT").as_deref() == Ok("1")
}

/// The gates judged leniently: `LENIENT`, or none under `LDA_FUZZ_STRICT=1`.
fn lenient() -> &'static [Gate] {
    if strict() {
        &[]
    } else {
        LENIENT
    }
}

/// The corpus files whose failures are tolerated: `OPEN_FINDINGS`, or none under
/// `LDA_FUZZ_STRICT=1`.
fn open_findings() -> &'static [&'static str] {
    if strict() {
        &[]
    } else {
        OPEN_FINDINGS
    }
}

/// The seeds of `kind` that the fuzzer mutates: neither slow ones nor open findings.
fn mutation_seeds(kind: &str) -> Arc<Vec<corpus::Seed>> {
    let seeds = corpus::load(kind)
        .into_iter()
        .filter(|s| !s.name.starts_with("slow-"))
        .filter(|s| !OPEN_FINDINGS.contains(&format!("{kind}/{}", s.name).as_str()))
        .collect();
    Arc::new(seeds)
}

/// A number from the environment variable `name`, or `default`.
fn env_number<T: std::str::FromStr>(name: &str, default: T) -> T {
    match std::env::var(name) {
        Ok(v) => v
            .parse()
            .unwrap_or_else(|_| panic!("{name}={v} is not a number")),
        Err(_) => default,
    }
}

/// The seed of the run: `LDA_FUZZ_SEED`, a new one for `LDA_FUZZ_SEED=random` (printed, so
/// that the run can be repeated), or the CI seed.
fn seed() -> u64 {
    static SEED: std::sync::OnceLock<u64> = std::sync::OnceLock::new();
    *SEED.get_or_init(|| match std::env::var("LDA_FUZZ_SEED").as_deref() {
        Ok("random") => {
            let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH);
            let seed = now.map_or(0, |d| d.as_nanos() as u64);
            eprintln!("fuzz: LDA_FUZZ_SEED={seed}");
            seed
        }
        _ => env_number("LDA_FUZZ_SEED", CI_SEED),
    })
}

/// The runner of one reader's share (in percent) of the cases.
fn runner(share: u32) -> TestRunner {
    let total: u32 = env_number("LDA_FUZZ_CASES", CI_CASES);
    TestRunner::new(Config {
        cases: (total * share / 100).max(1),
        rng_seed: RngSeed::Fixed(seed()),
        // Failing cases are minimised by proptest and belong in the corpus, not in a
        // proptest-regressions file.
        failure_persistence: None,
        max_shrink_iters: 2000,
        max_shrink_time: 120_000,
        ..Config::default()
    })
}

/// The decisions of a case (see `grammar::Choices`): those of the generator, and those of
/// the kind of case and its mutation, apart so that a long generated input does not use up
/// the decisions of its mutation.
fn choices() -> impl Strategy<Value = (Vec<u32>, Vec<u32>)> {
    (
        prop::collection::vec(any::<u32>(), 0..1200),
        prop::collection::vec(any::<u32>(), 1..64),
    )
}

/// Counts of what the cases of one reader came to, by kind of case.
#[derive(Default)]
struct Tally(BTreeMap<String, usize>);

impl Tally {
    fn add(&mut self, key: String) {
        *self.0.entry(key).or_default() += 1;
    }
}

/// The kind of a case, for the tally: its label up to the first `:`.
fn kind(case: &Case) -> &str {
    case.label.split(':').next().unwrap_or_default()
}

/// Judge one read case and tally it; `Err` fails the case.
fn check(case: &Case, read: Result<Read, String>, tally: &Mutex<Tally>) -> Result<(), String> {
    let read = read.map_err(|finding| format!("PANIC or broken invariant: {finding}"))?;
    let verdict = judge(case, &read.file, &read.answer, lenient())?;
    let mut tally = tally.lock().unwrap_or_else(|p| p.into_inner());
    let key = match verdict {
        Verdict::Pass => "pass".to_string(),
        Verdict::GatedAccepted(g) => format!("ACCEPTED, gate {g}"),
        Verdict::UnknownAccepted => "unknown validity, accepted".to_string(),
        Verdict::UnknownRefused => "unknown validity, refused".to_string(),
    };
    tally.add(format!("{} → {key}", kind(case)));
    match &read.analysis {
        Some(Ok(())) => tally.add("(accepted models: analysis and design ok)".into()),
        Some(Err(_)) => tally.add("(accepted models: analysis or design refused)".into()),
        None => {}
    }
    Ok(())
}

/// Run `strategy`'s cases through `test` (which judges and tallies each), print the tally
/// and the slow cases, and fail with proptest's minimised case if one fails.
fn fuzz<S: Strategy>(
    target: &str,
    share: u32,
    strategy: S,
    test: impl Fn(S::Value, &Mutex<Tally>) -> Result<(), TestCaseError>,
) {
    let mut runner = runner(share);
    let tally = Mutex::new(Tally::default());
    let started = Instant::now();
    let result = runner.run(&strategy, |value| test(value, &tally));
    let tally = tally.into_inner().unwrap_or_else(|p| p.into_inner());
    let count: usize = tally
        .0
        .iter()
        .filter(|(k, _)| !k.starts_with('('))
        .map(|(_, v)| v)
        .sum();
    eprintln!("fuzz {target}: {count} cases in {:.1?}", started.elapsed());
    for (key, n) in &tally.0 {
        eprintln!("  {n:6}  {key}");
    }
    let slow = harness::slow_cases()
        .lock()
        .unwrap_or_else(|p| p.into_inner());
    for s in slow.iter().filter(|s| s.label.starts_with(target)) {
        eprintln!("  slow ({:.1?}): {}\n{}", s.took, s.label, s.input);
    }
    if let Err(e) = result {
        panic!("fuzz {target}: {e}");
    }
}

/// `fuzz` for cases that are judged by `check` alone.
fn fuzz_reader<S: Strategy<Value = Case>>(
    target: &str,
    share: u32,
    strategy: S,
    read: impl Fn(&Case) -> Result<Read, String>,
) {
    fuzz(target, share, strategy, |case, tally| {
        check(&case, read(&case), tally).map_err(TestCaseError::fail)
    });
}

/// The size caps of generated models.
fn limits() -> model_gen::Limits {
    model_gen::Limits {
        states: env_number("LDA_FUZZ_MAX_STATES", 3),
        depth: env_number("LDA_FUZZ_DEPTH", 3),
        chain: env_number("LDA_FUZZ_MAX_CHAIN", 200),
    }
}

/// The servo model, which the reference and scenario generators build on.
fn servo() -> Arc<Model> {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("models/servo.json");
    Arc::new(Model::from_file(&path).unwrap_or_else(|e| panic!("{e}")))
}

#[test]
fn fuzz_model_reader() {
    let seeds = mutation_seeds("model");
    let lim = limits();
    let strategy = choices().prop_map(move |(data, mutation)| {
        let (mut c, mut m) = (Choices::new(&data), Choices::new(&mutation));
        let g = model_gen::model(&mut c, lim);
        match m.below(20) {
            0..=5 => Case::text("model valid", json::text(&g.doc), Expect::Valid),
            6..=14 => model_mut::known(&mut m, &g),
            15..=16 => mutate::any(&mut m, &g.doc, "model"),
            _ => corpus::mutated(&mut m, &seeds),
        }
    });
    let scratch = Scratch::new();
    fuzz_reader("model", 40, strategy, |case| readers::model(case, &scratch));
}

#[test]
fn fuzz_reference_reader() {
    let seeds = mutation_seeds("reference");
    let model = servo();
    let servo = model.clone();
    let strategy = choices().prop_map(move |(data, mutation)| {
        let (mut c, mut m) = (Choices::new(&data), Choices::new(&mutation));
        let g = reference_gen::reference(&mut c, &model);
        match m.below(20) {
            0..=5 => Case::text("reference valid", json::text(&g.doc), Expect::Valid),
            6..=14 => reference_gen::known(&mut m, &g),
            15..=16 => mutate::any(&mut m, &g.doc, "reference"),
            _ => corpus::mutated(&mut m, &seeds),
        }
    });
    let scratch = Scratch::new();
    fuzz_reader("reference", 20, strategy, |case| {
        readers::reference(case, &scratch, &servo)
    });
}

#[test]
fn fuzz_scenario_reader() {
    let seeds = mutation_seeds("scenario");
    let model = servo();
    let strategy = choices().prop_map(move |(data, mutation)| {
        let (mut c, mut m) = (Choices::new(&data), Choices::new(&mutation));
        let g = scenario_gen::scenario(&mut c, &model);
        match m.below(20) {
            0..=5 => Case::text("scenario valid", json::text(&g.doc), Expect::Valid),
            6..=14 => scenario_gen::known(&mut m, &g),
            15..=16 => mutate::any(&mut m, &g.doc, "scenario"),
            _ => corpus::mutated(&mut m, &seeds),
        }
    });
    let scratch = Scratch::new();
    fuzz_reader("scenario", 20, strategy, |case| {
        readers::scenario(case, &scratch)
    });
}

/// An expression case from the generator's decisions `c` and the mutation's `m`, with the
/// names a valid one uses (for the check of `Expr::names`).
fn expr_case(
    c: &mut Choices,
    m: &mut Choices,
    seeds: &[corpus::Seed],
) -> (Case, Option<BTreeSet<String>>) {
    let (src, tokens) = expr_gen::valid(c, 5);
    let case = match m.below(20) {
        0..=5 => {
            return (
                Case::text("expr valid", src, Expect::Valid),
                Some(tokens.names),
            )
        }
        6..=12 => expr_gen::invalid(m, &src, &tokens),
        13 => expr_gen::too_deep(m, &src),
        14..=16 => expr_gen::soup(c),
        _ => expr_seed(m, seeds),
    };
    (case, None)
}

/// A mutation of an expression seed: known invalid around a valid seed, else byte flips.
fn expr_seed(c: &mut Choices, seeds: &[corpus::Seed]) -> Case {
    let seed = c.pick(seeds);
    let text = String::from_utf8_lossy(&seed.bytes).trim().to_string();
    // Wrapped, a seed at a parser limit (`ok-limit-…`) would fail at the limit instead.
    let valid = matches!(corpus::expectation(&seed.name), Expect::Valid);
    if valid && !seed.name.starts_with("ok-limit-") && c.chance(60) {
        let tokens = grammar::Tokens {
            tokens: vec![text.clone()],
            names: BTreeSet::new(),
        };
        return expr_gen::invalid(c, &text, &tokens);
    }
    mutate::flipped(c, &seed.bytes, &format!("seed {}", seed.name))
}

#[test]
fn fuzz_expression_parser() {
    let seeds = mutation_seeds("expr");
    let strategy = choices().prop_map(move |(data, mutation)| {
        expr_case(
            &mut Choices::new(&data),
            &mut Choices::new(&mutation),
            &seeds,
        )
    });
    fuzz("expr", 20, strategy, |(case, names), tally| {
        let read = readers::expr(&case);
        if let (Some(want), Ok(Read { answer: Ok(()), .. })) = (&names, &read) {
            let got = lda_synth::lang::expr::Expr::parse(&String::from_utf8_lossy(&case.bytes))
                .map(|e| e.names())
                .map_err(|e| TestCaseError::fail(e.to_string()))?;
            prop_assert_eq!(&got, want, "names of {:?}", case);
        }
        check(&case, read, tally).map_err(TestCaseError::fail)
    });
}

/// Every corpus file through its reader: none panics or hangs, and each does what its name
/// says (`tests/support/src/fuzz/corpus.rs`).
#[test]
fn corpus_replays() {
    let scratch = Scratch::new();
    let servo = servo();
    let mut failures = Vec::new();
    for kind in KINDS {
        for seed in corpus::load(kind) {
            if seed.name.starts_with("slow-") {
                continue;
            }
            let case = corpus::replay(&seed);
            let tally = Mutex::new(Tally::default());
            let result = check(&case, read(kind, &case, &scratch, &servo), &tally);
            let place = format!("{kind}/{}", seed.name);
            match (result, open_findings().contains(&place.as_str())) {
                (Err(e), true) => eprintln!("open finding (reported, not fixed): {place}: {e}"),
                (Err(e), false) => failures.push(format!("{place}: {e}")),
                (Ok(()), true) => eprintln!("{place} passes now: take it off OPEN_FINDINGS"),
                (Ok(()), false) => {}
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The corpus folders, named after their readers.
const KINDS: [&str; 4] = ["model", "reference", "scenario", "expr"];

/// `case` through the reader of `kind`.
fn read(kind: &str, case: &Case, scratch: &Scratch, servo: &Model) -> Result<Read, String> {
    match kind {
        "model" => readers::model(case, scratch),
        "reference" => readers::reference(case, scratch, servo),
        "scenario" => readers::scenario(case, scratch),
        _ => readers::expr(case),
    }
}

/// The slow seeds of the corpus read (and models analysed and designed) within
/// `harness::SLOW_BOUND`, accepted or refused: fails until the budgets, size limits and checks
/// of issue 12 land.
#[test]
#[ignore = "the slow seeds take seconds until the budgets of issue 12 land"]
fn slow_seeds_within_a_second() {
    // Timed, not aborted: some of them take longer than the hang bound today.
    harness::set_hang_bound(std::time::Duration::from_secs(600));
    let (scratch, servo) = (Scratch::new(), servo());
    let mut slow = Vec::new();
    for kind in KINDS {
        for seed in corpus::load(kind) {
            if !seed.name.starts_with("slow-") {
                continue;
            }
            let case = corpus::replay(&seed);
            let started = Instant::now();
            let read = read(kind, &case, &scratch, &servo);
            let took = started.elapsed();
            let tally = Mutex::new(Tally::default());
            if let Err(e) = check(&case, read, &tally) {
                panic!("{kind}/{}: {e}", seed.name);
            }
            if took > harness::SLOW_BOUND {
                slow.push(format!("{kind}/{}: {took:.1?}", seed.name));
            }
        }
    }
    assert!(slow.is_empty(), "slow: {}", slow.join(", "));
}

/// The harness turns a panic into an error that says where it happened and its message.
#[test]
fn harness_reports_a_panic() {
    let message = "a deliberate panic of the harness test";
    let line = line!() + 1;
    let caught = harness::guarded("harness test", b"input", || -> () { panic!("{message}") });
    let at = format!("harness test panicked at tests/it/fuzz.rs:{line}:");
    match caught {
        Err(e) => assert!(e.starts_with(&at) && e.ends_with(message), "{e}"),
        Ok(()) => panic!("the panic was not caught"),
    }
    assert_eq!(harness::guarded("harness test", b"input", || 7), Ok(7));
}

/// The watchdog aborts a case past the hang bound and prints its input: this test runs
/// [`hang_for_the_watchdog`] in a child process with a bound of 0.5 s.
#[test]
fn watchdog_aborts_a_hang() {
    let exe = std::env::current_exe().unwrap_or_else(|e| panic!("{e}"));
    let out = std::process::Command::new(exe)
        .args([
            "--ignored",
            "--exact",
            "fuzz::hang_for_the_watchdog",
            "--nocapture",
        ])
        .env("LDA_FUZZ_HANG_S", "0.5")
        .output()
        .unwrap_or_else(|e| panic!("{e}"));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "the child was not aborted: {stderr}");
    assert!(
        stderr.contains("HANG: watchdog test") && stderr.contains("the hanging input"),
        "{stderr}"
    );
}

/// A case that sleeps for 3 s: aborted by the watchdog when `watchdog_aborts_a_hang` runs it
/// with a short bound, finished otherwise.
#[test]
#[ignore = "run by watchdog_aborts_a_hang"]
fn hang_for_the_watchdog() {
    let slept = harness::guarded("watchdog test", b"the hanging input", || {
        std::thread::sleep(std::time::Duration::from_secs(3))
    });
    assert!(slept.is_ok());
}

/// A tool for findings: replays the file `LDA_FUZZ_REPLAY` (a corpus file, or an input saved
/// in `LDA_FUZZ_OUT`) through the reader `LDA_FUZZ_READER` (`model`, the default, `reference`,
/// `scenario` or `expr`) and prints the answer and the time of each stage.
#[test]
#[ignore = "a tool: replays the file named by LDA_FUZZ_REPLAY"]
fn replay() {
    let Some(path) = std::env::var_os("LDA_FUZZ_REPLAY") else {
        return;
    };
    let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{path:?}: {e}"));
    let case = Case {
        label: "replay".into(),
        bytes: bytes.clone(),
        expect: Expect::Unknown,
    };
    let scratch = Scratch::new();
    let reader = std::env::var("LDA_FUZZ_READER").unwrap_or_else(|_| "model".into());
    let started = Instant::now();
    if reader == "model" {
        return replay_model(&bytes);
    }
    let read = read(&reader, &case, &scratch, &servo());
    let answer = read.map(|r| r.answer);
    eprintln!("{reader} reader: {answer:?} in {:.3?}", started.elapsed());
}

/// The stages of the model pipeline on `bytes`, timed one by one.
fn replay_model(bytes: &[u8]) {
    let text = String::from_utf8_lossy(bytes);
    let t = Instant::now();
    let model = match Model::from_json_str(&text, "replay") {
        Ok(m) => m,
        Err(e) => return eprintln!("model reader: {e} in {:.3?}", t.elapsed()),
    };
    eprintln!("model reader: ok in {:.3?}", t.elapsed());
    let t = Instant::now();
    let analysis = match lda_synth::Analysis::of(&model) {
        Ok(a) => a,
        Err(e) => return eprintln!("analysis: {e} in {:.3?}", t.elapsed()),
    };
    eprintln!("analysis: ok in {:.3?}", t.elapsed());
    let t = Instant::now();
    let design = lda_synth::Design::new(&analysis).map(drop);
    eprintln!("design: {design:?} in {:.3?}", t.elapsed());
}
// ---------------------------------------------------------------------------------------------
// The command fuzzer: the `lda` binary on mutated mappings, logs, campaigns, sensor specs and
// models (tests/support/src/fuzz/commands.rs classifies each run).
// ---------------------------------------------------------------------------------------------

use lda_test_support::fuzz::cmd_inputs;
use lda_test_support::fuzz::commands::{self, Class, CmdCase, Ran};
use lda_test_support::rng::Lcg;

/// Cases of the CI slice of the command fuzzer, 20 of every target (about 5 s on 2 cores).
const CMD_CI_CASES: usize = 180;

/// Kinds of case (see [`cmd_kind`]) that fail today: findings reported in issue 28 with a
/// reproducer in `tests/fuzz/corpus/commands/`, printed and not failed by the CI slice
/// (strict under `LDA_FUZZ_STRICT=1`). Empty it as the fixes land.
const CMD_OPEN: &[&str] = &[];

/// Case `i` of the run seeded `seed`: target `i` modulo the targets, its decisions from
/// the generator seeded by both.
fn cmd_case(seed: u64, i: usize, logs: &cmd_inputs::Logs) -> CmdCase {
    let target = cmd_inputs::TARGETS[i % cmd_inputs::TARGETS.len()];
    let mut rng = Lcg(seed ^ (i as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15));
    let data: Vec<u32> = (0..2048).map(|_| rng.bits31() as u32).collect();
    cmd_inputs::case(target, &mut Choices::new(&data), logs)
}

/// The kind of a case for tallies and the open list: its label without numbers, cut at
/// the first `:`, before the first byte edit (`flip@…`) or after four words.
fn cmd_kind(case: &CmdCase) -> String {
    let label = case.label.split(':').next().unwrap_or_default();
    let words: Vec<&str> = label
        .split_whitespace()
        .take_while(|w| !w.contains('@'))
        .take(4)
        .collect();
    let kind = words.join(" ");
    kind.chars().filter(|c| !c.is_ascii_digit()).collect()
}

/// The `lda` binary under test.
fn lda_exe() -> &'static std::path::Path {
    std::path::Path::new(env!("CARGO_BIN_EXE_lda"))
}

/// Run `cases` on `threads` threads, each in a folder of its own; the outcome of each.
fn run_cmd_cases(cases: &[CmdCase], threads: usize) -> Vec<(Class, Ran)> {
    let next = std::sync::atomic::AtomicUsize::new(0);
    let done = Mutex::new(vec![None; cases.len()]);
    let limits = commands::Limits {
        deadline: std::time::Duration::from_secs(env_number("LDA_FUZZ_HANG_S", 30)),
        memory_kib: env_number("LDA_FUZZ_MEMORY_KIB", 2 << 20),
    };
    std::thread::scope(|s| {
        for _ in 0..threads.max(1) {
            s.spawn(|| loop {
                let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                let Some(case) = cases.get(i) else { break };
                let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
                let ran = commands::run(lda_exe(), case, dir.path(), limits)
                    .unwrap_or_else(|e| panic!("{}: {e}", case.label));
                let class = commands::classify(case, &ran);
                done.lock().unwrap_or_else(|p| p.into_inner())[i] = Some((class, ran));
            });
        }
    });
    let done = done.into_inner().unwrap_or_else(|p| p.into_inner());
    done.into_iter().flatten().collect()
}

/// One line on a failed case: its class, label, arguments and what it printed.
fn cmd_report(case: &CmdCase, class: Class, ran: &Ran) -> String {
    let err: String = ran.stderr.chars().take(600).collect();
    format!(
        "{}: {} (status {:?}, signal {:?})\n    lda {}\n    {}",
        class.name(),
        case.label,
        ran.status,
        ran.signal,
        case.args.join(" "),
        err.trim().replace('\n', "\n    ")
    )
}

/// What a case expects, in tallies.
fn expect_name(expect: &Expect) -> &'static str {
    match expect {
        Expect::Valid => "valid",
        Expect::Invalid { .. } => "invalid",
        Expect::Unknown => "unknown",
    }
}

/// The failures of `cases` (open ones apart unless strict), the tally by target,
/// expectation and class printed (and by kind of case with `save`); reproducers saved
/// under `save` (the first 3 of each kind and class).
fn cmd_fuzz(cases: &[CmdCase], threads: usize, save: Option<&std::path::Path>) -> Vec<String> {
    let started = Instant::now();
    let outcomes = run_cmd_cases(cases, threads);
    let mut tally: BTreeMap<(String, &str, &str), usize> = BTreeMap::new();
    let mut kinds: BTreeMap<String, usize> = BTreeMap::new();
    let mut saved: BTreeMap<(String, Class), usize> = BTreeMap::new();
    let mut failures = Vec::new();
    for (i, (case, (class, ran))) in cases.iter().zip(&outcomes).enumerate() {
        let target = case.target().to_string();
        *tally
            .entry((target, expect_name(&case.expect), class.name()))
            .or_default() += 1;
        let kind = cmd_kind(case);
        *kinds.entry(kind.clone()).or_default() += 1;
        if *class == Class::Pass {
            continue;
        }
        let n = saved.entry((kind.clone(), *class)).or_default();
        if let (Some(dir), true) = (save, *n < 3) {
            let name = format!("{}-{i}", case.target().replace('/', "-"));
            let _ = commands::save(dir, *class, &name, case);
        }
        *n += 1;
        let report = cmd_report(case, *class, ran);
        if !strict() && CMD_OPEN.iter().any(|k| kind.starts_with(k)) {
            eprintln!("open finding (reported, not fixed): {report}");
        } else {
            failures.push(report);
        }
    }
    eprintln!(
        "fuzz commands: {} cases in {:.1?}",
        cases.len(),
        started.elapsed()
    );
    for ((target, expect, class), n) in &tally {
        eprintln!("  {n:6}  {target} ({expect}) → {class}");
    }
    for ((kind, class), n) in &saved {
        eprintln!("  {n:6}  {} ← {kind}", class.name());
    }
    if save.is_some() {
        eprintln!("by kind of case:");
        kinds.iter().for_each(|(k, n)| eprintln!("  {n:6}  {k}"));
    }
    failures
}

/// The CI slice: a few cases of every target on a fixed seed, each a pass (or an open
/// finding).
#[test]
fn fuzz_commands() {
    let logs = cmd_inputs::Logs::new();
    let cases: Vec<CmdCase> = (0..CMD_CI_CASES)
        .map(|i| cmd_case(CI_SEED, i, &logs))
        .collect();
    let failures = cmd_fuzz(&cases, 2, None);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The classifier on runs of a stand-in program (`sh -c …`): each class of outcome is told
/// apart, so that a campaign of passes means something.
#[test]
fn command_outcomes_are_classified() {
    let sh = std::path::Path::new("/bin/sh");
    let limits = commands::Limits {
        deadline: std::time::Duration::from_millis(300),
        memory_kib: 1 << 20,
    };
    let classify = |script: &str, expect: Expect| {
        let case = CmdCase {
            label: "stand-in".into(),
            files: vec![("in.json".into(), b"{}".to_vec())],
            args: vec!["-c".into(), script.into()],
            expect,
        };
        let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
        let ran = commands::run(sh, &case, dir.path(), limits).unwrap_or_else(|e| panic!("{e}"));
        commands::classify(&case, &ran)
    };
    let bad = || Expect::invalid(&["$.x"]);
    let cases = [
        ("test -f in.json", Expect::Valid, Class::Pass),
        ("exit 0", bad(), Class::AcceptedInvalid),
        ("echo 'rms NaN'", Expect::Unknown, Class::NonFiniteOutput),
        (
            "mkdir -p out/a && echo 1,inf > out/a/t.csv",
            Expect::Valid,
            Class::NonFiniteOutput,
        ),
        ("echo 'lda: f: $.x: bad' >&2; exit 2", bad(), Class::Pass),
        (
            "echo 'lda: 3 runs' >&2; echo 'lda: f: $.x: bad' >&2; exit 2",
            bad(),
            Class::Pass,
        ),
        (
            "echo 'lda: f: $.y: bad' >&2; exit 2",
            bad(),
            Class::UnclearError,
        ),
        (
            "echo 'lda: f: $.x: bad' >&2; exit 3",
            bad(),
            Class::UnclearError,
        ),
        (
            "printf 'error: $.x\n  more\n' >&2; exit 2",
            bad(),
            Class::UnclearError,
        ),
        (
            "echo 'lda: f: $.x: bad' >&2; exit 2",
            Expect::Valid,
            Class::RefusedValid,
        ),
        ("exit 101", Expect::Unknown, Class::Panic),
        ("exec sleep 5", Expect::Unknown, Class::Hang),
        ("kill -SEGV $$", Expect::Unknown, Class::Crash),
        (
            "echo 'memory allocation of 8 bytes failed' >&2; exit 134",
            bad(),
            Class::Allocation,
        ),
    ];
    for (script, expect, class) in cases {
        assert_eq!(classify(script, expect), class, "{script}");
    }
}

/// The long campaign of the command fuzzer (README: "Fuzzing"): `LDA_FUZZ_CMD_CASES`
/// cases (10 000) on `LDA_FUZZ_SEED`, `LDA_FUZZ_THREADS` at a time (2), reproducers of
/// every failure class saved under `LDA_FUZZ_OUT` (default `target/fuzz-commands`).
#[test]
#[ignore = "the long campaign, run on purpose (README: Fuzzing)"]
fn fuzz_commands_campaign() {
    let logs = cmd_inputs::Logs::new();
    let n: usize = env_number("LDA_FUZZ_CMD_CASES", 10_000);
    let seed = seed();
    let cases: Vec<CmdCase> = (0..n).map(|i| cmd_case(seed, i, &logs)).collect();
    let out = std::env::var_os("LDA_FUZZ_OUT")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| std::env::temp_dir().join("lda-fuzz-commands"));
    let failures = cmd_fuzz(&cases, env_number("LDA_FUZZ_THREADS", 2), Some(&out));
    eprintln!("reproducers in {}", out.display());
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

/// The reproducers of the command fuzzer's findings
/// (`tests/fuzz/corpus/commands/<class>--<name>.json`, the class it was found in) each pass.
#[test]
fn command_corpus_replays() {
    let root = corpus::dir("commands");
    let mut cases = Vec::new();
    for file in std::fs::read_dir(&root).into_iter().flatten().flatten() {
        cases.push(commands::load(&file.path()).unwrap_or_else(|e| panic!("{e}")));
    }
    assert!(!cases.is_empty(), "no reproducers in {}", root.display());
    let failures = cmd_fuzz(&cases, 2, None);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// A tool: writes valid logs of the command fuzzer's kind, 64 rows (a few kB) each, as the
/// seeds of the cargo-fuzz targets (`tests/fuzz/corpus/{csv,parquet,mcap}/valid.*`).
#[test]
#[ignore = "a tool: writes the seeds of the cargo-fuzz targets"]
fn write_log_seeds() {
    use lda_test_support::fuzz::cmd_logs;
    let rows = 64;
    for (ext, bytes) in [
        ("csv", cmd_logs::csv_rows(rows)),
        ("parquet", cmd_logs::parquet_rows(rows)),
        ("mcap", cmd_logs::mcap_rows(rows)),
    ] {
        let dir = corpus::dir(ext);
        std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{e}"));
        let path = dir.join(format!("valid.{ext}"));
        std::fs::write(&path, bytes).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    }
}
