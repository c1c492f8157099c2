//! Recorded logs as tables: a [`Source`] yields, row by row, the numeric values of the
//! columns a mapping asks for, whatever the file's format (CSV, Parquet, MCAP). Only the
//! asked columns are decoded, and a reader holds one row (or one bounded batch) at a time,
//! so that a log of any length replays in constant memory.
//!
//! Every reader opens its log with [`open_log`] (regular files only, refused from their
//! metadata before opening: a FIFO would block, `/dev/zero` would never end) and calls the
//! foreign decoders (csv, parquet, mcap) through [`guarded`], which turns a panic inside them
//! into a [`SourceError::Format`] naming the file.

use std::cell::Cell;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::Once;

use lda_synth::InputErrorKind;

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
    /// The path is not a regular file (a directory, a FIFO, a device).
    #[error("{path}: cannot read {what}: a log must be a regular file")]
    NotRegular {
        /// The file.
        path: PathBuf,
        /// What it is, in words (e.g. "a FIFO (named pipe)").
        what: &'static str,
    },
    /// The log has no row with the wanted columns.
    #[error("{path}: no samples: the log has no row with the columns the mapping reads")]
    NoSamples {
        /// The file.
        path: PathBuf,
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

/// Opens the log `path`, a regular file (after following links), with its length in bytes;
/// the rule of [`lda_synth::input::open_regular`].
///
/// # Errors
/// [`SourceError::NotRegular`], or [`SourceError::Io`] when it cannot be opened.
pub fn open_log(path: &Path) -> Result<(std::fs::File, u64), SourceError> {
    lda_synth::input::open_regular(path).map_err(|e| match e.kind {
        InputErrorKind::NotRegular(what) => SourceError::NotRegular {
            path: path.to_path_buf(),
            what,
        },
        kind => SourceError::Io {
            path: path.to_path_buf(),
            source: std::io::Error::other(kind.to_string()),
        },
    })
}

// How many [`guarded`] calls this thread is in (their panics are not printed).
thread_local!(static GUARDED_CALLS: Cell<u32> = const { Cell::new(0) });

/// Runs `f`, a call into the decoder of `format` (e.g. "Parquet"), turning a panic inside it
/// into [`SourceError::Format`] "not a valid {format} file" naming `path`: the decoders are
/// foreign code, and a corrupt file must be an input error, never a crash. The panic's
/// message is not printed (the error carries it).
///
/// # Errors
/// Those of `f`, and the panic as [`SourceError::Format`].
pub fn guarded<T>(
    path: &Path,
    format: &str,
    f: impl FnOnce() -> Result<T, SourceError>,
) -> Result<T, SourceError> {
    catch(f).unwrap_or_else(|why| Err(panicked(path, format, &why)))
}

/// Runs `f`, catching a panic (not printed): its message.
///
/// # Errors
/// The panic's message.
pub fn catch<R>(f: impl FnOnce() -> R) -> Result<R, String> {
    quiet_guarded_panics();
    GUARDED_CALLS.with(|g| g.set(g.get() + 1));
    let result = catch_unwind(AssertUnwindSafe(f));
    GUARDED_CALLS.with(|g| g.set(g.get().saturating_sub(1)));
    result.map_err(|payload| {
        payload
            .downcast_ref::<&str>()
            .map(|s| (*s).to_owned())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "a panic".to_owned())
    })
}

/// The error of a decoder of `format` that panicked with `why` on `path`.
pub fn panicked(path: &Path, format: &str, why: &str) -> SourceError {
    SourceError::Format {
        path: path.to_path_buf(),
        message: format!("not a valid {format} file: its decoder failed ({why})"),
    }
}

/// Installs (once) a panic hook that stays silent inside [`guarded`] and otherwise does what
/// the hook before it did.
fn quiet_guarded_panics() {
    static QUIET_HOOK: Once = Once::new();
    QUIET_HOOK.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if GUARDED_CALLS.try_with(Cell::get).unwrap_or(0) == 0 {
                previous(info);
            }
        }));
    });
}

/// A source that refuses a log without samples: its first row missing is
/// [`SourceError::NoSamples`] (a replay of nothing would report zero metrics as if fine).
pub struct NotEmpty {
    path: PathBuf,
    inner: Box<dyn Source>,
}

impl NotEmpty {
    /// `inner`, the reader of `path`.
    pub fn new(path: &Path, inner: Box<dyn Source>) -> NotEmpty {
        NotEmpty {
            path: path.to_path_buf(),
            inner,
        }
    }
}

impl Source for NotEmpty {
    fn columns(&self) -> &[String] {
        self.inner.columns()
    }

    fn next_row(&mut self, row: &mut [f64]) -> Result<bool, SourceError> {
        let first = self.inner.row() == 0;
        let more = self.inner.next_row(row)?;
        if !more && first {
            return Err(SourceError::NoSamples {
                path: self.path.clone(),
            });
        }
        Ok(more)
    }

    fn row(&self) -> u64 {
        self.inner.row()
    }

    fn fraction(&self) -> Option<f64> {
        self.inner.fraction()
    }
}
