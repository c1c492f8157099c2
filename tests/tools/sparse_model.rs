//! Write a random sparse model file (`lda_test_support::sparse`) for timing the CLI.
//!
//! `cargo run --release --example sparse_model -- N FILE [SEED] [numeric|symbolic]`, e.g.
//! `cargo run --release --example sparse_model -- 30 /tmp/sparse30.json` and then
//! `time target/release/lda derive /tmp/sparse30.json`.

use lda_test_support::sparse;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (Some(n), Some(file)) = (args.first(), args.get(1)) else {
        eprintln!("usage: sparse_model N FILE [SEED] [numeric|symbolic]");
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
        Some(other) => {
            eprintln!("the kind is `numeric` or `symbolic`, not `{other}`");
            return ExitCode::from(2);
        }
    };
    match std::fs::write(file, sparse::sparse_model(n, seed, kind)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{file}: {e}");
            ExitCode::FAILURE
        }
    }
}
