//! Write a servo log of any length for timing `lda replay` (`lda_test_support::logs`: the
//! columns of `models/mappings/servo-columns.json` at 20 kHz, in constant memory).
//!
//! `cargo run --release --example long_log -- N PATH [--format csv|parquet]`, e.g.
//! `cargo run --release --example long_log -- 10000000 /tmp/long.csv` and then
//! `target/release/lda replay models/servo.json /tmp/long.csv --map
//! models/mappings/servo-columns.json --out /tmp/long-out --no-figures`.

use lda_test_support::logs::{write_csv, write_parquet};
use std::path::Path;
use std::process::ExitCode;

fn usage(message: &str) -> ExitCode {
    eprintln!("long_log: {message}\nusage: long_log N PATH [--format csv|parquet]");
    ExitCode::from(2)
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut format = None;
    let mut positional = Vec::new();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--format" => match it.next().map(String::as_str) {
                Some(f @ ("csv" | "parquet")) => format = Some(f),
                Some(f) => return usage(&format!("the format is csv or parquet, not `{f}`")),
                None => return usage("--format needs a value"),
            },
            _ if a.starts_with("--") => return usage(&format!("unknown option `{a}`")),
            _ => positional.push(a),
        }
    }
    let [n, path] = positional[..] else {
        return usage("N and PATH are required (and nothing else)");
    };
    let Ok(n) = n.parse::<u64>() else {
        return usage(&format!("N must be a whole number, not `{n}`"));
    };
    let path = Path::new(path);
    // The format defaults to the extension's, as `lda replay` reads it.
    let parquet = match format {
        Some(f) => f == "parquet",
        None => path.extension().is_some_and(|e| e == "parquet"),
    };
    let written = if parquet {
        write_parquet(path, n)
    } else {
        write_csv(path, n)
    };
    match written {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("long_log: {}: {e}", path.display());
            ExitCode::FAILURE
        }
    }
}
