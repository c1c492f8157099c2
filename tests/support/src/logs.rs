//! A servo log of any length, as a robot would record it: the columns of
//! `models/mappings/servo-columns.json` (t, a_g, a_m_dot, I, u, q1, q1_dot, q3, q3_dot) at
//! 20 kHz (t = k/20000 s), from the smooth trajectory with speed reversals of
//! [`crate::trajectory`]. Rows are written as they are computed: memory is constant (one row,
//! or for Parquet one row group), whatever the length.
//!
//! CSV numbers are the shortest decimals that read back to the same `f64` (`{:?}`); Parquet
//! is written by `lda_runtime::replay::parquet::ParquetWriter` (DOUBLE columns, snappy).

use lda_runtime::replay::parquet::ParquetWriter;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

/// The log's columns, in order (those servo-columns.json reads).
pub const COLUMNS: [&str; 9] = [
    "t", "a_g", "a_m_dot", "I", "u", "q1", "q1_dot", "q3", "q3_dot",
];

/// Sample rate (Hz).
pub const RATE: f64 = 20_000.0;

/// Row `k` of the log: the values of [`COLUMNS`] at t = k/[`RATE`].
pub fn row(k: u64) -> [f64; 9] {
    let t = k as f64 / RATE;
    let (y, u, rho) = crate::trajectory::sample(t);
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
