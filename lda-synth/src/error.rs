//! Errors of model and reference files: every error names the file, the JSON path of the
//! offending value and, for expressions, the column.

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
    /// A value is NaN or infinite at the point.
    #[error("value is not finite ({value}) at the point{detail}")]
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

/// Read a JSON file into `T`, reporting syntax errors with line and column and schema errors
/// with the JSON path.
pub fn read_json<T: serde::de::DeserializeOwned>(path: &std::path::Path) -> Result<T, InputError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| InputError {
        location: Box::new(Location {
            file: file.clone(),
            ..Default::default()
        }),
        kind: InputErrorKind::Read(e.to_string()),
    })?;
    parse_json(&text, &file)
}

/// Parse JSON text (from `file`) into `T`; see [`read_json`].
pub fn parse_json<T: serde::de::DeserializeOwned>(text: &str, file: &str) -> Result<T, InputError> {
    // Syntax first, so that a syntax error is reported as such and not as a schema error.
    let value: serde_json::Value = serde_json::from_str(text).map_err(|e| InputError {
        location: Box::new(Location {
            file: file.to_string(),
            line: Some(e.line()),
            column: Some(char_column(text, e.line(), e.column())),
            path: None,
        }),
        kind: InputErrorKind::Json(strip_position(&e.to_string())),
    })?;
    serde_path_to_error::deserialize(value).map_err(|e| {
        let path = json_path(&e.path().to_string());
        InputError::at(file, path, InputErrorKind::Schema(e.inner().to_string()))
    })
}

/// serde_json counts columns in bytes (0 before the first); count characters from 1.
fn char_column(text: &str, line: usize, byte_col: usize) -> usize {
    let line_text = text.lines().nth(line.saturating_sub(1)).unwrap_or("");
    let chars = line_text
        .char_indices()
        .take_while(|(b, _)| *b < byte_col)
        .count();
    chars.max(1)
}

fn strip_position(msg: &str) -> String {
    match msg.find(" at line ") {
        Some(i) => msg[..i].to_string(),
        None => msg.to_string(),
    }
}

/// `faults[0].row` → `$.faults[0].row`; `.` (the root) → `$`.
fn json_path(p: &str) -> String {
    if p == "." || p.is_empty() {
        "$".to_string()
    } else {
        format!("$.{p}")
    }
}
