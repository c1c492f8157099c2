//! Hostile logs to `lda replay` (issue 28): corrupt Parquet and MCAP files, logs that are
//! not regular files, logs without samples. Each is an input error (status 2, one line
//! `lda: …` naming the file), never a panic (101), a hang or an allocation of what a corrupt
//! length claims. Every run has a deadline and a bounded address space (`ulimit -v`).
#![cfg(unix)]

use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

use crate::cli::{has, input_error, s, Run, Scratch};
use lda_test_support::logs;

const MODEL: &str = "models/servo.json";
const MAP: &str = "models/mappings/servo-columns.json";
/// The mapping of MCAP logs (columns `<topic>.<field>`).
const MCAP_MAP: &str = "models/mappings/servo-trace-mcap.json";
/// Longer than any run here takes; a run still going then is taken to hang.
const DEADLINE: Duration = Duration::from_secs(120);

/// `lda replay MODEL log --map MAP --out …` with its address space limited to `limit_kb`
/// (`ulimit -v`): an allocation of what a corrupt length claims fails there and aborts the
/// run, which the callers see as a status other than 2. (Peak RSS from `wait4` is no measure
/// here: a child's counts the test process's own at the moment it was spawned.)
fn replay(scratch: &Scratch, log: &Path, limit_kb: u64) -> Run {
    let out = s(&scratch.path("out"));
    let map = if log.extension().is_some_and(|e| e == "mcap") {
        MCAP_MAP
    } else {
        MAP
    };
    let mut cmd = std::process::Command::new("sh");
    cmd.arg("-c")
        .arg(format!("ulimit -v {limit_kb} && exec \"$0\" \"$@\""))
        .arg(env!("CARGO_BIN_EXE_lda"))
        .args(["replay", MODEL, &s(log), "--map", map, "--out", &out])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env_remove("RUST_BACKTRACE")
        .env_remove("RUST_LIB_BACKTRACE")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    let mut child = cmd.spawn().expect("cannot run sh");
    let out_thread = drain(child.stdout.take());
    let err_thread = drain(child.stderr.take());
    let status = wait_within_deadline(&mut child);
    Run {
        status,
        stdout: out_thread.join().unwrap_or_default(),
        stderr: err_thread.join().unwrap_or_default(),
    }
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

/// Waits for `child`, killing it at the deadline: its exit code (None if a signal ended it).
fn wait_within_deadline(child: &mut std::process::Child) -> Option<i32> {
    let started = Instant::now();
    loop {
        if let Some(status) = child.try_wait().expect("wait for lda") {
            return status.code();
        }
        if started.elapsed() > DEADLINE {
            let _ = child.kill();
            panic!("lda replay ran past its deadline (blocked?)");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Asserts an input error naming `log` and containing `parts`, within `max_kb` of address
/// space (a whole replay of 6·10⁴ samples runs within 200 MB).
#[track_caller]
fn refused(scratch: &Scratch, log: &Path, parts: &[&str], max_kb: u64) -> String {
    let run = replay(scratch, log, max_kb);
    let line = input_error(&run);
    has(&line, &[&s(log)]);
    has(&line, parts);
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
        let run = replay(&scratch, &bad, 400_000);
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

/// The start of an MCAP file written by hand: the magic and a header record (empty profile
/// and library).
fn mcap_with_header() -> Vec<u8> {
    let mut bytes = b"\x89MCAP0\r\n".to_vec();
    bytes.push(0x01);
    bytes.extend_from_slice(&8u64.to_le_bytes());
    bytes.extend_from_slice(&[0; 8]);
    bytes
}

/// An MCAP file written by hand: the magic, a header record (empty profile and library),
/// then a message record claiming 2³⁰ bytes, of which 64 follow. Reading it must not take
/// the 1 GiB it claims (its address space is bounded at 200 MB).
#[test]
fn an_mcap_record_claiming_a_gigabyte_is_refused_in_little_memory() {
    let scratch = Scratch::new();
    let mut bytes = mcap_with_header();
    let at = bytes.len();
    bytes.push(0x05);
    bytes.extend_from_slice(&(1u64 << 30).to_le_bytes());
    bytes.extend_from_slice(&[0; 64]);
    let log = scratch.path("huge.mcap");
    std::fs::write(&log, &bytes).expect("write");
    let line = refused(&scratch, &log, &["claims 1073741824 bytes"], 200_000);
    has(&line, &[&format!("byte {at}")]);
}

/// Found by the cargo-fuzz target `mcap`: an attachment record of 24 bytes whose name claims
/// 2³² − 1 bytes, which the `mcap` crate reserved before reading (an abort in bounded
/// memory). Every record's strings are now checked against the record before it is parsed.
#[test]
fn an_attachment_name_claiming_four_gigabytes_is_refused_in_little_memory() {
    let scratch = Scratch::new();
    let mut bytes = mcap_with_header();
    let at = bytes.len();
    bytes.push(0x09);
    bytes.extend_from_slice(&24u64.to_le_bytes());
    bytes.extend_from_slice(&[0; 16]);
    bytes.extend_from_slice(&u32::MAX.to_le_bytes());
    bytes.extend_from_slice(&[0; 4]);
    // A message after it, so that the walk is not cut short before the record is read.
    bytes.push(0x05);
    bytes.extend_from_slice(&22u64.to_le_bytes());
    bytes.extend_from_slice(&[0; 22]);
    let log = scratch.path("attachment.mcap");
    std::fs::write(&log, &bytes).expect("write");
    let line = refused(&scratch, &log, &["claims 4294967295 bytes"], 200_000);
    has(&line, &[&format!("byte {at}")]);
}
