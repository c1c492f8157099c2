//! The accuracy metrics of [`metrics`](crate::assess::metrics), computed online from a run replayed
//! sample by sample, in memory that does not grow with the number of samples.
//!
//! [`OnlineMetrics`] takes one sample at a time ([`OnlineMetrics::push`]) and gives, at the
//! end ([`OnlineMetrics::finish`]), one [`FaultMetrics`] per observer — with its
//! [`DetectionMetrics`] where the run decides alarms — equal to what
//! [`fault_metrics`](crate::assess::metrics::fault_metrics) and
//! [`detection_metrics`](crate::assess::metrics::detection_metrics) give for the same samples held
//! in memory. Every definition is the one of the [`metrics` module](crate::assess::metrics); only
//! the windows are not given but inferred, causally, from each fault's per-sample *active*
//! flag.
//!
//! # Windows
//!
//! A fault's window starts at the first sample where its flag becomes `true` (the onset
//! transition is that sample's time) and ends at the first sample where it becomes `false`
//! again (the end transition is that sample's time); a window still open after the last
//! sample ends at `+∞` ([`OnlineMetrics::windows`]). With these [`Window`]s the batch
//! functions see exactly the active samples the flags say.
//!
//! # Equivalence
//!
//! For observer `k` watching fault `f`, the metrics are
//! `fault_metrics(t, traces, opts)[f]` where `traces[f]` holds observer `k`'s estimate and
//! excited flag with fault `f`'s truth and windows, and `traces[j]` (`j ≠ f`) holds fault
//! `j`'s windows (its estimates do not matter); and `detection_metrics(t, windows_f, alarm_k,
//! alarms[k])`. All faults passed to [`OnlineMetrics::new`] are faults of the run (their
//! transitions, their activity for crosstalk, their onsets for `fault_free_max`), whether
//! an observer watches them or not; observers sharing a fault do not affect each other (in
//! a batch call their identical windows add nothing). The floating-point operations are
//! those of the batch code in the same order (the sum of squares too), so the results are
//! bit for bit the same, provided the sample times strictly increase.
//!
//! Causality holds because only the latest transition of a fault can put a sample near one
//! (`τ₁ < τ₂ <= t` and `t < τ₁ + settle_exclusion` imply `t < τ₂ + settle_exclusion`), and
//! a sample is before the first onset of any fault exactly when no fault has been active
//! yet.
//!
//! # Memory
//!
//! Per fault: its windows (two floats each). Per observer: a dozen counters, and per window
//! of its fault the state of `settle_s`, which needs the fault's `size`, known only at the
//! end: the first excited sample's time and a stack of the window's excited samples whose
//! error exceeds every later one's (its *strict suffix maxima*), each with the time of the
//! next excited sample. At the end, the latest sample out of the final band
//! `settle_band · size` is the topmost entry above it. Entries within the band of the size
//! seen so far are dropped as soon as they are pushed (the band only widens as `size`
//! grows, for `settle_band >= 0`), and a growing error pops the entries below it. So a
//! window holds about one entry per excited sample of its transient still out of the band
//! (a decaying error: each one may be the last one out of the final band), none for its
//! settled part; the worst case, an error decaying over the whole window without entering
//! the band, holds one entry per excited sample ([`OnlineMetrics::retained`] counts them).

use crate::assess::metrics::{
    error, magnitude, relative, DetectionMetrics, FaultMetrics, MetricOptions, Window,
};
use lda_kernel::Alarm;

/// The metrics of a replayed run, accumulated sample by sample; see the
/// [module documentation](self).
#[derive(Debug, Clone)]
pub struct OnlineMetrics {
    opts: MetricOptions,
    faults: Vec<FaultState>,
    observers: Vec<ObserverState>,
    /// Whether a fault has been active at some sample so far (ends `fault_free_max`).
    onset_seen: bool,
}

/// What one sample did to a fault's activity.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Change {
    None,
    Opened,
    Closed,
}

#[derive(Debug, Clone)]
struct FaultState {
    active: bool,
    change: Change,
    last_transition: Option<f64>,
    windows: Vec<Window>,
    size: f64,
}

#[derive(Debug, Clone)]
struct ObserverState {
    fault: usize,
    active: usize,
    samples: usize,
    sum_sq: f64,
    max_error: f64,
    crosstalk_abs: f64,
    fault_free_max: f64,
    settle: Vec<Settle>,
    detection: Option<Detection>,
}

/// The `settle_s` state of one window.
#[derive(Debug, Clone)]
struct Settle {
    start: f64,
    first_excited: Option<f64>,
    /// Strict suffix maxima of the error: `(error, time of the next excited sample)`.
    peaks: Vec<(f64, Option<f64>)>,
}

#[derive(Debug, Clone)]
struct Detection {
    alarm: Alarm<f64>,
    fault_free: usize,
    false_alarms: usize,
    onsets: usize,
    previous_false: bool,
    worst: Option<f64>,
    missed: usize,
    windows: usize,
    /// The open window has had no alarm yet.
    pending: bool,
}

/// The per-sample facts every observer of a sample needs.
struct Sample {
    t: f64,
    near_any: bool,
    active_faults: usize,
}

impl OnlineMetrics {
    /// Starts an empty run.
    ///
    /// `faults`: the run's fault names (model order; only their number is used).
    /// `observers`: for each observer, the index of its fault in `faults` (several observers
    /// may watch the same fault, e.g. the variants exact and frozen). `alarms`: per observer,
    /// its alarm decision where the run decides alarms (then every [`FaultMetrics`] has its
    /// [`DetectionMetrics`]), else `None`.
    ///
    /// # Panics
    ///
    /// If an observer's fault index is not one of `faults`, or `alarms` does not have one
    /// decision per observer.
    pub fn new(
        faults: &[String],
        observers: &[usize],
        alarms: Option<Vec<Alarm<f64>>>,
        opts: MetricOptions,
    ) -> Self {
        assert!(
            observers.iter().all(|&f| f < faults.len()),
            "observer fault indices {observers:?} out of {} faults",
            faults.len()
        );
        if let Some(a) = &alarms {
            assert_eq!(a.len(), observers.len(), "one alarm decision per observer");
        }
        let fault = FaultState {
            active: false,
            change: Change::None,
            last_transition: None,
            windows: Vec::new(),
            size: 0.0,
        };
        let observers = observers
            .iter()
            .enumerate()
            .map(|(k, &f)| ObserverState::new(f, alarms.as_ref().map(|a| a[k])))
            .collect();
        Self {
            opts,
            faults: vec![fault; faults.len()],
            observers,
            onset_seen: false,
        }
    }

    /// Takes one sample of time `t` (strictly after the previous one): per fault whether it
    /// is `active` and its `truth`ful size, per observer its size `estimate`, whether it is
    /// `excited` and whether it raises its `alarm` (ignored, and may be empty, without
    /// alarms).
    ///
    /// A missing value (a slice shorter than the faults or observers, a bug that debug
    /// builds assert) reads as inactive, a NaN size or estimate, unexcited, no alarm.
    pub fn push(
        &mut self,
        t: f64,
        active: &[bool],
        truth: &[f64],
        estimate: &[f64],
        excited: &[bool],
        alarm: &[bool],
    ) {
        debug_assert!(active.len() == self.faults.len() && truth.len() == self.faults.len());
        debug_assert!(estimate.len() == self.observers.len());
        debug_assert!(excited.len() == self.observers.len());
        debug_assert!(alarm.len() == self.observers.len() || alarm.is_empty());
        for (j, f) in self.faults.iter_mut().enumerate() {
            f.push(t, at(active, j, false), at(truth, j, f64::NAN));
        }
        let active_faults = self.faults.iter().filter(|f| f.active).count();
        self.onset_seen |= active_faults > 0;
        let exclusion = self.opts.settle_exclusion;
        let sample = Sample {
            t,
            near_any: self.faults.iter().any(|f| f.near(t, exclusion)),
            active_faults,
        };
        for (k, o) in self.observers.iter_mut().enumerate() {
            let f = &self.faults[o.fault];
            let near = if self.opts.exclude_other_transitions {
                sample.near_any
            } else {
                f.near(t, exclusion)
            };
            let input = Input {
                truth: at(truth, o.fault, f64::NAN),
                estimate: at(estimate, k, f64::NAN),
                excited: at(excited, k, false),
                alarm: at(alarm, k, false),
                counted_if_excited: !near,
                fault_free: !self.onset_seen,
            };
            o.push(&sample, f, &input, self.opts.settle_band);
        }
    }

    /// The active windows of fault `j` seen so far, in time order; one still open ends at
    /// `+∞`. Empty for an unknown fault.
    pub fn windows(&self, j: usize) -> Vec<Window> {
        self.faults
            .get(j)
            .map_or_else(Vec::new, |f| f.windows.clone())
    }

    /// The number of windows and `settle_s` entries held (the memory that grows, see the
    /// [module documentation](self#memory)).
    pub fn retained(&self) -> usize {
        let windows: usize = self.faults.iter().map(|f| f.windows.len()).sum();
        let peaks: usize = self
            .observers
            .iter()
            .flat_map(|o| &o.settle)
            .map(|s| s.peaks.len())
            .sum();
        windows + peaks
    }

    /// The metrics, one per observer in the order of `observers`.
    pub fn finish(self) -> Vec<FaultMetrics> {
        let band = |f: usize| self.opts.settle_band * self.faults[f].size;
        self.observers
            .iter()
            .map(|o| o.metrics(self.faults[o.fault].size, band(o.fault)))
            .collect()
    }
}

/// `values[i]`, or `default` when the slice is too short.
fn at<T: Copy>(values: &[T], i: usize, default: T) -> T {
    values.get(i).copied().unwrap_or(default)
}

impl FaultState {
    fn push(&mut self, t: f64, active: bool, truth: f64) {
        self.change = match (self.active, active) {
            (false, true) => Change::Opened,
            (true, false) => Change::Closed,
            _ => Change::None,
        };
        match self.change {
            Change::Opened => self.windows.push(Window {
                start: t,
                end: f64::INFINITY,
            }),
            Change::Closed => {
                if let Some(w) = self.windows.last_mut() {
                    w.end = t;
                }
            }
            Change::None => {}
        }
        if self.change != Change::None {
            self.last_transition = Some(t);
        }
        self.active = active;
        if active && truth.is_finite() {
            self.size = self.size.max(truth.abs());
        }
    }

    /// Whether `t` is near this fault's latest transition, hence near one of its transitions.
    fn near(&self, t: f64, exclusion: f64) -> bool {
        self.last_transition
            .is_some_and(|tr| t >= tr && t < tr + exclusion)
    }
}

/// One observer's values at one sample.
struct Input {
    truth: f64,
    estimate: f64,
    excited: bool,
    alarm: bool,
    /// Not near a considered transition.
    counted_if_excited: bool,
    /// Before the first onset of any fault.
    fault_free: bool,
}

impl ObserverState {
    fn new(fault: usize, alarm: Option<Alarm<f64>>) -> Self {
        Self {
            fault,
            active: 0,
            samples: 0,
            sum_sq: 0.0,
            max_error: 0.0,
            crosstalk_abs: 0.0,
            fault_free_max: 0.0,
            settle: Vec::new(),
            detection: alarm.map(Detection::new),
        }
    }

    fn push(&mut self, s: &Sample, f: &FaultState, x: &Input, settle_band: f64) {
        if x.fault_free && x.excited {
            self.fault_free_max = self.fault_free_max.max(magnitude(x.estimate));
        }
        let counted = x.excited && x.counted_if_excited;
        let e = error(x.estimate, x.truth);
        if f.active {
            self.active += 1;
            if counted {
                self.samples += 1;
                self.sum_sq += e * e;
                self.max_error = self.max_error.max(e);
            }
        } else if counted && s.active_faults > 0 {
            // Inactive itself, so every active fault is another one.
            self.crosstalk_abs = self.crosstalk_abs.max(magnitude(x.estimate));
        }
        if f.change == Change::Opened {
            self.settle.push(Settle::new(s.t));
        }
        if let Some(w) = self.settle.last_mut().filter(|_| f.active && x.excited) {
            w.push(s.t, e, settle_band * f.size, settle_band >= 0.0);
        }
        if let Some(d) = &mut self.detection {
            d.push(s.t, f, x.alarm);
        }
    }

    fn metrics(&self, size: f64, band: f64) -> FaultMetrics {
        let rms_error = if self.samples > 0 {
            (self.sum_sq / self.samples as f64).sqrt()
        } else {
            0.0
        };
        let excluded_fraction = if self.active > 0 {
            (self.active - self.samples) as f64 / self.active as f64
        } else {
            0.0
        };
        let first: Option<f64> = if self.settle.is_empty() {
            None
        } else {
            Some(0.0)
        };
        let settle_s = self
            .settle
            .iter()
            .fold(first, |worst, w| Some(worst?.max(w.settled_at(band)?)));
        FaultMetrics {
            size,
            rms_error,
            max_error: self.max_error,
            rms_rel: relative(rms_error, size),
            max_rel: relative(self.max_error, size),
            excluded_fraction,
            crosstalk: relative(self.crosstalk_abs, size),
            crosstalk_abs: self.crosstalk_abs,
            settle_s,
            fault_free_max: self.fault_free_max,
            fault_free_rel: relative(self.fault_free_max, size),
            samples: self.samples,
            detection: self.detection.as_ref().map(Detection::metrics),
        }
    }
}

impl Settle {
    fn new(start: f64) -> Self {
        Self {
            start,
            first_excited: None,
            peaks: Vec::new(),
        }
    }

    /// An excited sample of the window; `band_so_far` is the band of the size seen so far,
    /// a lower bound of the final band when `prune`.
    fn push(&mut self, t: f64, error: f64, band_so_far: f64, prune: bool) {
        self.first_excited.get_or_insert(t);
        // Only the previous excited sample can still lack its successor.
        if let Some((_, next @ None)) = self.peaks.last_mut() {
            *next = Some(t);
        }
        while self.peaks.last().is_some_and(|&(e, _)| e <= error) {
            self.peaks.pop();
        }
        // Within the band now, within the final band too: never the latest one out of it.
        if !(prune && error <= band_so_far) {
            self.peaks.push((error, None));
        }
    }

    /// The time from the onset to the first excited sample after the latest one out of
    /// `band` (`None`: the last one is out, or no sample is excited).
    fn settled_at(&self, band: f64) -> Option<f64> {
        // The peaks decrease upwards: those out of the band are a bottom prefix.
        let out = self.peaks.partition_point(|&(e, _)| !within(e, band));
        let from = match out.checked_sub(1) {
            None => self.first_excited?,
            Some(i) => self.peaks[i].1?,
        };
        Some(from - self.start)
    }
}

impl Detection {
    fn new(alarm: Alarm<f64>) -> Self {
        Self {
            alarm,
            fault_free: 0,
            false_alarms: 0,
            onsets: 0,
            previous_false: false,
            worst: Some(0.0),
            missed: 0,
            windows: 0,
            pending: false,
        }
    }

    fn push(&mut self, t: f64, f: &FaultState, alarm: bool) {
        match f.change {
            Change::Closed => self.close(),
            Change::Opened => {
                self.windows += 1;
                self.pending = true;
            }
            Change::None => {}
        }
        let free = t >= self.alarm.arm_s && !f.active;
        let false_alarm = free && alarm;
        self.fault_free += usize::from(free);
        self.false_alarms += usize::from(false_alarm);
        self.onsets += usize::from(false_alarm && !self.previous_false);
        self.previous_false = false_alarm;
        if f.active && alarm && self.pending {
            self.pending = false;
            let start = f.windows.last().map_or(t, |w| w.start);
            self.worst = self.worst.map(|d| d.max(t - start));
        }
    }

    /// The open window ends: missed if it had no alarm.
    fn close(&mut self) {
        if std::mem::take(&mut self.pending) {
            self.missed += 1;
            self.worst = None;
        }
    }

    fn metrics(&self) -> DetectionMetrics {
        let mut d = self.clone();
        d.close();
        DetectionMetrics {
            threshold: d.alarm.threshold,
            arm_s: d.alarm.arm_s,
            false_alarm_fraction: if d.fault_free > 0 {
                d.false_alarms as f64 / d.fault_free as f64
            } else {
                0.0
            },
            false_alarm_samples: d.false_alarms,
            fault_free_samples: d.fault_free,
            false_alarm_onsets: d.onsets,
            detection_delay_s: d.worst.filter(|_| d.windows > 0),
            missed: d.missed,
            windows: d.windows,
        }
    }
}

/// Whether `error` is within `band` (never for a NaN band, as in the batch code).
fn within(error: f64, band: f64) -> bool {
    error <= band
}
