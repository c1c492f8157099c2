//! Hostile logs to `lda replay` (issue 28): corrupt Parquet and MCAP files, logs that are
//! not regular files, logs without samples. Each is an input error (status 2, one line
//! `lda: …` naming the file), never a panic (101), a hang or an allocation of what a corrupt
//! length claims. Every run has a deadline, and its peak memory is measured (`wait4`).
#![cfg(unix)]

use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

use crate::cli::{command, has, input_error, s, Run, Scratch};
use lda_test_support::logs;

const MODEL: &str = "models/servo.json";
const MAP: &str = "models/mappings/servo-columns.json";
/// The mapping of MCAP logs (columns `<topic>.<field>`).
const MCAP_MAP: &str = "models/mappings/servo-trace-mcap.json";
/// Longer than any run here takes; a run still going then is taken to hang.
const DEADLINE: Duration = Duration::from_secs(120);

/// `lda replay MODEL log --map MAP --out …`: the run and its peak resident memory in kB.
fn replay(scratch: &Scratch, log: &Path) -> (Run, u64) {
    let out = s(&scratch.path("out"));
    let mut cmd = command();
    let map = if log.extension().is_some_and(|e| e == "mcap") {
        MCAP_MAP
    } else {
        MAP
    };
    cmd.args(["replay", MODEL, &s(log), "--map", map, "--out", &out])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    let mut child = cmd.spawn().expect("cannot run the lda binary");
    let out_thread = drain(child.stdout.take());
    let err_thread = drain(child.stderr.take());
    let (status, max_rss_kb) = wait_with_rusage(&mut child);
    let run = Run {
        status,
        stdout: out_thread.join().unwrap_or_default(),
        stderr: err_thread.join().unwrap_or_default(),
    };
    (run, max_rss_kb)
}

/// Reads `pipe` to its end on a thread (so that a full pipe cannot block the child).
fn drain<R: std::io::Read + Send + 'static>(pipe: Option<R>) -> std::thread::JoinHandle<String> {
    std::thread::spawn(move || {
        let mut text = String::new();
        if let Some(mut p) = pipe {
            let _ = p.read_to_string(&mut text);
        }
        text
    })
}

/// Waits for `child` (killing it at the deadline): its exit status and peak resident memory.
fn wait_with_rusage(child: &mut std::process::Child) -> (Option<i32>, u64) {
    let started = Instant::now();
    let pid = child.id() as libc::pid_t;
    loop {
        let mut status = 0;
        // SAFETY: a zeroed rusage is valid; wait4 fills it for the child it reaps.
        let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
        // SAFETY: reaps only this test's own child.
        let got = unsafe { libc::wait4(pid, &mut status, libc::WNOHANG, &mut usage) };
        if got == pid {
            let code = libc::WIFEXITED(status).then(|| libc::WEXITSTATUS(status));
            return (code, u64::try_from(usage.ru_maxrss).unwrap_or(0));
        }
        if started.elapsed() > DEADLINE {
            let _ = child.kill();
            panic!("lda replay ran past its deadline (blocked?)");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Asserts an input error naming `log` and containing `parts`, within `max_kb` of memory.
#[track_caller]
fn refused(scratch: &Scratch, log: &Path, parts: &[&str], max_kb: u64) -> String {
    let (run, kb) = replay(scratch, log);
    let line = input_error(&run);
    has(&line, &[&s(log)]);
    has(&line, parts);
    assert!(kb < max_kb, "{kb} kB resident at peak: {line}");
    eprintln!("{kb} kB resident at peak: {line}");
    line
}

#[test]
fn corrupt_parquet_footers_are_input_errors() {
    let scratch = Scratch::new();
    let log = scratch.path("servo.parquet");
    logs::write_parquet(&log, 50).expect("write the log");
    let bytes = std::fs::read(&log).expect("read the log");
    let n = bytes.len();
    let meta = u32::from_le_bytes(bytes[n - 8..n - 4].try_into().expect("4 bytes")) as usize;
    let bad = scratch.path("bad.parquet");
    // Every 7th byte of the footer, flipped: each run either replays or refuses, never panics.
    for at in (n - 8 - meta..n).step_by(7) {
        let mut b = bytes.clone();
        b[at] ^= 0xff;
        std::fs::write(&bad, &b).expect("write");
        let (run, _) = replay(&scratch, &bad);
        assert!(
            matches!(run.status, Some(0) | Some(2)) && !run.stderr.contains("panicked"),
            "byte {at}: {:?} {}",
            run.status,
            run.stderr
        );
    }
    std::fs::write(&bad, &bytes[..n - 3]).expect("write");
    refused(&scratch, &bad, &["Parquet"], 200_000);
}

#[cfg(unix)]
#[test]
fn logs_that_are_not_regular_files_are_refused() {
    let scratch = Scratch::new();
    let zero = scratch.path("zero.csv");
    std::os::unix::fs::symlink("/dev/zero", &zero).expect("symlink");
    refused(
        &scratch,
        &zero,
        &["a character device", "regular file"],
        200_000,
    );
    let fifo = scratch.path("fifo.parquet");
    let made = std::process::Command::new("mkfifo").arg(&fifo).status();
    if made.is_ok_and(|s| s.success()) {
        refused(&scratch, &fifo, &["a FIFO", "regular file"], 200_000);
    }
    let dir = scratch.path("dir.mcap");
    std::fs::create_dir(&dir).expect("dir");
    refused(&scratch, &dir, &["a directory"], 200_000);
}

#[test]
fn a_log_without_samples_is_refused() {
    let scratch = Scratch::new();
    let log = scratch.path("header.csv");
    std::fs::write(&log, format!("{}\n", logs::COLUMNS.join(","))).expect("write");
    refused(&scratch, &log, &["no samples"], 200_000);
}

/// An MCAP file written by hand: the magic, a header record (empty profile and library),
/// then a message record claiming 2³⁰ bytes, of which 64 follow. Reading it must not take
/// the 1 GiB it claims (the peak is bounded at 200 MB, the binary itself takes some 10).
#[test]
fn an_mcap_record_claiming_a_gigabyte_is_refused_in_little_memory() {
    let scratch = Scratch::new();
    let mut bytes = b"\x89MCAP0\r\n".to_vec();
    bytes.push(0x01);
    bytes.extend_from_slice(&8u64.to_le_bytes());
    bytes.extend_from_slice(&[0; 8]);
    let at = bytes.len();
    bytes.push(0x05);
    bytes.extend_from_slice(&(1u64 << 30).to_le_bytes());
    bytes.extend_from_slice(&[0; 64]);
    let log = scratch.path("huge.mcap");
    std::fs::write(&log, &bytes).expect("write");
    let line = refused(&scratch, &log, &["claims 1073741824 bytes"], 200_000);
    has(&line, &[&format!("byte {at}")]);
}
