//! The corpus in `tests/fuzz/corpus/{model,scenario,reference,expr}/`: seed files that the
//! fuzzer mutates and that every run replays. A file's name says what its reader must do
//! with it: `ok-…` accepted, `err-…` refused (`err-analysis-…`: a model the reader accepts
//! and `Analysis::of` refuses), `gate-<gate>…` refused once that gate of issue 12 is strict,
//! `slow-…` took longer than a second (through the reader or a model's analysis): replayed,
//! with any answer, by an ignored test only until the budgets, size limits and checks of
//! issue 12 land, and not mutated (see `mutation_seeds` in `tests/it/fuzz.rs`), so that
//! the CI slice stays fast; anything else is only run (no panic, no hang).

use crate::fuzz::case::{Case, Expect, Gate};
use crate::fuzz::grammar::Choices;
use crate::fuzz::mutate;
use serde_json::Value;
use std::path::PathBuf;

/// One corpus file.
#[derive(Debug, Clone)]
pub struct Seed {
    /// Its file name.
    pub name: String,
    /// Its bytes.
    pub bytes: Vec<u8>,
}

/// The corpus folder of `kind`.
pub fn dir(kind: &str) -> PathBuf {
    crate::workspace().join("tests/fuzz/corpus").join(kind)
}

/// Every file of the corpus of `kind`, by name.
pub fn load(kind: &str) -> Vec<Seed> {
    let dir = dir(kind);
    let entries = std::fs::read_dir(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    let mut seeds: Vec<Seed> = entries
        .filter_map(Result::ok)
        .filter(|e| e.path().is_file())
        .map(|e| Seed {
            name: e.file_name().to_string_lossy().into_owned(),
            bytes: std::fs::read(e.path()).unwrap_or_else(|err| panic!("{e:?}: {err}")),
        })
        .collect();
    seeds.sort_by(|a, b| a.name.cmp(&b.name));
    assert!(!seeds.is_empty(), "no seeds in {}", dir.display());
    seeds
}

/// What the reader must do with the seed named `name`.
pub fn expectation(name: &str) -> Expect {
    if name.starts_with("ok-") {
        return Expect::Valid;
    }
    if name.starts_with("err-analysis-") {
        return Expect::invalid_at_point(&[]);
    }
    if name.starts_with("err-") {
        return Expect::invalid(&[]);
    }
    let gated = |g: &&Gate| {
        let rest = name
            .strip_prefix("gate-")
            .and_then(|r| r.strip_prefix(g.name()));
        rest.is_some_and(|r| r.starts_with(['-', '.']))
    };
    match Gate::ALL.iter().find(gated) {
        Some(g) => Expect::gated(*g, &[]),
        None => Expect::Unknown,
    }
}

/// The seed as a replay case.
pub fn replay(seed: &Seed) -> Case {
    Case {
        label: format!("corpus {}", seed.name),
        bytes: seed.bytes.clone(),
        expect: expectation(&seed.name),
    }
}

/// A mutation of a random seed of `seeds`: the schema-free mutations of a valid (`ok-`) JSON
/// seed, byte flips of any seed.
pub fn mutated(c: &mut Choices, seeds: &[Seed]) -> Case {
    let seed = c.pick(seeds);
    let origin = format!("seed {}", seed.name);
    let text = String::from_utf8_lossy(&seed.bytes);
    let trimmed = text.trim_end().as_bytes();
    let doc: Option<Value> = serde_json::from_slice(trimmed).ok();
    let valid = seed.name.starts_with("ok-");
    match (valid, doc) {
        (true, Some(doc)) if c.chance(60) => mutate::any(c, &doc, &origin),
        (true, Some(_)) if c.chance(50) => mutate::truncated(c, trimmed, &origin),
        (true, Some(_)) if c.chance(50) => mutate::not_utf8(c, trimmed, &origin),
        _ => mutate::flipped(c, &seed.bytes, &origin),
    }
}
