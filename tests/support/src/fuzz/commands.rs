//! Fuzzing the `lda` binary itself: a case is a set of input files, the command line that
//! reads them and what the command must do. Each case runs in a child process with a
//! deadline (past it: a hang) and a cap on its address space (`ulimit -v` in a shell, so an
//! allocation that grows without bound fails instead of taking the machine), and its outcome
//! is classified: a panic (101), a hang, an unbounded allocation, exit 0 on an input the
//! mutation made invalid, a valid input refused, an unclear error, or a pass (exit 0, or a
//! clear error: status 2, 3 or 4 and one line `lda: …` that names what the case requires).

use crate::fuzz::case::Expect;
use std::io::Read;
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// One run of the binary on generated files.
#[derive(Clone, Debug)]
pub struct CmdCase {
    /// The target (`replay/csv`, `campaign`, `sensors` …) and what made the input.
    pub label: String,
    /// The files to write into the case's folder: name and bytes.
    pub files: Vec<(String, Vec<u8>)>,
    /// The arguments; `{dir}` stands for the case's folder, `{root}` for the workspace.
    pub args: Vec<String>,
    /// What the command must do.
    pub expect: Expect,
}

impl CmdCase {
    /// The target: the label up to its first space.
    pub fn target(&self) -> &str {
        self.label.split(' ').next().unwrap_or_default()
    }
}

/// What a run came to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Class {
    /// Exit 0 where it should, or a clear error where one is allowed.
    Pass,
    /// Exit 101.
    Panic,
    /// Still running at the deadline (killed).
    Hang,
    /// Killed for memory: an allocation failed under the address-space cap.
    Allocation,
    /// Exit 0 on an input known to be invalid.
    AcceptedInvalid,
    /// Exit 0 with `NaN` or `inf` in what it printed.
    NonFiniteOutput,
    /// A valid input refused.
    RefusedValid,
    /// An error that is not one line `lda: …`, lacks what it must name, or has a status
    /// other than 2, 3, 4 (or 3 for an input error).
    UnclearError,
    /// Killed by another signal.
    Crash,
}

impl Class {
    /// Its name, in summaries and as the corpus folder of its reproducers.
    pub fn name(self) -> &'static str {
        match self {
            Class::Pass => "pass",
            Class::Panic => "panic",
            Class::Hang => "hang",
            Class::Allocation => "allocation",
            Class::AcceptedInvalid => "accepted-invalid",
            Class::NonFiniteOutput => "non-finite-output",
            Class::RefusedValid => "refused-valid",
            Class::UnclearError => "unclear-error",
            Class::Crash => "crash",
        }
    }
}

/// How a child ended.
#[derive(Debug, Clone)]
pub struct Ran {
    /// Exit status, if it exited.
    pub status: Option<i32>,
    /// The signal that ended it, if one did.
    pub signal: Option<i32>,
    /// Killed at the deadline.
    pub hung: bool,
    /// What it printed.
    pub stdout: String,
    /// Its error output.
    pub stderr: String,
    /// An output file under `<dir>/out` with `NaN` or `inf` in it, if any.
    pub non_finite_file: Option<PathBuf>,
}

/// The limits of one run.
#[derive(Debug, Clone, Copy)]
pub struct Limits {
    /// Past this the child is killed and the case is a hang.
    pub deadline: Duration,
    /// The child's address-space cap in KiB (`ulimit -v`).
    pub memory_kib: u64,
}

impl Default for Limits {
    fn default() -> Limits {
        Limits {
            deadline: Duration::from_secs(30),
            memory_kib: 2 << 20,
        }
    }
}

/// Write the case's files into `dir` (`{root}` in a text file stands for the workspace, as
/// in the arguments) and run `exe` on its arguments there.
pub fn run(exe: &Path, case: &CmdCase, dir: &Path, limits: Limits) -> std::io::Result<Ran> {
    let root = crate::workspace().display().to_string();
    for (name, bytes) in &case.files {
        match std::str::from_utf8(bytes) {
            Ok(text) if text.contains("{root}") => {
                std::fs::write(dir.join(name), text.replace("{root}", &root))?
            }
            _ => std::fs::write(dir.join(name), bytes)?,
        }
    }
    let args = expand(&case.args, dir);
    let mut cmd = Command::new("sh");
    cmd.arg("-c")
        .arg("ulimit -v \"$0\" && exec \"$@\"")
        .arg(limits.memory_kib.to_string())
        .arg(exe)
        .args(&args)
        .current_dir(dir)
        // Few malloc arenas: their reservations count against the address-space cap.
        .env("MALLOC_ARENA_MAX", "2")
        .env("NO_COLOR", "1")
        .env("TERM", "dumb")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    let mut child = cmd.spawn()?;
    let (out, err) = (drain(child.stdout.take()), drain(child.stderr.take()));
    let (status, hung) = wait(&mut child, limits.deadline)?;
    let text = |h: std::thread::JoinHandle<String>| h.join().unwrap_or_default();
    Ok(Ran {
        status: status.code(),
        signal: status.signal(),
        hung,
        stdout: text(out),
        stderr: text(err),
        non_finite_file: non_finite_file(&dir.join("out")),
    })
}

/// A text file under `dir` (the command's `--out`) that holds a non-finite number.
fn non_finite_file(dir: &Path) -> Option<PathBuf> {
    let entries = std::fs::read_dir(dir).ok()?;
    for entry in entries.flatten() {
        let path = entry.path();
        if path.is_dir() {
            if let Some(found) = non_finite_file(&path) {
                return Some(found);
            }
            continue;
        }
        let text = matches!(
            path.extension().and_then(|e| e.to_str()),
            Some("csv" | "txt" | "json" | "jsonl")
        );
        let small = entry.metadata().is_ok_and(|m| m.len() < 64 << 20);
        if text
            && small
            && std::fs::read(&path).is_ok_and(|b| has_non_finite(&String::from_utf8_lossy(&b)))
        {
            return Some(path);
        }
    }
    None
}

/// Whether `text` has a word `NaN`, `inf` … (as Rust, serde and Python print them).
fn has_non_finite(text: &str) -> bool {
    let mut words = text.split(|c: char| !c.is_ascii_alphanumeric() && c != '-' && c != '+');
    let bad = |w: &str| matches!(w, "NaN" | "nan" | "inf" | "-inf" | "+inf" | "Infinity");
    words.any(bad)
}

/// `{dir}` and `{root}` replaced in every argument.
pub fn expand(args: &[String], dir: &Path) -> Vec<String> {
    let root = crate::workspace();
    args.iter()
        .map(|a| {
            a.replace("{dir}", &dir.display().to_string())
                .replace("{root}", &root.display().to_string())
        })
        .collect()
}

/// Reads a pipe to its end on a thread (so that a full pipe cannot stall the child),
/// keeping the first MiB.
fn drain<R: Read + Send + 'static>(pipe: Option<R>) -> std::thread::JoinHandle<String> {
    std::thread::spawn(move || {
        let (mut kept, mut buf) = (Vec::new(), [0u8; 8192]);
        if let Some(mut p) = pipe {
            while let Ok(n @ 1..) = p.read(&mut buf) {
                let room = (1usize << 20).saturating_sub(kept.len());
                kept.extend_from_slice(&buf[..n.min(room)]);
            }
        }
        String::from_utf8_lossy(&kept).into_owned()
    })
}

/// The child's exit status, killing it at the deadline (then `true`).
fn wait(
    child: &mut Child,
    deadline: Duration,
) -> std::io::Result<(std::process::ExitStatus, bool)> {
    let started = Instant::now();
    loop {
        if let Some(status) = child.try_wait()? {
            return Ok((status, false));
        }
        if started.elapsed() > deadline {
            let _ = child.kill();
            return Ok((child.wait()?, true));
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Classify a run against what the case expects.
pub fn classify(case: &CmdCase, ran: &Ran) -> Class {
    let err = &ran.stderr;
    if ran.hung {
        return Class::Hang;
    }
    let oom = [
        "memory allocation of",
        "out of memory",
        "Cannot allocate memory",
    ];
    if oom.iter().any(|m| err.contains(m)) {
        return Class::Allocation;
    }
    match ran.status {
        Some(101) => Class::Panic,
        None => Class::Crash,
        Some(0) => exited_0(case, ran),
        Some(status) => refused(case, status, err),
    }
}

/// An exit 0: right unless the input is known invalid or what it printed is not finite.
fn exited_0(case: &CmdCase, ran: &Ran) -> Class {
    if matches!(case.expect, Expect::Invalid { .. }) {
        return Class::AcceptedInvalid;
    }
    if has_non_finite(&ran.stdout) || ran.non_finite_file.is_some() {
        return Class::NonFiniteOutput;
    }
    Class::Pass
}

/// A non-zero status: a pass if it is a clear error and the input may be refused. The
/// error is the last line; notices (`lda: …`, `lda sensors: …`: what a long run is about to
/// do) may come before it.
fn refused(case: &CmdCase, status: i32, err: &str) -> Class {
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    let last = lines.last().copied().unwrap_or_default();
    let one_line = last.starts_with("lda: ") && lines.iter().all(|l| l.starts_with("lda"));
    match &case.expect {
        Expect::Valid => Class::RefusedValid,
        Expect::Invalid { marks, .. } => {
            let named = marks.iter().all(|m| last.contains(m.as_str()));
            if one_line && named && matches!(status, 2 | 4) {
                Class::Pass
            } else {
                Class::UnclearError
            }
        }
        Expect::Unknown if one_line && matches!(status, 2..=4) => Class::Pass,
        Expect::Unknown => Class::UnclearError,
    }
}

/// Save `case` as a reproducer `corpus/<class>--<name>.json`: label, arguments,
/// expectation and files (UTF-8 ones as text, the workspace's path in them as `{root}`;
/// others in hex), which [`load`] reads back.
pub fn save(corpus: &Path, class: Class, name: &str, case: &CmdCase) -> std::io::Result<PathBuf> {
    std::fs::create_dir_all(corpus)?;
    let root = crate::workspace().display().to_string();
    let (expect, marks) = match &case.expect {
        Expect::Valid => ("valid", Vec::new()),
        Expect::Invalid { marks, .. } => ("invalid", marks.clone()),
        Expect::Unknown => ("unknown", Vec::new()),
    };
    let mut files = serde_json::Map::new();
    for (file, bytes) in &case.files {
        let v = match std::str::from_utf8(bytes) {
            Ok(text) => serde_json::json!({ "text": text.replace(&root, "{root}") }),
            Err(_) => serde_json::json!({ "hex": hex(bytes) }),
        };
        files.insert(file.clone(), v);
    }
    let meta = serde_json::json!({
        "label": case.label, "args": case.args, "expect": expect, "marks": marks, "files": files,
    });
    let path = corpus.join(format!("{}--{name}.json", class.name()));
    std::fs::write(&path, serde_json::to_string_pretty(&meta)?)?;
    Ok(path)
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn unhex(text: &str) -> Option<Vec<u8>> {
    let digits = text.as_bytes();
    let pair = |p: &[u8]| u8::from_str_radix(std::str::from_utf8(p).ok()?, 16).ok();
    digits.chunks(2).map(pair).collect()
}

/// The reproducer saved by [`save`] at `path`.
pub fn load(path: &Path) -> Result<CmdCase, String> {
    let at = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    let text = std::fs::read_to_string(path).map_err(|e| at(&e))?;
    let meta: serde_json::Value = serde_json::from_str(&text).map_err(|e| at(&e))?;
    let strings = |key: &str| -> Vec<String> {
        let items = meta[key].as_array().cloned().unwrap_or_default();
        items
            .iter()
            .filter_map(|v| v.as_str().map(String::from))
            .collect()
    };
    let mut files = Vec::new();
    for (name, v) in meta["files"].as_object().into_iter().flatten() {
        let bytes = match (v["text"].as_str(), v["hex"].as_str()) {
            (Some(t), _) => Some(t.as_bytes().to_vec()),
            (None, Some(h)) => unhex(h),
            _ => None,
        };
        files.push((
            name.clone(),
            bytes.ok_or_else(|| at(&"a file is neither text nor hex"))?,
        ));
    }
    let marks = strings("marks");
    let marks: Vec<&str> = marks.iter().map(String::as_str).collect();
    let expect = match meta["expect"].as_str() {
        Some("valid") => Expect::Valid,
        Some("invalid") => Expect::invalid(&marks),
        _ => Expect::Unknown,
    };
    Ok(CmdCase {
        label: meta["label"].as_str().unwrap_or_default().to_string(),
        files,
        args: strings("args"),
        expect,
    })
}
