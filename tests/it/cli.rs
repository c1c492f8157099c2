//! Running the `lda` binary from a test, from the package directory (so that `models/…`
//! resolves), with backtraces off so that stderr is what a user sees.
#![allow(dead_code)]

use std::process::Command;

/// What one run of the binary did.
pub struct Run {
    /// Exit status (`None`: ended by a signal).
    pub status: Option<i32>,
    /// Standard output.
    pub stdout: String,
    /// Standard error.
    pub stderr: String,
}

impl From<std::process::Output> for Run {
    fn from(out: std::process::Output) -> Self {
        Run {
            status: out.status.code(),
            stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
            stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
        }
    }
}

/// The command `lda`, not yet run.
pub fn command() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_lda"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"))
        .env_remove("RUST_BACKTRACE")
        .env_remove("RUST_LIB_BACKTRACE");
    c
}

/// Run `lda` with `args`.
pub fn lda<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> Run {
    let out = command().args(args).output();
    out.unwrap_or_else(|e| panic!("cannot run the lda binary: {e}"))
        .into()
}

/// At most 2000 characters of `s`, for messages.
pub fn cut(s: &str) -> String {
    s.chars().take(2000).collect()
}

/// The status and both streams of `run` (at most 2000 characters each), for messages.
pub fn describe(run: &Run) -> String {
    format!(
        "status {:?}\nstdout:\n{}\nstderr:\n{}",
        run.status,
        cut(&run.stdout),
        cut(&run.stderr)
    )
}

/// Asserts the shape of an input error (status 2, nothing on stdout, one line `lda: …` on
/// stderr, no panic or backtrace note) and returns that line.
#[track_caller]
pub fn input_error(run: &Run) -> String {
    let all = describe(run);
    for bad in ["panicked", "RUST_BACKTRACE", "overflow"] {
        assert!(!run.stderr.contains(bad), "`{bad}` on stderr:\n{all}");
    }
    assert_eq!(
        run.status,
        Some(2),
        "exit status must be 2 on bad input:\n{all}"
    );
    assert!(
        run.stdout.is_empty(),
        "nothing on stdout on bad input:\n{all}"
    );
    let lines: Vec<&str> = run.stderr.lines().collect();
    assert_eq!(lines.len(), 1, "stderr must be exactly one line:\n{all}");
    assert!(
        lines[0].starts_with("lda: "),
        "stderr must start with `lda: `:\n{all}"
    );
    lines[0].to_string()
}

/// Asserts that `line` contains every one of `parts`.
#[track_caller]
pub fn has(line: &str, parts: &[&str]) {
    for p in parts {
        assert!(line.contains(p), "expected {p:?} in the message\n  {line}");
    }
}

/// Asserts the exit status of a run of good input, and that nothing panicked.
#[track_caller]
pub fn assert_status(run: &Run, status: i32) {
    assert_eq!(run.status, Some(status), "{}", describe(run));
    assert!(!run.stderr.contains("panicked"), "{}", describe(run));
}

/// A temporary directory for the files of one test; paths come back as the strings the
/// command line takes.
pub struct Scratch {
    /// The directory (removed on drop).
    pub dir: tempfile::TempDir,
}

impl Scratch {
    /// A new empty directory.
    pub fn new() -> Self {
        Scratch {
            dir: tempfile::TempDir::new().expect("cannot create a temporary directory"),
        }
    }

    /// The path of `name` inside it.
    pub fn path(&self, name: &str) -> std::path::PathBuf {
        self.dir.path().join(name)
    }

    /// Write `text` as `name`.
    pub fn text(&self, name: &str, text: &str) -> String {
        let path = self.path(name);
        std::fs::write(&path, text).expect("cannot write a temporary file");
        path.display().to_string()
    }

    /// Write `value` as pretty JSON into `name`.
    pub fn json(&self, name: &str, value: &serde_json::Value) -> String {
        self.text(name, &serde_json::to_string_pretty(value).expect("JSON"))
    }

    /// A file of `len` bytes (sparse: no disk space, no time).
    pub fn sized(&self, name: &str, len: u64) -> String {
        let path = self.path(name);
        let f = std::fs::File::create(&path).expect("cannot create a temporary file");
        f.set_len(len).expect("cannot size a temporary file");
        path.display().to_string()
    }
}

/// The text of the repository file `rel`.
pub fn text_of(rel: &str) -> String {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(rel);
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The repository JSON file `rel`.
pub fn load(rel: &str) -> serde_json::Value {
    serde_json::from_str(&text_of(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

/// The JSON file at `path` (an output of a run, say).
pub fn read_json(path: &std::path::Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// A path as the command line takes it.
pub fn s(p: &std::path::Path) -> String {
    p.display().to_string()
}

/// `derive` of `models/servo.json` changed by `change` is an input error whose line names
/// the file written and contains every one of `parts`; returns the line.
#[track_caller]
pub fn derive_error(change: impl FnOnce(&mut serde_json::Value), parts: &[&str]) -> String {
    let scratch = Scratch::new();
    let mut m = load("models/servo.json");
    change(&mut m);
    let path = scratch.json("model.json", &m);
    let line = input_error(&lda(&["derive", path.as_str()]));
    has(&line, &[path.as_str()]);
    has(&line, parts);
    line
}

/// The scenarios `lda paper` runs: the paper's two and the industrial sensor set's.
pub const PAPER_SCENARIOS: [&str; 4] = [
    "paper-constant",
    "paper-variable",
    "servo-encoder",
    "servo-encoder-1khz",
];

/// A models folder for `lda paper` in `dir`: the model files `files` of `models/` copied, and
/// each scenario of `scenarios` with the keys of `change(name)` put over its own.
pub fn models_folder(
    dir: &std::path::Path,
    files: &[&str],
    scenarios: &[&str],
    change: impl Fn(&str) -> serde_json::Value,
) -> std::path::PathBuf {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("models");
    let models = dir.join("models");
    let to = models.join("scenarios");
    std::fs::create_dir_all(&to).unwrap_or_else(|e| panic!("{}: {e}", to.display()));
    for f in files {
        std::fs::copy(root.join(f), models.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
    }
    for name in scenarios {
        let mut s = load(&format!("models/scenarios/{name}.json"));
        if let (Some(s), Some(c)) = (s.as_object_mut(), change(name).as_object()) {
            for (k, v) in c {
                s.insert(k.clone(), v.clone());
            }
        }
        let text = serde_json::to_string_pretty(&s).unwrap_or_else(|e| panic!("{e}"));
        std::fs::write(to.join(format!("{name}.json")), text)
            .unwrap_or_else(|e| panic!("{name}: {e}"));
    }
    models
}

/// What `lda paper`'s scenario `name` takes of the shortened scenario `short`: a paper
/// scenario its duration, rate, plant step and faults; an encoder scenario (which keeps its
/// own rate) its duration and faults.
pub fn shortened(name: &str, short: &serde_json::Value) -> serde_json::Value {
    let keys: &[&str] = if name.starts_with("paper") {
        &["duration", "sample_rate", "plant_step", "faults"]
    } else {
        &["duration", "faults"]
    };
    serde_json::Value::Object(
        keys.iter()
            .map(|k| (k.to_string(), short[*k].clone()))
            .collect(),
    )
}
