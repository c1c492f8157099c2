//! Write a random sparse model file (`lda_test_support::sparse`) for timing the CLI.
//!
//! `cargo run --release --example sparse_model -- N FILE [SEED] [numeric|symbolic|chain:L]`,
//! e.g. `cargo run --release --example sparse_model -- 30 /tmp/sparse30.json` and then
//! `time target/release/lda derive /tmp/sparse30.json`; `chain:L` (numeric) adds a fault at
//! the far end of a path of L states into the measured x6 (`chain` alone: L = 40).

use lda_test_support::sparse;
use std::process::ExitCode;

/// The path length of the kind `chain`.
const DEFAULT_CHAIN: usize = 40;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (Some(n), Some(file)) = (args.first(), args.get(1)) else {
        eprintln!("usage: sparse_model N FILE [SEED] [numeric|symbolic|chain:L]");
        return ExitCode::from(2);
    };
    let Ok(n) = n.parse::<usize>() else {
        eprintln!("N must be a whole number, not `{n}`");
        return ExitCode::from(2);
    };
    if n <= sparse::CORE + 1 {
        eprintln!("N must be more than {}", sparse::CORE + 1);
        return ExitCode::from(2);
    }
    let seed = match args.get(2).map(|s| s.parse::<u64>()) {
        None => 1,
        Some(Ok(s)) => s,
        Some(Err(_)) => {
            eprintln!("SEED must be a whole number");
            return ExitCode::from(2);
        }
    };
    let kind = match args.get(3).map(String::as_str) {
        None | Some("symbolic") => sparse::Kind::Symbolic,
        Some("numeric") => sparse::Kind::Numeric,
        Some("chain") => sparse::Kind::Chain(DEFAULT_CHAIN),
        Some(other) => match other.strip_prefix("chain:").map(str::parse::<usize>) {
            Some(Ok(len)) if len >= 1 => sparse::Kind::Chain(len),
            _ => {
                eprintln!("the kind is `numeric`, `symbolic` or `chain:L` (L ≥ 1), not `{other}`");
                return ExitCode::from(2);
            }
        },
    };
    if n <= sparse::CORE + kind.chain() + 1 {
        eprintln!(
            "N must be more than {} for a path of {}",
            sparse::CORE + kind.chain() + 1,
            kind.chain()
        );
        return ExitCode::from(2);
    }
    match std::fs::write(file, sparse::sparse_model(n, seed, kind)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{file}: {e}");
            ExitCode::FAILURE
        }
    }
}
