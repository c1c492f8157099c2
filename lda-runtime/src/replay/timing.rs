//! The sample times of a log turned into the observers' steps.
//!
//! The step is the difference of two time stamps, $\Delta t_k = t_k - t_{k-1}$, so that
//! irregular sampling and rate changes are followed as they are. A difference that agrees
//! with the step before it to the rounding of the time stamps themselves,
//! $|\Delta t_k - \Delta t_{k-1}| \le 4\,\varepsilon \max(|t_k|, |t_{k-1}|)$, keeps that step:
//! it is the same rate, and a log of $t_k = k\,\Delta t$ replays with exactly $\Delta t$.
//! A step longer than the gap limit is a gap ([`Step::Gap`]); a time stamp that is not
//! finite, repeats the one before, or goes back is an error naming its row.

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
        /// The step before it (`None`: the gap is the log's first step).
        before: Option<f64>,
    },
}

/// A step ten times the one before it is a gap where no limit is set.
const GAP_FACTOR: f64 = 10.0;

/// The time stamps seen so far.
#[derive(Debug, Clone)]
pub struct Clock {
    last: Option<f64>,
    dt: Option<f64>,
    gap_s: Option<f64>,
}

impl Clock {
    /// A clock with the gap limit `gap_s` (`None`: ten times the step before).
    pub fn new(gap_s: Option<f64>) -> Clock {
        Clock {
            last: None,
            dt: None,
            gap_s,
        }
    }

    /// The step to the sample at `t` (row `row`, for errors).
    ///
    /// # Errors
    /// `t` is not finite, or not after the time before.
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
        self.last = Some(t);
        let mut dt = t - previous;
        let rounding = 4.0 * f64::EPSILON * t.abs().max(previous.abs());
        if let Some(p) = self.dt.filter(|p| (dt - p).abs() <= rounding) {
            dt = p;
        }
        let limit = self.gap_s.or(self.dt.map(|p| GAP_FACTOR * p));
        if limit.is_some_and(|l| dt > l) {
            return Ok(Step::Gap {
                length: dt,
                before: self.dt,
            });
        }
        self.dt = Some(dt);
        Ok(Step::Regular(dt))
    }

    /// The step before the last gap or the last step (`None` before the second sample).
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
        assert!(matches!(
            limited.next(0.06, 2),
            Ok(Step::Gap { before: None, .. })
        ));
    }
}
