//! Progress on the console: the [`Console`] a command creates and hands to what prints.
//!
//! A command of several runs (`lda paper`) opens a session ([`Console::session`]): on a
//! terminal one overall bar over every run with the current run's bar beneath it, elsewhere
//! (a pipe, CI, `TERM=dumb`) one plain line per finished run on stderr (`[3/12]
//! paper-variable (runtime observers): done in 12.3 s`). A command of one run
//! ([`Console::single`]) draws its bar on a terminal only, after half a second, and is silent
//! elsewhere.

use crate::failure::stop_requested;
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use std::cell::Cell;
use std::time::Instant;

/// Where a command's progress and text go, decided once when the command starts.
pub struct Console {
    /// Whether bars are drawn (see [`bars_drawn`]).
    draw: bool,
    /// A command of several runs: its bars and counts.
    session: Option<Session>,
}

/// The runs of one command as one progress.
struct Session {
    /// On a terminal: where the bars are drawn, and the overall one (drawn first).
    bars: Option<(MultiProgress, ProgressBar)>,
    /// The command, e.g. `lda paper`.
    command: String,
    /// Runs expected (grows if more start).
    total: Cell<usize>,
    /// Runs started.
    started: Cell<usize>,
}

impl Console {
    /// The console of a command of one run (or none).
    pub fn single() -> Console {
        Console {
            draw: bars_drawn(),
            session: None,
        }
    }

    /// The console of `command`'s `total` runs (more may start: the count grows).
    pub fn session(command: &str, total: usize) -> Console {
        let draw = bars_drawn();
        let bars = draw.then(|| {
            let multi = MultiProgress::new();
            let overall = multi.add(fraction_bar(command));
            overall.set_length(1000 * total.max(1) as u64);
            (multi, overall)
        });
        let session = Session {
            bars,
            command: command.to_string(),
            total: Cell::new(total),
            started: Cell::new(0),
        };
        Console {
            draw,
            session: Some(session),
        }
    }

    /// Print `text` on stdout, clear of the bars where they are drawn.
    pub fn say(&self, text: &str) {
        if let Some((multi, _)) = self.session_bars() {
            // Off the screen until the next run draws them (see `RunProgress::finish`).
            let _ = multi.clear();
        }
        println!("{text}");
    }

    /// The runs started so far under a session (0 without one).
    pub fn runs_started(&self) -> usize {
        self.session.as_ref().map_or(0, |s| s.started.get())
    }

    /// Start showing the run (or step) `label`.
    pub fn start_run(&self, label: &str) -> RunProgress<'_> {
        let number = self.session.as_ref().map(|s| {
            let k = s.started.get() + 1;
            s.started.set(k);
            s.total.set(s.total.get().max(k));
            if let Some((_, overall)) = &s.bars {
                overall.set_length(1000 * s.total.get() as u64);
                overall.set_position(1000 * (k as u64 - 1));
                overall.set_message(format!("{}: run {k}/{}", s.command, s.total.get()));
            }
            k
        });
        RunProgress {
            console: self,
            label: label.to_string(),
            started: Instant::now(),
            bar: None,
            number,
        }
    }

    /// A bar of `len` items done (`{pos}/{len} runs`), where bars are drawn.
    pub fn count_bar(&self, label: &str, len: u64) -> Option<ProgressBar> {
        self.draw.then(|| {
            let b = ProgressBar::new(len);
            style(
                &b,
                "{msg} [{bar:40}] {pos}/{len} runs ({elapsed}, {eta} left)",
            );
            b.set_message(label.to_string());
            b
        })
    }

    /// The progress of reading the log `file`.
    pub fn read_progress(&self, file: &str) -> ReadProgress {
        ReadProgress {
            bar: None,
            label: format!("replay {file}"),
            started: Instant::now(),
            draw: self.draw,
        }
    }

    fn session_bars(&self) -> Option<&(MultiProgress, ProgressBar)> {
        self.session.as_ref().and_then(|s| s.bars.as_ref())
    }
}

impl Drop for Console {
    fn drop(&mut self) {
        if let Some((_, overall)) = self.session_bars() {
            overall.finish_and_clear();
        }
    }
}

/// What one run shows: its bar (at once under a session's bars, else after 0.5 s where
/// bars are drawn), the session's overall bar, and under a session without bars a plain
/// line when it ends.
pub struct RunProgress<'a> {
    console: &'a Console,
    label: String,
    started: Instant,
    bar: Option<ProgressBar>,
    /// Under a session: the run's number (1-based).
    number: Option<usize>,
}

impl RunProgress<'_> {
    /// The run is `f` (0 to 1) done.
    pub fn tick(&mut self, f: f64) {
        let f = f.clamp(0.0, 1.0);
        let multi = self.console.session_bars().map(|(m, _)| m);
        if self.console.draw
            && self.bar.is_none()
            && (multi.is_some() || self.started.elapsed().as_secs_f64() > 0.5)
        {
            let bar = fraction_bar(&format!("  {}", self.label));
            self.bar = Some(match multi {
                Some(m) => m.add(bar),
                None => bar,
            });
        }
        if let Some(b) = &self.bar {
            b.set_position((f * 1000.0) as u64);
        }
        if let (Some(k), Some((_, overall))) = (self.number, self.console.session_bars()) {
            overall.set_position(((k as f64 - 1.0 + f) * 1000.0) as u64);
        }
    }

    /// The run ended, well or not.
    pub fn finish(self, ok: bool) {
        let multi = self.console.session_bars().map(|(m, _)| m);
        if let Some(b) = &self.bar {
            b.finish_and_clear();
            if let Some(m) = multi {
                m.remove(b);
            }
        }
        // Between runs the bars are off the screen, so that what the command prints there
        // (its sections' notes) lands on clean lines; the next run draws them again.
        if let Some(m) = multi {
            let _ = m.clear();
        }
        if let (Some(k), Some(s), None) = (self.number, &self.console.session, multi) {
            // The total now: a later run may have raised it (it has not started yet).
            let total = s.total.get();
            let how = if ok {
                "done"
            } else if stop_requested() {
                "interrupted"
            } else {
                "failed"
            };
            eprintln!(
                "[{k}/{total}] {}: {how} in {:.1} s",
                self.label,
                self.started.elapsed().as_secs_f64()
            );
        }
    }
}

/// A bar of the log read, with the samples per second, where bars are drawn.
pub struct ReadProgress {
    bar: Option<ProgressBar>,
    label: String,
    started: Instant,
    draw: bool,
}

impl ReadProgress {
    /// `samples` read, `fraction` of the log (where known); `false` once a stop is asked.
    pub fn tick(&mut self, samples: u64, fraction: Option<f64>) -> bool {
        let elapsed = self.started.elapsed().as_secs_f64();
        if self.draw && self.bar.is_none() && elapsed > 0.5 {
            self.bar = Some(fraction_bar(&self.label));
        }
        if let Some(b) = &self.bar {
            b.set_position((fraction.unwrap_or(0.0) * 1000.0) as u64);
            let rate = samples as f64 / elapsed.max(1e-9);
            b.set_message(format!("{}: {samples} samples, {rate:.3e}/s", self.label));
        }
        !stop_requested()
    }

    /// The log is read (or the replay failed).
    pub fn done(&mut self) {
        if let Some(b) = self.bar.take() {
            b.finish_and_clear();
        }
    }
}

/// Whether progress bars are drawn: on a terminal, not in CI (`CI` set) or with `TERM=dumb`.
fn bars_drawn() -> bool {
    use std::io::IsTerminal;
    std::io::stderr().is_terminal()
        && std::env::var_os("CI").is_none()
        && std::env::var_os("TERM").is_none_or(|t| t != "dumb")
}

/// A bar of the fraction done (in thousandths), with its label and the time left.
fn fraction_bar(label: &str) -> ProgressBar {
    let b = ProgressBar::new(1000);
    style(&b, "{msg} [{bar:40}] {percent}% ({elapsed}, {eta} left)");
    b.set_message(label.to_string());
    b
}

fn style(bar: &ProgressBar, template: &str) {
    if let Ok(style) = ProgressStyle::with_template(template) {
        bar.set_style(style);
    }
}
