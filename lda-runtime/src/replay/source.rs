//! Recorded logs as tables: a [`Source`] yields, row by row, the numeric values of the
//! columns a mapping asks for, whatever the file's format (CSV, Parquet, MCAP). Only the
//! asked columns are decoded, and a reader holds one row (or one bounded batch) at a time,
//! so that a log of any length replays in constant memory.

use std::path::{Path, PathBuf};

/// Why a log could not be read. Every variant names the file; those about one value name
/// its row (1-based, counted without the header) and column.
#[derive(Debug, thiserror::Error)]
pub enum SourceError {
    /// The file cannot be opened or read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// The file is not of its format (a malformed CSV, Parquet or MCAP file).
    #[error("{path}: {message}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A column the mapping names is not in the file.
    #[error("{path}: no column `{column}` (the file has: {available})")]
    MissingColumn {
        /// The file.
        path: PathBuf,
        /// The column asked for.
        column: String,
        /// The columns the file has, comma-separated (the first ones, where there are many).
        available: String,
    },
    /// A value is not a number (or is missing: a null, an empty field).
    #[error("{path}: row {row}, column `{column}`: {message}")]
    Value {
        /// The file.
        path: PathBuf,
        /// 1-based row (for MCAP: the 1-based message of the clock topic).
        row: u64,
        /// The column.
        column: String,
        /// What is wrong (e.g. "`abc` is not a number", "missing").
        message: String,
    },
    /// The file's extension names no format this build reads.
    #[error("{path}: {message}")]
    Unsupported {
        /// The file.
        path: PathBuf,
        /// Which formats there are, and which cargo feature enables a missing one.
        message: String,
    },
}

/// A table of numeric columns read row by row.
pub trait Source: Send {
    /// The columns of each row, in the order they were asked for.
    fn columns(&self) -> &[String];
    /// Fill `row` (one value per column) with the next row; `Ok(false)` after the last.
    ///
    /// # Errors
    /// The file cannot be read, or a value is not a number ([`SourceError`]).
    fn next_row(&mut self, row: &mut [f64]) -> Result<bool, SourceError>;
    /// The 1-based number of the row last read (0 before the first).
    fn row(&self) -> u64;
    /// The fraction of the file read so far, where the reader knows it (for progress).
    fn fraction(&self) -> Option<f64>;
}

/// The formats of recorded logs, by file extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// `.csv` (a header row, then one row per sample).
    Csv,
    /// `.parquet` (feature `parquet`).
    Parquet,
    /// `.mcap` (feature `mcap`).
    Mcap,
}

impl Format {
    /// The format of `path`, from its extension.
    ///
    /// # Errors
    /// The extension is none of `csv`, `parquet`, `mcap`.
    pub fn of(path: &Path) -> Result<Format, SourceError> {
        let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
        match ext.to_ascii_lowercase().as_str() {
            "csv" => Ok(Format::Csv),
            "parquet" | "pq" => Ok(Format::Parquet),
            "mcap" => Ok(Format::Mcap),
            _ => Err(SourceError::Unsupported {
                path: path.to_path_buf(),
                message: format!(
                    "cannot tell the format from the extension `{ext}`: logs are .csv, .parquet or .mcap"
                ),
            }),
        }
    }
}

/// The columns listed for an error message: the first 20 of `names`, comma-separated.
pub fn listed<'a>(names: impl IntoIterator<Item = &'a str>) -> String {
    let all: Vec<&str> = names.into_iter().collect();
    let mut text = all.iter().take(20).copied().collect::<Vec<_>>().join(", ");
    if all.len() > 20 {
        text.push_str(&format!(", … ({} in all)", all.len()));
    }
    text
}
