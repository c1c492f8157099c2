//! Reading model, reference and scenario files: the one place where input files are read.
//!
//! A path names a regular file, or is `-` for standard input. Reading is bounded: a file larger
//! than [`InputLimits::max_bytes`] ([`DEFAULT_MAX_BYTES`] unless the caller raises it) is
//! refused before it is read, standard input after the limit. Directories, devices, FIFOs and
//! sockets are refused from their metadata, before they are opened (opening a FIFO would
//! block, a device such as `/dev/zero` would never end). The JSON is parsed with every object
//! key checked for repetition (serde_json keeps the last value of a repeated key silently),
//! then deserialized with the JSON path of any schema error.

pub mod error;
mod json;
pub mod number;

use crate::input::error::{InputError, InputErrorKind as K, Location};
use std::io::Read;
use std::path::Path;

/// The default limit on an input file: 4 MiB. Model files are a few kB (the servo model is
/// 10 kB); parsing holds about 25 bytes per byte of the file at most, so the limit also bounds
/// memory to about 100 MB.
pub const DEFAULT_MAX_BYTES: u64 = 4 << 20;

/// The path that stands for standard input.
pub const STDIN_PATH: &str = "-";

/// The name standard input has in error messages and as [`crate::Model::file`].
pub const STDIN_NAME: &str = "<stdin>";

/// Limits on reading an input file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct InputLimits {
    /// The largest number of bytes read.
    pub max_bytes: u64,
}

impl Default for InputLimits {
    fn default() -> Self {
        InputLimits {
            max_bytes: DEFAULT_MAX_BYTES,
        }
    }
}

/// Whether `path` is `-`, standard input.
pub fn is_stdin(path: &Path) -> bool {
    path.as_os_str() == STDIN_PATH
}

/// The name of `path` in error messages: the path as given, `<stdin>` for `-`.
pub fn display_name(path: &Path) -> String {
    if is_stdin(path) {
        STDIN_NAME.to_string()
    } else {
        path.display().to_string()
    }
}

/// The text of a regular file, or of standard input for `-`, within `limits`.
///
/// # Errors
/// [`InputErrorKind`](crate::InputErrorKind)`::NotRegular`, `TooLarge`, `NotUtf8` or `Read`,
/// naming the file.
pub fn read_text(path: &Path, limits: InputLimits) -> Result<String, InputError> {
    let file = display_name(path);
    let bytes = if is_stdin(path) {
        read_bounded(std::io::stdin().lock(), limits.max_bytes, &file)?
    } else {
        read_file(path, limits.max_bytes, &file)?
    };
    utf8(bytes, &file)
}

/// Read a JSON file (or `-`) into `T` within the default limits; see [`read_json_with`].
pub fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, InputError> {
    read_json_with(path, InputLimits::default())
}

/// Read a JSON file (or `-`) into `T` within `limits`, reporting syntax errors and repeated
/// keys with line and column and schema errors with the JSON path.
pub fn read_json_with<T: serde::de::DeserializeOwned>(
    path: &Path,
    limits: InputLimits,
) -> Result<T, InputError> {
    let text = read_text(path, limits)?;
    parse_json(&text, &display_name(path))
}

/// Parse JSON text (from `file`) into `T`; see [`read_json_with`].
pub fn parse_json<T: serde::de::DeserializeOwned>(text: &str, file: &str) -> Result<T, InputError> {
    // Syntax (and repeated keys) first, so that a syntax error is reported as such and not as
    // a schema error.
    let value = json::parse(text).map_err(|e| json_error(text, file, e))?;
    serde_path_to_error::deserialize(value).map_err(|e| {
        let path = json_path(&e.path().to_string());
        InputError::at(file, path, K::Schema(e.inner().to_string()))
    })
}

/// Opens `path` if it is a regular file (after following links), with its length: the
/// metadata is checked before the file is opened, so that a FIFO or a device is refused
/// without blocking or reading forever. For files read in a stream (logs), not whole.
///
/// # Errors
/// [`InputErrorKind`](crate::InputErrorKind)`::NotRegular` or `Read`, naming the file.
pub fn open_regular(path: &Path) -> Result<(std::fs::File, u64), InputError> {
    let file = display_name(path);
    let meta = std::fs::metadata(path).map_err(|e| read_error(&file, &e))?;
    if !meta.is_file() {
        return Err(InputError::in_file(&file, K::NotRegular(kind_of(&meta))));
    }
    let f = std::fs::File::open(path).map_err(|e| read_error(&file, &e))?;
    Ok((f, meta.len()))
}

/// A regular file's bytes: the metadata is checked before the file is opened.
fn read_file(path: &Path, limit: u64, file: &str) -> Result<Vec<u8>, InputError> {
    let (f, len) = open_regular(path)?;
    if len > limit {
        return Err(InputError::in_file(
            file,
            K::TooLarge {
                size: Some(len),
                limit,
            },
        ));
    }
    // Bounded again: the file may grow, or report no length (`/proc`).
    read_bounded(f, limit, file)
}

/// At most `limit` bytes of `reader`; more is `TooLarge`.
fn read_bounded(reader: impl Read, limit: u64, file: &str) -> Result<Vec<u8>, InputError> {
    let mut bytes = Vec::new();
    reader
        .take(limit.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(|e| read_error(file, &e))?;
    if bytes.len() as u64 > limit {
        return Err(InputError::in_file(file, K::TooLarge { size: None, limit }));
    }
    Ok(bytes)
}

fn read_error(file: &str, e: &std::io::Error) -> InputError {
    InputError::in_file(file, K::Read(e.to_string()))
}

/// What a file that is not regular is, in words.
fn kind_of(meta: &std::fs::Metadata) -> &'static str {
    let t = meta.file_type();
    if t.is_dir() {
        return "a directory";
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            return "a FIFO (named pipe)";
        }
        if t.is_char_device() {
            return "a character device";
        }
        if t.is_block_device() {
            return "a block device";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    "a special file"
}

/// The bytes as text; an invalid byte is reported at its line and column.
fn utf8(bytes: Vec<u8>, file: &str) -> Result<String, InputError> {
    String::from_utf8(bytes).map_err(|e| {
        let offset = e.utf8_error().valid_up_to();
        let valid = String::from_utf8_lossy(&e.as_bytes()[..offset]).into_owned();
        let line = valid.matches('\n').count() + 1;
        let column = valid.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
        InputError {
            location: Box::new(Location {
                file: file.to_string(),
                line: Some(line),
                column: Some(column),
                path: None,
            }),
            kind: K::NotUtf8 { offset },
        }
    })
}

/// A syntax error or a repeated key at its line and column (a repeated key also at its path).
fn json_error(text: &str, file: &str, e: json::Error) -> InputError {
    let (line, byte_col) = (e.json.line(), e.json.column());
    let (path, kind) = match e.duplicate {
        Some(d) => (Some(d.path), K::DuplicateKey(d.key)),
        None => (None, K::Json(strip_position(&e.json.to_string()))),
    };
    InputError {
        location: Box::new(Location {
            file: file.to_string(),
            line: Some(line),
            column: Some(char_column(text, line, byte_col)),
            path,
        }),
        kind,
    }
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

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;
    use std::time::Duration;

    fn limits(max_bytes: u64) -> InputLimits {
        InputLimits { max_bytes }
    }

    fn write(dir: &tempfile::TempDir, name: &str, bytes: &[u8]) -> std::path::PathBuf {
        let path = dir.path().join(name);
        let mut f = std::fs::File::create(&path).unwrap_or_else(|e| panic!("{e}"));
        f.write_all(bytes).unwrap_or_else(|e| panic!("{e}"));
        path
    }

    fn scratch() -> tempfile::TempDir {
        tempfile::TempDir::new().unwrap_or_else(|e| panic!("{e}"))
    }

    #[test]
    fn a_regular_file_is_read_up_to_the_limit() {
        let dir = scratch();
        let path = write(&dir, "ten.json", b"[1,2,3,45]");
        assert_eq!(
            read_text(&path, limits(10)).ok().as_deref(),
            Some("[1,2,3,45]")
        );
        let e = read_text(&path, limits(9))
            .err()
            .unwrap_or_else(|| panic!("read"));
        let kind = K::TooLarge {
            size: Some(10),
            limit: 9,
        };
        assert_eq!(e.kind, kind);
        assert_eq!(e.location.file, path.display().to_string());
        assert!(
            e.to_string()
                .contains("10 bytes, more than the limit of 9 bytes"),
            "{e}"
        );
    }

    #[test]
    fn the_default_limit_is_named_in_the_message() {
        let e = InputError::in_file(
            "m.json",
            K::TooLarge {
                size: Some(5_000_000),
                limit: InputLimits::default().max_bytes,
            },
        );
        assert_eq!(
            e.to_string(),
            "m.json: too large: 5000000 bytes, more than the limit of 4194304 bytes (4 MiB) on input files"
        );
    }

    #[test]
    fn an_endless_stream_stops_at_the_limit() {
        let e = read_bounded(std::io::repeat(b' '), 1000, "<stdin>")
            .err()
            .unwrap_or_else(|| panic!("read an endless stream"));
        assert_eq!(
            e.kind,
            K::TooLarge {
                size: None,
                limit: 1000
            }
        );
        assert_eq!(
            read_bounded(&b"12345"[..], 5, "x").ok(),
            Some(b"12345".to_vec())
        );
    }

    #[test]
    fn directories_and_devices_are_refused_before_opening() {
        let dir = scratch();
        let e = read_text(dir.path(), limits(100)).err();
        assert_eq!(e.map(|e| e.kind), Some(K::NotRegular("a directory")));
        #[cfg(unix)]
        {
            let e = read_text(Path::new("/dev/zero"), limits(100)).err();
            assert_eq!(e.map(|e| e.kind), Some(K::NotRegular("a character device")));
        }
        let missing = dir.path().join("missing.json");
        let e = read_text(&missing, limits(100)).err();
        assert!(matches!(e.map(|e| e.kind), Some(K::Read(_))));
    }

    /// Opening a FIFO without a writer blocks: the read runs on a thread, and a hang fails.
    #[test]
    fn a_fifo_is_refused_without_blocking() {
        let dir = scratch();
        let fifo = dir.path().join("fifo.json");
        let made = std::process::Command::new("mkfifo").arg(&fifo).status();
        if !made.is_ok_and(|s| s.success()) {
            eprintln!("mkfifo is not available: skipped");
            return;
        }
        let (tx, rx) = std::sync::mpsc::channel();
        let path = fifo.clone();
        std::thread::spawn(move || tx.send(read_text(&path, limits(100)).map_err(|e| e.kind)));
        match rx.recv_timeout(Duration::from_secs(10)) {
            Ok(r) => assert_eq!(r, Err(K::NotRegular("a FIFO (named pipe)"))),
            Err(_) => {
                // Unblock the reader before failing, so the test process can end.
                let _ = std::fs::OpenOptions::new().write(true).open(&fifo);
                panic!("reading a FIFO blocked");
            }
        }
    }

    #[test]
    fn text_that_is_not_utf8_is_refused_at_its_line_and_column() {
        let dir = scratch();
        let path = write(&dir, "latin1.json", b"{\n  \"n\": \"caf\xe9\"\n}");
        let e = read_text(&path, limits(100))
            .err()
            .unwrap_or_else(|| panic!("read"));
        assert_eq!(e.kind, K::NotUtf8 { offset: 13 });
        assert_eq!((e.location.line, e.location.column), (Some(2), Some(12)));
    }

    #[test]
    fn dash_is_standard_input() {
        assert!(is_stdin(Path::new("-")));
        assert!(!is_stdin(Path::new("./-")));
        assert_eq!(display_name(Path::new("-")), "<stdin>");
        assert_eq!(display_name(Path::new("models/x.json")), "models/x.json");
    }

    #[test]
    fn a_repeated_key_is_an_error_at_its_path_line_and_column() {
        let text = "{\n  \"p\": {\n    \"c\": 1,\n    \"c\": 2\n  }\n}";
        let e = parse_json::<serde_json::Value>(text, "m.json")
            .err()
            .unwrap_or_else(|| panic!("accepted a repeated key"));
        assert_eq!(e.kind, K::DuplicateKey("c".into()));
        let l = &e.location;
        // Line 4, the repeated key's closing quote in column 7.
        let at = (l.path.as_deref(), l.line, l.column);
        assert_eq!(at, (Some("$.p.c"), Some(4), Some(7)));
        assert_eq!(
            e.to_string(),
            "m.json: line 4: $.p.c: column 7: duplicate key `c`: each key of a JSON object may appear only once"
        );
    }

    #[test]
    fn syntax_and_schema_errors_keep_their_positions() {
        let e = parse_json::<serde_json::Value>("{\n  \"a\": [1, 2,]\n}", "m.json").err();
        let e = e.unwrap_or_else(|| panic!("accepted a trailing comma"));
        assert!(matches!(e.kind, K::Json(_)), "{e}");
        assert_eq!(e.location.line, Some(2));
        #[derive(serde::Deserialize, Debug)]
        #[allow(dead_code)]
        struct S {
            a: Vec<u8>,
        }
        let e = parse_json::<S>("{\"a\": [1, \"x\"]}", "m.json").err();
        let e = e.unwrap_or_else(|| panic!("accepted a string for a number"));
        assert_eq!(e.location.path.as_deref(), Some("$.a[1]"));
        assert!(matches!(e.kind, K::Schema(_)), "{e}");
    }
}
