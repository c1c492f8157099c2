//! The estimates of a replay as a file, a row per sample: CSV (the numbers as the shortest
//! decimals that read back to the same `f64`, flags as 1/0, as in `trace.csv`) or Parquet
//! (DOUBLE columns; feature `parquet`).

use std::io::Write;
use std::path::{Path, PathBuf};

/// The file formats of the estimates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SinkFormat {
    /// `estimates.csv`.
    #[default]
    Csv,
    /// `estimates.parquet`.
    Parquet,
}

impl SinkFormat {
    /// The file name in a replay's folder.
    pub fn file_name(self) -> &'static str {
        match self {
            SinkFormat::Csv => "estimates.csv",
            SinkFormat::Parquet => "estimates.parquet",
        }
    }
}

/// A column of the estimates file: its name and whether it is a flag (1/0).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Column {
    /// Name.
    pub name: String,
    /// A flag (written as 1/0 in CSV).
    pub flag: bool,
}

enum Inner {
    Csv {
        w: std::io::BufWriter<std::fs::File>,
        line: String,
    },
    #[cfg(feature = "parquet")]
    Parquet(Box<super::parquet::ParquetWriter>),
}

/// An estimates file being written.
pub struct Sink {
    path: PathBuf,
    flags: Vec<bool>,
    inner: Inner,
}

impl Sink {
    /// Create the file at `path` with the header of `columns`.
    ///
    /// # Errors
    /// The file cannot be created; Parquet asked for in a build without it.
    pub fn create(path: &Path, format: SinkFormat, columns: &[Column]) -> std::io::Result<Sink> {
        let names: Vec<String> = columns.iter().map(|c| c.name.clone()).collect();
        let inner = match format {
            SinkFormat::Csv => {
                let file = std::fs::File::create(path)?;
                let mut w = std::io::BufWriter::with_capacity(1 << 20, file);
                writeln!(w, "{}", names.join(","))?;
                Inner::Csv {
                    w,
                    line: String::new(),
                }
            }
            #[cfg(feature = "parquet")]
            SinkFormat::Parquet => Inner::Parquet(Box::new(super::parquet::ParquetWriter::create(
                path, &names,
            )?)),
            #[cfg(not(feature = "parquet"))]
            SinkFormat::Parquet => {
                return Err(std::io::Error::other(
                    "this build has no Parquet (cargo feature `parquet`)",
                ))
            }
        };
        Ok(Sink {
            path: path.to_path_buf(),
            flags: columns.iter().map(|c| c.flag).collect(),
            inner,
        })
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// One row, a value per column.
    ///
    /// # Errors
    /// The write fails.
    pub fn row(&mut self, values: &[f64]) -> std::io::Result<()> {
        match &mut self.inner {
            Inner::Csv { w, line } => {
                let mut num = zmij::Buffer::new();
                line.clear();
                for (i, (v, flag)) in values.iter().zip(&self.flags).enumerate() {
                    if i > 0 {
                        line.push(',');
                    }
                    match (*flag, *v != 0.0) {
                        (true, true) => line.push('1'),
                        (true, false) => line.push('0'),
                        (false, _) => line.push_str(num.format(*v)),
                    }
                }
                line.push('\n');
                w.write_all(line.as_bytes())
            }
            #[cfg(feature = "parquet")]
            Inner::Parquet(p) => p.write_row(values),
        }
    }

    /// Flush and close the file.
    ///
    /// # Errors
    /// The write fails.
    pub fn finish(self) -> std::io::Result<()> {
        match self.inner {
            Inner::Csv { mut w, .. } => w.flush(),
            #[cfg(feature = "parquet")]
            Inner::Parquet(p) => p.finish(),
        }
    }
}
