//! Parquet tables, read ([`ParquetSource`]) and written ([`ParquetWriter`]) in constant memory.
//!
//! # Reading
//!
//! A column is named by its leaf path: a top-level column by its name, a column nested in
//! groups by its dotted path (`imu.accel.z`). The file is read row group by row group, and
//! every wanted column through parquet's typed column reader in batches of [`BATCH`] values;
//! the other columns are not decoded, and the reader holds one batch per wanted column.
//!
//! Values, by physical type (and logical or converted type):
//! - `DOUBLE` as is; `FLOAT` widened to `f64`;
//! - `INT32`, `INT64` as integers (unsigned ones as unsigned; large `INT64`s round to the
//!   nearest `f64`); a `DECIMAL` scaled by `10^-scale`;
//! - `TIMESTAMP` and `TIME` (`INT64`, or `INT32` for milliseconds) in **seconds**: for a
//!   value `v` in units `u` (10³, 10⁶ or 10⁹ per second),
//!   `v.div_euclid(u) as f64 + v.rem_euclid(u) as f64 / u as f64` (whole seconds exact);
//! - `BOOLEAN` as 0 or 1.
//!
//! Refused, at [`ParquetSource::open`]: a column that is not in the file
//! ([`SourceError::MissingColumn`], listing the file's columns), a column the file has twice
//! (its name is ambiguous), a repeated column (a list), other physical types (strings,
//! `INT96`, fixed-length byte arrays), integers typed `DATE` (days, not a number of seconds)
//! or of a logical type that is not a number (e.g. `UNKNOWN`), and a compression this build
//! does not decode (zstd needs the cargo feature `zstd`; LZO and Brotli are not read).
//! A null (an optional column's missing value) is a [`SourceError::Value`] at its row.
//!
//! Every call into the parquet crate runs in [`guarded`]: a corrupt file that makes it panic
//! is a [`SourceError::Format`] "not a valid Parquet file", as one it reports is.
//!
//! # Writing
//!
//! [`ParquetWriter`] writes columns of `f64` (`DOUBLE`, `REQUIRED`), snappy-compressed, in row
//! groups of [`ROW_GROUP`] rows: it buffers one row group at a time.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use parquet::basic::{Compression, ConvertedType, LogicalType, Repetition, TimeUnit, Type};
use parquet::column::reader::{ColumnReader, ColumnReaderImpl};
use parquet::data_type::{BoolType, DataType, DoubleType, FloatType, Int32Type, Int64Type};
use parquet::errors::ParquetError;
use parquet::file::properties::WriterProperties;
use parquet::file::reader::{FileReader, RowGroupReader};
use parquet::file::serialized_reader::SerializedFileReader;
use parquet::file::writer::SerializedFileWriter;
use parquet::schema::types::{ColumnDescriptor, SchemaDescriptor};

use super::source::{catch, guarded, listed, open_log, panicked, Source, SourceError};

/// The values read from a column at a time.
pub const BATCH: usize = 8192;

/// The rows of a row group written by [`ParquetWriter`].
pub const ROW_GROUP: usize = 65_536;

/// A Parquet file read row by row (see the [module docs](self)).
pub struct ParquetSource {
    path: PathBuf,
    columns: Vec<String>,
    file: SerializedFileReader<File>,
    leaves: Vec<Leaf>,
    /// The wanted columns' readers in the current row group (empty before the first).
    cursors: Vec<Cursor>,
    /// The next row group to open.
    next_group: usize,
    /// Rows left in the current row group.
    group_left: u64,
    row: u64,
    total: u64,
}

/// A wanted column: where it is in the file and how its values become `f64`.
#[derive(Debug, Clone, Copy)]
struct Leaf {
    index: usize,
    max_def: i16,
    convert: Convert,
}

/// How an integer becomes an `f64`.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Convert {
    Signed,
    Unsigned,
    /// Units per second (a TIMESTAMP or TIME).
    Time(i64),
    /// A DECIMAL: multiplied by this.
    Scale(f64),
}

impl Convert {
    fn int(self, v: i64) -> f64 {
        match self {
            Convert::Signed => v as f64,
            // An unsigned column stores its bits in the signed type of its width.
            Convert::Unsigned => v as u64 as f64,
            Convert::Time(units) => {
                v.div_euclid(units) as f64 + v.rem_euclid(units) as f64 / units as f64
            }
            Convert::Scale(s) => v as f64 * s,
        }
    }

    fn int32(self, v: i32) -> f64 {
        match self {
            Convert::Unsigned => f64::from(v as u32),
            _ => self.int(i64::from(v)),
        }
    }
}

/// The typed reader of one column in one row group, with its current batch.
struct Cursor {
    values: Values,
    def: Vec<i16>,
    /// Levels (rows) in the batch, and the next one.
    levels: usize,
    at: usize,
    /// The next non-null value of the batch.
    value_at: usize,
}

/// A typed column reader and its batch of values.
enum Values {
    F64(ColumnReaderImpl<DoubleType>, Vec<f64>),
    F32(ColumnReaderImpl<FloatType>, Vec<f32>),
    I32(ColumnReaderImpl<Int32Type>, Vec<i32>),
    I64(ColumnReaderImpl<Int64Type>, Vec<i64>),
    Bool(ColumnReaderImpl<BoolType>, Vec<bool>),
}

/// Why one value could not be read, before it is given its row and column.
enum CellError {
    Null,
    Parquet(ParquetError),
    /// The column chunk ends before its row group's rows.
    Short,
}

impl ParquetSource {
    /// Opens `path` for the columns `wanted` (in that order).
    ///
    /// # Errors
    /// The file cannot be read or is not Parquet, a column is missing, repeated, of a type that
    /// is not numeric, or compressed with a codec this build does not decode ([`SourceError`]).
    pub fn open(path: &Path, wanted: &[String]) -> Result<ParquetSource, SourceError> {
        let (file, _) = open_log(path)?;
        guarded(path, "Parquet", || {
            ParquetSource::read_footer(path, wanted, file)
        })
    }

    fn read_footer(
        path: &Path,
        wanted: &[String],
        file: File,
    ) -> Result<ParquetSource, SourceError> {
        let file = SerializedFileReader::new(file).map_err(|e| parquet_error(path, e))?;
        let schema = file.metadata().file_metadata().schema_descr_ptr();
        let leaves = wanted
            .iter()
            .map(|name| leaf(path, &schema, name))
            .collect::<Result<Vec<_>, _>>()?;
        check_compression(path, &file, wanted, &leaves)?;
        let total = u64::try_from(file.metadata().file_metadata().num_rows()).unwrap_or(0);
        Ok(ParquetSource {
            path: path.to_path_buf(),
            columns: wanted.to_vec(),
            file,
            leaves,
            cursors: Vec::new(),
            next_group: 0,
            group_left: 0,
            row: 0,
            total,
        })
    }

    /// Opens the next row group with rows; `false` after the last.
    fn open_group(&mut self) -> Result<bool, SourceError> {
        while self.next_group < self.file.num_row_groups() {
            let i = self.next_group;
            self.next_group += 1;
            let rows = self.file.metadata().row_group(i).num_rows();
            if rows <= 0 {
                continue;
            }
            let group = self
                .file
                .get_row_group(i)
                .map_err(|e| parquet_error(&self.path, e))?;
            self.cursors = self
                .leaves
                .iter()
                .map(|leaf| Cursor::new(group.as_ref(), leaf))
                .collect::<Result<_, _>>()
                .map_err(|e| parquet_error(&self.path, e))?;
            self.group_left = u64::try_from(rows).unwrap_or(0);
            return Ok(true);
        }
        Ok(false)
    }

    fn cell_error(&self, column: usize, error: CellError) -> SourceError {
        let name = &self.columns[column];
        match error {
            CellError::Null => SourceError::Value {
                path: self.path.clone(),
                row: self.row + 1,
                column: name.clone(),
                message: "missing (null)".into(),
            },
            CellError::Parquet(e) => SourceError::Format {
                path: self.path.clone(),
                message: format!("column `{name}`, row {}: {e}", self.row + 1),
            },
            CellError::Short => SourceError::Format {
                path: self.path.clone(),
                message: format!(
                    "column `{name}` ends at row {} before the end of its row group",
                    self.row + 1
                ),
            },
        }
    }
}

impl Source for ParquetSource {
    fn columns(&self) -> &[String] {
        &self.columns
    }

    fn next_row(&mut self, row: &mut [f64]) -> Result<bool, SourceError> {
        catch(|| self.read_row(row))
            .unwrap_or_else(|why| Err(panicked(&self.path, "Parquet", &why)))
    }

    fn row(&self) -> u64 {
        self.row
    }

    fn fraction(&self) -> Option<f64> {
        if self.total == 0 {
            return Some(1.0);
        }
        Some(self.row as f64 / self.total as f64)
    }
}

impl ParquetSource {
    fn read_row(&mut self, row: &mut [f64]) -> Result<bool, SourceError> {
        if self.group_left == 0 && !self.open_group()? {
            return Ok(false);
        }
        for i in 0..self.cursors.len() {
            let Leaf {
                max_def, convert, ..
            } = self.leaves[i];
            let value = self.cursors[i]
                .next(max_def, convert)
                .map_err(|e| self.cell_error(i, e))?;
            if let Some(slot) = row.get_mut(i) {
                *slot = value;
            }
        }
        self.group_left -= 1;
        self.row += 1;
        Ok(true)
    }
}

impl Cursor {
    fn new(group: &dyn RowGroupReader, leaf: &Leaf) -> Result<Cursor, ParquetError> {
        let values = match group.get_column_reader(leaf.index)? {
            ColumnReader::DoubleColumnReader(r) => Values::F64(r, Vec::new()),
            ColumnReader::FloatColumnReader(r) => Values::F32(r, Vec::new()),
            ColumnReader::Int32ColumnReader(r) => Values::I32(r, Vec::new()),
            ColumnReader::Int64ColumnReader(r) => Values::I64(r, Vec::new()),
            ColumnReader::BoolColumnReader(r) => Values::Bool(r, Vec::new()),
            // Refused at open, from the schema.
            _ => return Err(ParquetError::General("not a numeric column".into())),
        };
        Ok(Cursor {
            values,
            def: Vec::with_capacity(if leaf.max_def > 0 { BATCH } else { 0 }),
            levels: 0,
            at: 0,
            value_at: 0,
        })
    }

    /// The next row's value.
    fn next(&mut self, max_def: i16, convert: Convert) -> Result<f64, CellError> {
        if self.at == self.levels {
            self.refill(max_def)?;
        }
        let at = self.at;
        self.at += 1;
        if max_def > 0 && self.def.get(at).is_none_or(|&d| d < max_def) {
            return Err(CellError::Null);
        }
        let v = self.value_at;
        self.value_at += 1;
        let value = match &self.values {
            Values::F64(_, b) => b.get(v).copied(),
            Values::F32(_, b) => b.get(v).map(|&x| f64::from(x)),
            Values::I32(_, b) => b.get(v).map(|&x| convert.int32(x)),
            Values::I64(_, b) => b.get(v).map(|&x| convert.int(x)),
            Values::Bool(_, b) => b.get(v).map(|&x| f64::from(u8::from(x))),
        };
        value.ok_or(CellError::Short)
    }

    /// Reads the next batch (the buffers keep their capacity: [`BATCH`] values).
    fn refill(&mut self, max_def: i16) -> Result<(), CellError> {
        self.def.clear();
        let def = (max_def > 0).then_some(&mut self.def);
        let (records, _, levels) = match &mut self.values {
            Values::F64(r, b) => batch(r, def, b),
            Values::F32(r, b) => batch(r, def, b),
            Values::I32(r, b) => batch(r, def, b),
            Values::I64(r, b) => batch(r, def, b),
            Values::Bool(r, b) => batch(r, def, b),
        }
        .map_err(CellError::Parquet)?;
        if records == 0 {
            return Err(CellError::Short);
        }
        self.levels = levels;
        self.at = 0;
        self.value_at = 0;
        Ok(())
    }
}

/// Reads up to [`BATCH`] rows of a flat column into `values` (cleared first).
fn batch<T: DataType>(
    reader: &mut ColumnReaderImpl<T>,
    def: Option<&mut Vec<i16>>,
    values: &mut Vec<T::T>,
) -> Result<(usize, usize, usize), ParquetError> {
    values.clear();
    reader.read_records(BATCH, def, None, values)
}

/// The wanted column `name` of `schema`, checked readable.
fn leaf(path: &Path, schema: &SchemaDescriptor, name: &str) -> Result<Leaf, SourceError> {
    let format = |message| SourceError::Format {
        path: path.to_path_buf(),
        message,
    };
    let mut found = schema
        .columns()
        .iter()
        .enumerate()
        .filter(|(_, c)| c.path().string() == name);
    let (first, second) = (found.next(), found.next());
    if second.is_some() {
        return Err(format(format!(
            "the file has the column `{name}` twice: which one is meant is ambiguous"
        )));
    }
    let Some((index, column)) = first else {
        let names: Vec<String> = schema.columns().iter().map(|c| c.path().string()).collect();
        return Err(SourceError::MissingColumn {
            path: path.to_path_buf(),
            column: name.to_owned(),
            available: listed(names.iter().map(String::as_str)),
        });
    };
    if column.max_rep_level() > 0 {
        return Err(format(format!(
            "column `{name}` is repeated (a list): only flat columns (one value per row) are read"
        )));
    }
    let physical = column.physical_type();
    if !matches!(
        physical,
        Type::DOUBLE | Type::FLOAT | Type::INT32 | Type::INT64 | Type::BOOLEAN
    ) {
        return Err(format(format!(
            "column `{name}` is {physical}: only DOUBLE, FLOAT, INT32, INT64 and BOOLEAN columns are read"
        )));
    }
    if let Some(kind) = not_a_number(column) {
        return Err(format(format!(
            "column `{name}` is {physical} typed {kind}, which is not a number of seconds or \
             units: only numbers, TIMESTAMP and TIME columns are read"
        )));
    }
    Ok(Leaf {
        index,
        max_def: column.max_def_level(),
        convert: conversion(column),
    })
}

/// The logical (or converted) type of a numeric column that does not hold a number
/// (`DATE`: days; `UNKNOWN`: always null; `INTERVAL`), if it is one.
fn not_a_number(column: &ColumnDescriptor) -> Option<String> {
    match column.logical_type_ref() {
        Some(
            LogicalType::Integer(_)
            | LogicalType::Decimal(_)
            | LogicalType::Timestamp(_)
            | LogicalType::Time(_),
        )
        | None => {}
        Some(other) => return Some(format!("{other:?}").to_uppercase()),
    }
    match column.converted_type() {
        ConvertedType::DATE | ConvertedType::INTERVAL => Some(column.converted_type().to_string()),
        _ => None,
    }
}

/// How the integers of `column` become numbers, from its logical (or else converted) type.
fn conversion(column: &ColumnDescriptor) -> Convert {
    let units = |unit: &TimeUnit| match unit {
        TimeUnit::MILLIS => 1_000,
        TimeUnit::MICROS => 1_000_000,
        TimeUnit::NANOS => 1_000_000_000,
    };
    let scale = |s: i32| Convert::Scale(10f64.powi(-s));
    match column.logical_type_ref() {
        Some(LogicalType::Timestamp(t)) => return Convert::Time(units(&t.unit)),
        Some(LogicalType::Time(t)) => return Convert::Time(units(&t.unit)),
        Some(LogicalType::Integer(i)) if !i.is_signed => return Convert::Unsigned,
        Some(LogicalType::Decimal(d)) => return scale(d.scale),
        _ => {}
    }
    match column.converted_type() {
        ConvertedType::TIMESTAMP_MILLIS | ConvertedType::TIME_MILLIS => Convert::Time(1_000),
        ConvertedType::TIMESTAMP_MICROS | ConvertedType::TIME_MICROS => Convert::Time(1_000_000),
        ConvertedType::UINT_8
        | ConvertedType::UINT_16
        | ConvertedType::UINT_32
        | ConvertedType::UINT_64 => Convert::Unsigned,
        ConvertedType::DECIMAL => scale(column.type_scale()),
        _ => Convert::Signed,
    }
}

/// Refuses, before reading anything, a wanted column compressed with a codec this build
/// does not decode (parquet would only say so at its first page).
fn check_compression(
    path: &Path,
    file: &SerializedFileReader<File>,
    wanted: &[String],
    leaves: &[Leaf],
) -> Result<(), SourceError> {
    for group in file.metadata().row_groups() {
        for (name, leaf) in wanted.iter().zip(leaves) {
            let codec = group.column(leaf.index).compression();
            let hint = match codec {
                Compression::ZSTD(_) if !cfg!(feature = "zstd") => {
                    "this build does not decode zstd: build with `--features zstd`"
                }
                Compression::LZO | Compression::BROTLI(_) => "this codec is not read",
                _ => continue,
            };
            return Err(SourceError::Format {
                path: path.to_path_buf(),
                message: format!("column `{name}` is compressed with {codec}: {hint}"),
            });
        }
    }
    Ok(())
}

fn parquet_error(path: &Path, e: ParquetError) -> SourceError {
    SourceError::Format {
        path: path.to_path_buf(),
        message: format!("not a readable Parquet file: {e}"),
    }
}

/// Writes a Parquet table of `f64` columns (see the [module docs](self)). Call
/// [`ParquetWriter::finish`]: a writer dropped before leaves an incomplete file.
pub struct ParquetWriter {
    path: PathBuf,
    writer: SerializedFileWriter<File>,
    /// One row group's values, column by column.
    buffers: Vec<Vec<f64>>,
    rows: usize,
}

impl ParquetWriter {
    /// Creates (or truncates) `path` for the columns `columns`.
    ///
    /// # Errors
    /// The file cannot be created, or the column names make no Parquet schema (e.g. none).
    pub fn create(path: &Path, columns: &[String]) -> std::io::Result<ParquetWriter> {
        let err = |e| io_error(path, e);
        let fields = columns
            .iter()
            .map(|name| {
                parquet::schema::types::Type::primitive_type_builder(name, Type::DOUBLE)
                    .with_repetition(Repetition::REQUIRED)
                    .build()
                    .map(Arc::new)
            })
            .collect::<Result<Vec<_>, _>>()
            .map_err(err)?;
        let schema = parquet::schema::types::Type::group_type_builder("schema")
            .with_fields(fields)
            .build()
            .map_err(err)?;
        let props = WriterProperties::builder()
            .set_compression(Compression::SNAPPY)
            .build();
        let file = File::create(path)?;
        let writer =
            SerializedFileWriter::new(file, Arc::new(schema), Arc::new(props)).map_err(err)?;
        Ok(ParquetWriter {
            path: path.to_path_buf(),
            writer,
            buffers: columns
                .iter()
                .map(|_| Vec::with_capacity(ROW_GROUP))
                .collect(),
            rows: 0,
        })
    }

    /// Appends a row (one value per column).
    ///
    /// # Errors
    /// `row` has the wrong length, or a full row group cannot be written.
    pub fn write_row(&mut self, row: &[f64]) -> std::io::Result<()> {
        if row.len() != self.buffers.len() {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!(
                    "{}: a row of {} values for {} columns",
                    self.path.display(),
                    row.len(),
                    self.buffers.len()
                ),
            ));
        }
        for (buffer, &value) in self.buffers.iter_mut().zip(row) {
            buffer.push(value);
        }
        self.rows += 1;
        if self.rows == ROW_GROUP {
            self.flush_group()?;
        }
        Ok(())
    }

    /// Writes the last row group and the footer.
    ///
    /// # Errors
    /// The file cannot be written.
    pub fn finish(mut self) -> std::io::Result<()> {
        if self.rows > 0 {
            self.flush_group()?;
        }
        self.writer
            .close()
            .map(|_| ())
            .map_err(|e| io_error(&self.path, e))
    }

    /// Writes the buffered rows as a row group.
    fn flush_group(&mut self) -> std::io::Result<()> {
        let path = self.path.clone();
        let err = |e| io_error(&path, e);
        let mut group = self.writer.next_row_group().map_err(err)?;
        for buffer in &mut self.buffers {
            let mut column = group
                .next_column()
                .map_err(err)?
                .ok_or_else(|| err(ParquetError::General("fewer columns than buffers".into())))?;
            column
                .typed::<DoubleType>()
                .write_batch(buffer, None, None)
                .map_err(err)?;
            column.close().map_err(err)?;
            buffer.clear();
        }
        group.close().map_err(err)?;
        self.rows = 0;
        Ok(())
    }
}

fn io_error(path: &Path, e: ParquetError) -> std::io::Error {
    std::io::Error::other(format!("{}: writing Parquet: {e}", path.display()))
}
