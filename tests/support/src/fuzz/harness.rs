//! Running one fuzz case: under `catch_unwind` (a panic becomes a finding with its input), under
//! a watchdog (a case past [`HANG_BOUND`] prints its input and aborts the process: a hung
//! thread cannot be unwound), timed (cases past [`SLOW_BOUND`] are noted, not failed).

use std::cell::{Cell, RefCell};
use std::collections::HashMap;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, OnceLock};
use std::time::{Duration, Instant};

/// A case that runs longer than this is a hang: the watchdog aborts the process. Generous, so
/// that a loaded CI machine does not abort a slow but finite case.
pub const HANG_BOUND: Duration = Duration::from_secs(10);

/// A case that runs longer than this is noted as slow in the summary.
pub const SLOW_BOUND: Duration = Duration::from_secs(1);

/// The hang bound in milliseconds: 0 until first read, then [`HANG_BOUND`] or
/// `LDA_FUZZ_HANG_S` seconds (the test of the watchdog shortens it), or what
/// [`set_hang_bound`] set.
static BOUND_MS: AtomicU64 = AtomicU64::new(0);

/// The bound past which a case counts as hung.
fn hang_bound() -> Duration {
    let ms = BOUND_MS.load(Ordering::Relaxed);
    if ms > 0 {
        return Duration::from_millis(ms);
    }
    let bound = std::env::var("LDA_FUZZ_HANG_S")
        .ok()
        .and_then(|s| s.parse().ok())
        .map_or(HANG_BOUND, Duration::from_secs_f64);
    BOUND_MS.store(bound.as_millis().max(1) as u64, Ordering::Relaxed);
    bound
}

/// Let cases run for up to `bound` before the watchdog aborts (for the test that times the
/// slow seeds, which are slow on purpose).
pub fn set_hang_bound(bound: Duration) {
    BOUND_MS.store(bound.as_millis().max(1) as u64, Ordering::Relaxed);
}

/// One running case, as the watchdog sees it.
struct Running {
    started: Instant,
    label: String,
    input: Vec<u8>,
}

/// Write `input` in full into the folder `LDA_FUZZ_OUT` (if set) as `<what>-<n>.bin`, so that
/// a slow or hanging case can be replayed; the path written, if any.
pub fn dump(what: &str, input: &[u8]) -> Option<PathBuf> {
    static NEXT: AtomicU64 = AtomicU64::new(0);
    let dir = PathBuf::from(std::env::var_os("LDA_FUZZ_OUT")?);
    std::fs::create_dir_all(&dir).ok()?;
    let n = NEXT.fetch_add(1, Ordering::Relaxed);
    let path = dir.join(format!("{what}-{}-{n}.bin", std::process::id()));
    std::fs::write(&path, input).ok()?;
    Some(path)
}

/// The cases running now (the tests of a binary run in parallel threads), by ticket.
fn running() -> &'static Mutex<HashMap<u64, Running>> {
    static RUNNING: OnceLock<Mutex<HashMap<u64, Running>>> = OnceLock::new();
    RUNNING.get_or_init(|| {
        std::thread::spawn(watch);
        Mutex::new(HashMap::new())
    })
}

/// The watchdog thread: every 50 ms, abort if a case has run past the hang bound.
fn watch() {
    loop {
        std::thread::sleep(Duration::from_millis(50));
        let bound = hang_bound();
        let table = running().lock().unwrap_or_else(|p| p.into_inner());
        if let Some(r) = table.values().find(|r| r.started.elapsed() > bound) {
            let saved = dump("hang", &r.input).map(|p| format!(" (saved in {})", p.display()));
            eprintln!(
                "fuzz: HANG: {} ran longer than {bound:?}{}; input:\n{}",
                r.label,
                saved.unwrap_or_default(),
                printable(&r.input)
            );
            std::process::abort();
        }
    }
}

/// Removes its case from the watchdog's table when the case ends (also by a panic).
struct Ticket(u64);

impl Ticket {
    fn new(label: &str, input: &[u8]) -> Ticket {
        static NEXT: AtomicU64 = AtomicU64::new(0);
        let id = NEXT.fetch_add(1, Ordering::Relaxed);
        let entry = Running {
            started: Instant::now(),
            label: label.to_string(),
            input: input.to_vec(),
        };
        running()
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .insert(id, entry);
        Ticket(id)
    }
}

impl Drop for Ticket {
    fn drop(&mut self) {
        running()
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .remove(&self.0);
    }
}

/// A case noted as slow: what ran, how long, on which input.
#[derive(Debug, Clone)]
pub struct Slow {
    /// The reader stage and the case's label.
    pub label: String,
    /// How long it took.
    pub took: Duration,
    /// The input (as printed by [`printable`]).
    pub input: String,
}

/// Every slow case of this test binary.
pub fn slow_cases() -> &'static Mutex<Vec<Slow>> {
    static SLOW: OnceLock<Mutex<Vec<Slow>>> = OnceLock::new();
    SLOW.get_or_init(|| Mutex::new(Vec::new()))
}

thread_local! {
    /// Set while this thread runs a guarded case, whose panics the hook records quietly.
    static GUARDED: Cell<bool> = const { Cell::new(false) };
    /// Where the last guarded panic of this thread happened.
    static PANIC_AT: RefCell<Option<String>> = const { RefCell::new(None) };
}

/// A panic hook that records where a guarded case panicked (instead of printing it and its
/// backtrace once per shrinking step) and leaves every other panic to the default hook.
fn install_hook() {
    static INSTALLED: OnceLock<()> = OnceLock::new();
    INSTALLED.get_or_init(|| {
        let default = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if GUARDED.with(Cell::get) {
                let at = info.location().map(|l| l.to_string());
                PANIC_AT.with(|p| *p.borrow_mut() = at);
            } else {
                default(info);
            }
        }));
    });
}

/// Run `f` on a case: `Err` saying where and with what message it panicked, if it does. The
/// watchdog aborts the process if it hangs; a run longer than [`SLOW_BOUND`] is recorded in
/// [`slow_cases`].
pub fn guarded<T>(label: &str, input: &[u8], f: impl FnOnce() -> T) -> Result<T, String> {
    install_hook();
    let ticket = Ticket::new(label, input);
    let started = Instant::now();
    GUARDED.with(|g| g.set(true));
    let result = catch_unwind(AssertUnwindSafe(f));
    GUARDED.with(|g| g.set(false));
    let took = started.elapsed();
    drop(ticket);
    if took > SLOW_BOUND {
        let saved = dump("slow", input).map(|p| format!(" (saved in {})", p.display()));
        let slow = Slow {
            label: format!("{label}{}", saved.unwrap_or_default()),
            took,
            input: printable(input),
        };
        eprintln!("fuzz: slow ({took:?}): {}", slow.label);
        slow_cases()
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .push(slow);
    }
    result.map_err(|payload| {
        let at = PANIC_AT.with(|p| p.borrow_mut().take()).unwrap_or_default();
        format!(
            "{label} panicked at {at}: {}",
            panic_message(payload.as_ref())
        )
    })
}

/// The message of a panic payload (`panic!` gives a `&str` or a `String`).
fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "(a panic without a message)".to_string()
    }
}

/// The input as text for a report: UTF-8 as is (long inputs shortened in the middle), other
/// bytes escaped.
pub fn printable(input: &[u8]) -> String {
    const KEEP: usize = 4000;
    let text = match std::str::from_utf8(input) {
        Ok(text) => text.to_string(),
        Err(_) => format!("(not UTF-8) {}", input.escape_ascii()),
    };
    let chars: Vec<char> = text.chars().collect();
    if chars.len() <= KEEP {
        return text;
    }
    let head: String = chars[..KEEP / 2].iter().collect();
    let tail: String = chars[chars.len() - KEEP / 2..].iter().collect();
    format!(
        "{head}\n… ({} characters left out) …\n{tail}",
        chars.len() - KEEP
    )
}
