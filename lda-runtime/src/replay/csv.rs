//! CSV logs: a header row of column names, then one row per sample; only the asked columns
//! are parsed, a record at a time. Fields are decimal numbers (`1.5`, `-2e-3`, `nan`, `inf`);
//! an empty field is a missing value, and a field that is not UTF-8 an error, both naming
//! its row and column. A header naming a wanted column twice is refused.

use super::source::{guarded, listed, open_log, Source, SourceError};
use std::fs::File;
use std::path::{Path, PathBuf};

/// A CSV log read row by row.
pub struct CsvSource {
    path: PathBuf,
    reader: csv::Reader<File>,
    record: csv::ByteRecord,
    columns: Vec<String>,
    /// Field index of each asked column.
    fields: Vec<usize>,
    row: u64,
    size: u64,
}

impl CsvSource {
    /// Open `path` and find the `wanted` columns in its header.
    ///
    /// # Errors
    /// The file cannot be read, has no header, lacks a wanted column or has it twice.
    pub fn open(path: &Path, wanted: &[String]) -> Result<CsvSource, SourceError> {
        let (file, size) = open_log(path)?;
        guarded(path, "CSV", || {
            CsvSource::with_header(path, wanted, file, size)
        })
    }

    fn with_header(
        path: &Path,
        wanted: &[String],
        file: File,
        size: u64,
    ) -> Result<CsvSource, SourceError> {
        let mut reader = csv::ReaderBuilder::new()
            .buffer_capacity(1 << 20)
            .from_reader(file);
        let header = reader
            .headers()
            .map_err(|e| format_error(path, &e))?
            .clone();
        let names: Vec<&str> = header.iter().map(str::trim).collect();
        let fields = wanted
            .iter()
            .map(|w| field(path, &names, w))
            .collect::<Result<_, _>>()?;
        Ok(CsvSource {
            path: path.to_path_buf(),
            reader,
            record: csv::ByteRecord::new(),
            columns: wanted.to_vec(),
            fields,
            row: 0,
            size,
        })
    }

    fn value(&self, i: usize) -> Result<f64, SourceError> {
        let bytes = self.record.get(self.fields[i]).unwrap_or_default();
        let bad = |message: String| SourceError::Value {
            path: self.path.clone(),
            row: self.row,
            column: self.columns[i].clone(),
            message,
        };
        let text = std::str::from_utf8(bytes)
            .map_err(|e| {
                bad(format!(
                    "not UTF-8 (invalid byte at offset {} of the field)",
                    e.valid_up_to()
                ))
            })?
            .trim();
        if text.is_empty() {
            return Err(bad("missing (an empty field)".into()));
        }
        text.parse::<f64>()
            .map_err(|_| bad(format!("`{}` is not a number", text.escape_debug())))
    }
}

fn format_error(path: &Path, e: &csv::Error) -> SourceError {
    SourceError::Format {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// The field of column `wanted` in the header `names`.
fn field(path: &Path, names: &[&str], wanted: &str) -> Result<usize, SourceError> {
    let mut at = names.iter().enumerate().filter(|(_, n)| **n == wanted);
    match (at.next(), at.next()) {
        (Some((i, _)), None) => Ok(i),
        (Some(_), Some(_)) => Err(SourceError::Format {
            path: path.to_path_buf(),
            message: format!("the header names the column `{wanted}` twice"),
        }),
        (None, _) => Err(SourceError::MissingColumn {
            path: path.to_path_buf(),
            column: wanted.to_string(),
            available: listed(names.iter().copied()),
        }),
    }
}

impl Source for CsvSource {
    fn columns(&self) -> &[String] {
        &self.columns
    }

    fn next_row(&mut self, row: &mut [f64]) -> Result<bool, SourceError> {
        let (reader, record) = (&mut self.reader, &mut self.record);
        let more = guarded(&self.path, "CSV", || {
            reader
                .read_byte_record(record)
                .map_err(|e| format_error(&self.path, &e))
        })?;
        if !more {
            return Ok(false);
        }
        self.row += 1;
        for (i, v) in row.iter_mut().enumerate() {
            *v = self.value(i)?;
        }
        Ok(true)
    }

    fn row(&self) -> u64 {
        self.row
    }

    fn fraction(&self) -> Option<f64> {
        let read = self.reader.position().byte();
        // At most 1: the file may grow while it is read.
        (self.size > 0).then(|| (read as f64 / self.size as f64).min(1.0))
    }
}
