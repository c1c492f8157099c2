//! Errors of model, reference and scenario files: every error names the file, the JSON path
//! of the offending value and, for expressions, the column. Reading the files is
//! [`crate::input`]'s.

use std::fmt;

/// Where in an input file an error was found.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Location {
    /// The file as the user named it.
    pub file: String,
    /// JSON path of the value (`$.F[1][0]`), if known.
    pub path: Option<String>,
    /// 1-based line in the file (JSON syntax errors).
    pub line: Option<usize>,
    /// 1-based column: in the expression string for expression errors, in the file for JSON
    /// syntax errors.
    pub column: Option<usize>,
}

impl Location {
    /// A location at a JSON path of `file`.
    pub fn at(file: &str, path: impl Into<String>) -> Self {
        Location {
            file: file.to_string(),
            path: Some(path.into()),
            ..Default::default()
        }
    }

    /// The same location at an expression column.
    pub fn with_column(mut self, column: usize) -> Self {
        self.column = Some(column);
        self
    }
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file)?;
        if let Some(line) = self.line {
            write!(f, ": line {line}")?;
        }
        if let Some(path) = &self.path {
            write!(f, ": {path}")?;
        }
        if let Some(column) = self.column {
            write!(f, ": column {column}")?;
        }
        Ok(())
    }
}

/// What is wrong with an input file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum InputErrorKind {
    /// The file could not be read.
    #[error("cannot read the file: {0}")]
    Read(String),
    /// The file is larger than the limit ([`crate::input::InputLimits`]).
    #[error("{}", too_large(*.size, *.limit))]
    TooLarge {
        /// Its size in bytes, where known before reading (not for standard input).
        size: Option<u64>,
        /// The limit in bytes.
        limit: u64,
    },
    /// The path names a directory, a device, a FIFO or a socket.
    #[error("cannot read {0}: only regular files are read, or `-` for standard input")]
    NotRegular(&'static str),
    /// The file is not UTF-8 text.
    #[error("not UTF-8 text: invalid byte at offset {offset}")]
    NotUtf8 {
        /// 0-based byte offset of the first invalid byte.
        offset: usize,
    },
    /// A JSON object gives the same key twice (a JSON parser would silently keep one).
    #[error("duplicate key `{0}`: each key of a JSON object may appear only once")]
    DuplicateKey(String),
    /// The file is not valid JSON.
    #[error("malformed JSON: {0}")]
    Json(String),
    /// The JSON does not have the shape of the schema (missing field, wrong type).
    #[error("{0}")]
    Schema(String),
    /// An expression does not parse.
    #[error("{0}")]
    Parse(String),
    /// A name that is not a state, input, parameter, signal or named expression.
    #[error("unknown name `{name}`{hint}")]
    UnknownName {
        /// The name.
        name: String,
        /// A suggestion or the list of allowed names, starting with `; `.
        hint: String,
    },
    /// A matrix or vector has the wrong size.
    #[error("wrong dimensions: expected {expected}, found {found}")]
    Dimension {
        /// What the model requires.
        expected: String,
        /// What the file has.
        found: String,
    },
    /// F, G or a fault column depends on a state.
    #[error("depends on the state `{state}`{via}; F, G and fault columns may depend on parameters and signals only: move the term into B")]
    StateInLinearPart {
        /// The state.
        state: String,
        /// ` through `M_E`` when the dependence runs through a named expression.
        via: String,
    },
    /// A name is defined twice.
    #[error("`{0}` is defined more than once")]
    Duplicate(String),
    /// Named expressions refer to each other in a cycle.
    #[error("named expressions form a cycle: {0}")]
    Cycle(String),
    /// A named expression nests too deep through the named expressions it uses (code that
    /// follows named expressions, such as the Φ̇x correction, recurses that deep).
    #[error("this expression nests {found} levels deep through the named expressions it uses (operations and uses of named expressions), more than the limit of {limit}")]
    NestingTooDeep {
        /// Its depth (saturating).
        found: usize,
        /// The limit.
        limit: usize,
    },
    /// A named expression written out with the named expressions it uses is too large (the
    /// Φ̇x correction writes them out).
    #[error("written out with the named expressions it uses, this expression has {found} operations, more than the limit of {limit}")]
    WrittenOutTooLarge {
        /// Its size (saturating).
        found: usize,
        /// The limit.
        limit: usize,
    },
    /// Signals are declared as derivatives of each other in a cycle.
    #[error("signal derivatives form a cycle: {0}; the last derivative of a chain must be a signal without `derivative`")]
    DerivativeCycle(String),
    /// A fault's regressor is identically zero, so its size cannot be identified.
    #[error(
        "the regressor is identically zero ({0}); the fault size d/regressor cannot be identified"
    )]
    ZeroRegressor(String),
    /// A value is NaN or infinite at the point.
    #[error("value is not finite ({}) at the point{detail}", crate::input::number::Num(*value))]
    NonFinite {
        /// The value.
        value: f64,
        /// Extra context such as the values used.
        detail: String,
    },
    /// Any other violated rule of the schema.
    #[error("{0}")]
    Invalid(String),
}

/// An error in a model or reference file, with its location.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{location}: {kind}")]
pub struct InputError {
    /// Where (boxed, to keep `Result`s small).
    pub location: Box<Location>,
    /// What.
    pub kind: InputErrorKind,
}

impl InputError {
    /// An error about `file` as a whole (no path inside it).
    pub fn in_file(file: &str, kind: InputErrorKind) -> Self {
        InputError {
            location: Box::new(Location {
                file: file.to_string(),
                ..Default::default()
            }),
            kind,
        }
    }

    /// An error at a JSON path of `file`.
    pub fn at(file: &str, path: impl Into<String>, kind: InputErrorKind) -> Self {
        InputError {
            location: Box::new(Location::at(file, path)),
            kind,
        }
    }

    /// The same error at an expression column.
    pub fn with_column(mut self, column: usize) -> Self {
        self.location.column = Some(column);
        self
    }
}

/// The message of [`InputErrorKind::TooLarge`].
fn too_large(size: Option<u64>, limit: u64) -> String {
    let limit = bytes(limit);
    match size {
        Some(size) => {
            format!("too large: {size} bytes, more than the limit of {limit} on input files")
        }
        None => format!("too large: more than the limit of {limit} on input files"),
    }
}

/// `4194304 bytes (4 MiB)`; the unit only where it divides exactly.
fn bytes(n: u64) -> String {
    // A whole number of MiB (2^20) or KiB (2^10).
    if n > 0 && n.trailing_zeros() >= 20 {
        format!("{n} bytes ({} MiB)", n >> 20)
    } else if n > 0 && n.trailing_zeros() >= 10 {
        format!("{n} bytes ({} KiB)", n >> 10)
    } else {
        format!("{n} bytes")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_print_in_bytes_with_a_whole_unit() {
        assert_eq!(bytes(4 << 20), "4194304 bytes (4 MiB)");
        assert_eq!(bytes(3 << 10), "3072 bytes (3 KiB)");
        assert_eq!(bytes((4 << 20) + 1), "4194305 bytes");
        assert_eq!(bytes(0), "0 bytes");
        assert_eq!(bytes(100), "100 bytes");
    }
}
