//! Write a servo log of any length for timing `lda replay`: the columns of
//! `models/mappings/servo-columns.json` (t, a_g, a_m_dot, I, u, q1, q1_dot, q3, q3_dot), at
//! 20 kHz (t = k/20000 s), from the smooth trajectory with speed reversals of
//! `tests/common/trajectory.rs`. Rows are written as they are computed: memory is constant
//! (one row, or for Parquet one row group), whatever N.
//!
//! `cargo run --release --example long_log -- N PATH [--format csv|parquet]`, e.g.
//! `cargo run --release --example long_log -- 10000000 /tmp/long.csv` and then
//! `target/release/lda replay models/servo.json /tmp/long.csv --map
//! models/mappings/servo-columns.json --out /tmp/long-out --no-figures`.
//!
//! CSV numbers are the shortest decimals that read back to the same `f64` (`{:?}`); Parquet
//! is written by `lda_runtime::replay::parquet::ParquetWriter` (DOUBLE columns, snappy).

#[path = "../common/trajectory.rs"]
mod trajectory;

use lda_runtime::replay::parquet::ParquetWriter;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;
use std::process::ExitCode;

/// The log's columns, in order (those servo-columns.json reads).
pub const COLUMNS: [&str; 9] = [
    "t", "a_g", "a_m_dot", "I", "u", "q1", "q1_dot", "q3", "q3_dot",
];

/// Sample rate (Hz).
pub const RATE: f64 = 20_000.0;

/// Row `k` of the log: the values of [`COLUMNS`] at t = k/[`RATE`].
pub fn row(k: u64) -> [f64; 9] {
    let t = k as f64 / RATE;
    let (y, u, rho) = trajectory::sample(t);
    [t, y[0], y[1], y[2], u[0], rho[0], rho[1], rho[2], rho[3]]
}

/// Write the `n` rows as CSV to `path`.
pub fn write_csv(path: &Path, n: u64) -> std::io::Result<()> {
    let mut w = BufWriter::with_capacity(1 << 20, File::create(path)?);
    writeln!(w, "{}", COLUMNS.join(","))?;
    for k in 0..n {
        let r = row(k);
        write!(w, "{:?}", r[0])?;
        for v in &r[1..] {
            write!(w, ",{v:?}")?;
        }
        writeln!(w)?;
    }
    w.into_inner().map_err(|e| e.into_error())?;
    Ok(())
}

/// Write the `n` rows as Parquet to `path`.
pub fn write_parquet(path: &Path, n: u64) -> std::io::Result<()> {
    let columns: Vec<String> = COLUMNS.iter().map(|c| c.to_string()).collect();
    let mut w = ParquetWriter::create(path, &columns)?;
    for k in 0..n {
        w.write_row(&row(k))?;
    }
    w.finish()
}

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
