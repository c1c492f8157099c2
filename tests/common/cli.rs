//! Running the `lda` binary from a test, from the package directory (so that `models/…`
//! resolves), with backtraces off so that stderr is what a user sees.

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
