//! How a command fails, and the exit status each kind gives (documented in `lda --help`).
//! The libraries' errors say what went wrong; which of them is bad input, a failed write,
//! a numerical failure or a stop is decided here, once for each error type.

use lda_runtime::campaign::CampaignError;
use lda_runtime::out::staging::StagingError;
use lda_runtime::predict::prediction::PredictionError;
use lda_runtime::replay::run::ReplayError;
use lda_runtime::run::simulate::{ErrorClass, RunError};
use std::sync::atomic::{AtomicBool, Ordering};

/// Exit status of bad input: a file, an option or a scenario that cannot be used.
pub const INPUT: u8 = 2;
/// Exit status of an I/O failure: an output that cannot be written.
pub const IO: u8 = 3;
/// Exit status of a numerical failure: values that stopped being finite.
pub const NUMERICAL: u8 = 4;
/// Exit status of a run stopped by SIGINT or SIGTERM (128 + 2, as shells report).
pub const INTERRUPTED: u8 = 130;

/// A failed command: its message and kind.
#[derive(Debug)]
pub enum Failure {
    /// Bad input (status 2).
    Input(String),
    /// An output could not be written (status 3).
    Io(String),
    /// The numbers of a run stopped meaning anything (status 4).
    Numerical(String),
    /// Stopped by a signal (status 130); nothing was written.
    Interrupted,
}

impl Failure {
    /// Bad input, told by `e`.
    pub fn input(e: impl std::fmt::Display) -> Failure {
        Failure::Input(e.to_string())
    }

    /// An output that could not be written, told by `e`.
    pub fn io(e: impl std::fmt::Display) -> Failure {
        Failure::Io(e.to_string())
    }

    /// The exit status.
    pub fn status(&self) -> u8 {
        match self {
            Failure::Input(_) => INPUT,
            Failure::Io(_) => IO,
            Failure::Numerical(_) => NUMERICAL,
            Failure::Interrupted => INTERRUPTED,
        }
    }

    /// The failure of the class a library gave its error.
    fn of_class(class: ErrorClass, e: &impl std::fmt::Display) -> Failure {
        match class {
            ErrorClass::Input => Failure::input(e),
            ErrorClass::Io => Failure::io(e),
            ErrorClass::Numerical => Failure::Numerical(e.to_string()),
            ErrorClass::Stopped => Failure::Interrupted,
        }
    }
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Failure::Input(m) | Failure::Io(m) | Failure::Numerical(m) => f.write_str(m),
            Failure::Interrupted => {
                f.write_str("interrupted; the output folder was left as it was")
            }
        }
    }
}

impl From<RunError> for Failure {
    fn from(e: RunError) -> Self {
        Failure::of_class(e.class(), &e)
    }
}

impl From<CampaignError> for Failure {
    fn from(e: CampaignError) -> Self {
        Failure::of_class(e.class(), &e)
    }
}

/// The analysis along an ideal run: the run's own class, else bad input.
impl From<PredictionError> for Failure {
    fn from(e: PredictionError) -> Self {
        match e {
            PredictionError::Run(run) => run.into(),
            analysis => Failure::input(analysis),
        }
    }
}

impl From<ReplayError> for Failure {
    fn from(e: ReplayError) -> Self {
        Failure::of_class(e.class(), &e)
    }
}

impl From<StagingError> for Failure {
    fn from(e: StagingError) -> Self {
        match e {
            StagingError::Io { .. } => Failure::io(e),
            _ => Failure::input(e),
        }
    }
}

// A static because a signal handler sets it: the one process-wide fact of the binary.
static STOP: AtomicBool = AtomicBool::new(false);

/// On SIGINT or SIGTERM, ask a command that `checks` (one that stages an output folder and
/// calls [`checkpoint`] between its pieces of work) to stop at its next check (it then removes
/// what it has staged); a second signal exits at once. Any other command (`derive`,
/// `isolability`, `sensors`, …: nothing staged, no check) exits at the first, so that one
/// signal (`timeout`, Ctrl-C) always ends a run. A closed stdout (`lda derive … | head`)
/// ends the process quietly, as it does other Unix tools, instead of a panic in `print!`.
pub fn handle_signals(checks: bool) {
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of SIGPIPE before any thread is started.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let _ = ctrlc::set_handler(move || {
        if STOP.swap(true, Ordering::SeqCst) || !checks {
            std::process::exit(i32::from(INTERRUPTED));
        }
    });
}

/// Whether a stop was asked for.
pub fn stop_requested() -> bool {
    STOP.load(Ordering::SeqCst)
}

/// `Err(Interrupted)` once a stop was asked for: called between the pieces of work.
pub fn checkpoint() -> Result<(), Failure> {
    if stop_requested() {
        Err(Failure::Interrupted)
    } else {
        Ok(())
    }
}
