//! The sample times of a log turned into the observers' steps.
//!
//! The step is the difference of two time stamps, $\Delta t_k = t_k - t_{k-1}$, so that
//! irregular sampling and rate changes are followed as they are. A difference that agrees
//! with the reference step (the last regular one) to the rounding of the time stamps,
//! $|\Delta t_k - \Delta t_{\mathrm{ref}}| \le 4\,\varepsilon \max(|t_k|, |t_{k-1}|)$, is
//! that step: it is the same rate, and a log of $t_k = k\,\Delta t$ replays with exactly
//! $\Delta t$.
//!
//! With a reference step, and $F = 10$:
//! - a step longer than the limit $L$ is a gap ([`Step::Gap`]), $L$ = `gap_s` where the
//!   mapping gives it, else $F\,\Delta t_{\mathrm{ref}}$;
//! - a step shorter than $\Delta t_{\mathrm{ref}} / F$ is refused as a near-duplicate time
//!   stamp ([`TimingError::TooClose`]): a sample $0.1\,\mu s$ after the one before in a
//!   20 kHz log is a duplicated sample with jitter, not a rate of 10 MHz, and taken as the
//!   reference it would make every later step a gap.
//!
//! A gap ends the reference: the first step after it is taken as it is (no gap, no
//! near-duplicate test) and becomes the new reference, exactly as the first step of the
//! log does. So one odd step never makes every later step a gap.
//!
//! `gap_s` must be at least the log's step: where the first step of the log is already
//! longer than `gap_s`, every step would be a gap and the observers would never advance
//! (under `hold` they would step by nothing), so the replay is refused
//! ([`TimingError::GapBelowStep`]). A time stamp that is not finite, repeats the one
//! before, or goes back is an error naming its row.

/// Why a time stamp cannot be replayed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TimingError {
    /// The time is NaN or infinite.
    #[error("row {row}: the time stamp is {t}")]
    NotFinite {
        /// 1-based row.
        row: u64,
        /// The value.
        t: f64,
    },
    /// The same time as the row before.
    #[error("row {row}: the time stamp {t} s repeats the one before (a duplicated sample)")]
    Duplicate {
        /// 1-based row.
        row: u64,
        /// The time.
        t: f64,
    },
    /// Later than the row before by far less than the step.
    #[error(
        "row {row}: the time stamp {t} s is only {dt:e} s after the one before, less than a \
         tenth of the log's step {reference:e} s (a duplicated sample with jitter); remove \
         the row"
    )]
    TooClose {
        /// 1-based row.
        row: u64,
        /// The time.
        t: f64,
        /// Its step.
        dt: f64,
        /// The reference step.
        reference: f64,
    },
    /// `gap_s` is shorter than the log's first step: every step would be a gap.
    #[error(
        "row {row}: the log's step {dt:e} s is longer than $.timing.gap_s = {gap_s:e} s, so \
         every step would be a gap; gap_s must be at least the log's step"
    )]
    GapBelowStep {
        /// 1-based row.
        row: u64,
        /// The step.
        dt: f64,
        /// The limit.
        gap_s: f64,
    },
    /// Earlier than the row before.
    #[error("row {row}: the time stamp {t} s goes back from {previous} s of the row before")]
    Backwards {
        /// 1-based row.
        row: u64,
        /// The time.
        t: f64,
        /// The time before.
        previous: f64,
    },
}

/// What one time stamp is to the observers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Step {
    /// The first sample: the observers start on it.
    First,
    /// The next sample, `dt` after the last.
    Regular(f64),
    /// The next sample after a gap (a step longer than the limit).
    Gap {
        /// The gap (s).
        length: f64,
        /// The last regular step before it (`None`: there was none).
        before: Option<f64>,
    },
}

/// A step ten times the reference is a gap where no limit is set; a tenth of it, a
/// near-duplicate.
const GAP_FACTOR: f64 = 10.0;

/// The time stamps seen so far.
#[derive(Debug, Clone)]
pub struct Clock {
    last: Option<f64>,
    /// The last regular step (what `hold` steps with).
    dt: Option<f64>,
    /// Whether `dt` is the reference (false at the start and after a gap).
    reference: bool,
    gap_s: Option<f64>,
}

impl Clock {
    /// A clock with the gap limit `gap_s` (`None`: ten times the reference step).
    pub fn new(gap_s: Option<f64>) -> Clock {
        Clock {
            last: None,
            dt: None,
            reference: false,
            gap_s,
        }
    }

    /// The step to the sample at `t` (row `row`, for errors).
    ///
    /// # Errors
    /// `t` is not finite, not after the time before, a near-duplicate of it, or the
    /// log's first step is longer than `gap_s`.
    pub fn next(&mut self, t: f64, row: u64) -> Result<Step, TimingError> {
        if !t.is_finite() {
            return Err(TimingError::NotFinite { row, t });
        }
        let Some(previous) = self.last else {
            self.last = Some(t);
            return Ok(Step::First);
        };
        if t == previous {
            return Err(TimingError::Duplicate { row, t });
        }
        if t < previous {
            return Err(TimingError::Backwards { row, t, previous });
        }
        let mut dt = t - previous;
        let reference = self.dt.filter(|_| self.reference);
        if let Some(r) = reference {
            let rounding = 4.0 * f64::EPSILON * t.abs().max(previous.abs());
            if (dt - r).abs() <= rounding {
                dt = r;
            } else if dt < r / GAP_FACTOR {
                return Err(TimingError::TooClose {
                    row,
                    t,
                    dt,
                    reference: r,
                });
            }
        }
        self.last = Some(t);
        let limit = match (self.gap_s, reference) {
            (Some(g), _) => Some(g),
            (None, r) => r.map(|r| GAP_FACTOR * r),
        };
        if let Some(l) = limit.filter(|&l| dt > l) {
            if self.dt.is_none() {
                return Err(TimingError::GapBelowStep { row, dt, gap_s: l });
            }
            self.reference = false;
            return Ok(Step::Gap {
                length: dt,
                before: self.dt,
            });
        }
        (self.dt, self.reference) = (Some(dt), true);
        Ok(Step::Regular(dt))
    }

    /// The last regular step (`None` before the second sample).
    pub fn dt(&self) -> Option<f64> {
        self.dt
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_regular_log_replays_with_its_exact_step() {
        let dt = 1.0 / 20_000.0;
        let mut c = Clock::new(None);
        assert_eq!(c.next(0.0, 1), Ok(Step::First));
        for k in 1..700_000u64 {
            // t = k·dt is what the simulation records; its differences are dt to an ulp.
            assert_eq!(
                c.next(k as f64 * dt, k + 1),
                Ok(Step::Regular(dt)),
                "k = {k}"
            );
        }
    }

    #[test]
    fn gaps_rate_changes_and_bad_stamps() {
        let mut c = Clock::new(None);
        c.next(0.0, 1).ok();
        assert_eq!(c.next(0.001, 2), Ok(Step::Regular(0.001)));
        // Half the rate: a new step, no gap.
        assert_eq!(c.next(0.003, 3), Ok(Step::Regular(0.002)));
        // 0.5 s > 10 × 2 ms: a gap; the step before is kept.
        assert!(
            matches!(c.next(0.503, 4), Ok(Step::Gap { length, before: Some(b) }) if (length - 0.5).abs() < 1e-12 && b == 0.002)
        );
        assert_eq!(c.dt(), Some(0.002));
        assert_eq!(
            c.next(0.503, 5),
            Err(TimingError::Duplicate { row: 5, t: 0.503 })
        );
        assert!(matches!(
            c.next(0.2, 6),
            Err(TimingError::Backwards { row: 6, .. })
        ));
        assert!(matches!(
            c.next(f64::NAN, 7),
            Err(TimingError::NotFinite { row: 7, .. })
        ));
        let mut limited = Clock::new(Some(0.05));
        limited.next(0.0, 1).ok();
        // The log's first step is already past gap_s: every step would be a gap.
        assert_eq!(
            limited.next(0.06, 2),
            Err(TimingError::GapBelowStep {
                row: 2,
                dt: 0.06,
                gap_s: 0.05
            })
        );
    }

    #[test]
    fn a_gap_ends_the_reference_step() {
        // 1 kHz, a gap of 1 s, then 2 kHz: the first step after the gap is the new
        // reference, and the ones after it are regular (not gaps, not near-duplicates of
        // the 1 ms step).
        let mut c = Clock::new(None);
        c.next(0.0, 1).ok();
        assert_eq!(c.next(0.001, 2), Ok(Step::Regular(0.001)));
        assert!(matches!(c.next(1.001, 3), Ok(Step::Gap { .. })));
        let mut t = 1.001;
        for row in 4..100 {
            t += 0.0005;
            let step = c.next(t, row);
            assert!(
                matches!(step, Ok(Step::Regular(dt)) if (dt - 0.0005).abs() < 1e-12),
                "row {row}: {step:?}"
            );
        }
        // With gap_s: the same.
        let mut g = Clock::new(Some(0.01));
        g.next(0.0, 1).ok();
        g.next(0.001, 2).ok();
        assert!(matches!(g.next(0.5, 3), Ok(Step::Gap { before: Some(b), .. }) if b == 0.001));
        assert!(matches!(g.next(0.5001, 4), Ok(Step::Regular(_))));
    }

    #[test]
    fn a_near_duplicate_time_stamp_is_refused_with_its_row() {
        let dt = 5e-5;
        let mut c = Clock::new(None);
        for k in 0..10u64 {
            c.next(k as f64 * dt, k + 1).ok();
        }
        // 0.1 µs after row 10: a tenth of 50 µs is 5 µs.
        let t = 9.0 * dt + 1e-7;
        match c.next(t, 11) {
            Err(TimingError::TooClose { row, reference, .. }) => {
                assert_eq!((row, reference), (11, dt));
            }
            other => panic!("{other:?}"),
        }
        // Just over a tenth of the step is a rate change, not a duplicate.
        let mut c = Clock::new(None);
        c.next(0.0, 1).ok();
        c.next(0.001, 2).ok();
        assert!(matches!(c.next(0.001 + 1.1e-4, 3), Ok(Step::Regular(_))));
    }
}
