//! Observers on recorded data: a log (CSV, Parquet, MCAP) read row by row ([`source`]), its
//! columns turned into the model's outputs, inputs and signals by a mapping file
//! ([`mapping`], [`channels`]), the sample times checked and turned into steps
//! ([`timing`]), and the observers stepped on every sample ([`run`]), in constant memory.

pub mod channels;
pub mod csv;
pub mod mapping;
#[cfg(feature = "mcap")]
pub mod mcap;
#[cfg(feature = "parquet")]
pub mod parquet;
pub mod run;
pub mod sink;
pub mod source;
pub mod timing;

use source::{Format, NotEmpty, Source, SourceError};
use std::path::Path;

/// Open the log at `path` (its format from its extension) for the `wanted` columns, in
/// that order (for MCAP the first names the clock topic: see [`mcap`]).
///
/// # Errors
/// The file cannot be read, is not of its format, lacks a column, or its format is not in
/// this build. A log without rows is refused at its first read ([`NotEmpty`]).
pub fn open(path: &Path, wanted: &[String]) -> Result<Box<dyn Source>, SourceError> {
    #[cfg_attr(all(feature = "parquet", feature = "mcap"), allow(unused_variables))]
    let missing = |feature: &str| SourceError::Unsupported {
        path: path.to_path_buf(),
        message: format!(
            "this build reads no {feature} (cargo feature `{feature}` of lda-runtime)"
        ),
    };
    let source: Box<dyn Source> = match Format::of(path)? {
        Format::Csv => Box::new(csv::CsvSource::open(path, wanted)?),
        #[cfg(feature = "parquet")]
        Format::Parquet => Box::new(parquet::ParquetSource::open(path, wanted)?),
        #[cfg(not(feature = "parquet"))]
        Format::Parquet => return Err(missing("parquet")),
        #[cfg(feature = "mcap")]
        Format::Mcap => Box::new(mcap::McapSource::open(path, wanted)?),
        #[cfg(not(feature = "mcap"))]
        Format::Mcap => return Err(missing("mcap")),
    };
    Ok(Box::new(NotEmpty::new(path, source)))
}
