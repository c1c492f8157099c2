//! Accuracy metrics of a fault-identification run, computed from sampled traces.
//!
//! Every fault of a run has a list of *active windows* (half-open intervals
//! `[start, end)`), a true size trace and the estimator's physical estimate of it, plus the
//! estimator's per-sample *excited* flag (`false` where it declares the fault unobservable
//! for lack of excitation). [`fault_metrics`] reduces these traces to one [`FaultMetrics`]
//! per fault.
//!
//! # Definitions
//!
//! Let a *transition* be the onset or the end of an active window. A sample at time `t` is
//! *near a transition* `τ` when `τ <= t < τ + settle_exclusion`. The transitions considered
//! for a fault are always its own ones and, when
//! [`MetricOptions::exclude_other_transitions`] is set (the default), also those of every
//! other fault of the run: a fault switching on or off disturbs the estimates of all the
//! others for a while, and that transient is a property of the switching rather than of the
//! steady-state accuracy the metrics are meant to measure.
//!
//! * **Active samples**: samples inside one of the fault's windows.
//! * **Counted samples**: active samples that are excited and not near a considered
//!   transition. `samples` is their number and `excluded_fraction` is
//!   `(active − counted) / active`.
//! * **Error**: `|estimate − truth|`; a non-finite estimate (or truth) gives an error of
//!   `+∞`, so a diverged or undefined estimate can never hide — it drives `max_error`,
//!   `rms_error` (and `crosstalk`, `fault_free_max`) to `+∞`.
//! * `rms_error`, `max_error`: root mean square and maximum of the error over the counted
//!   samples.
//! * `size`: the fault's characteristic size, `max |truth|` over all its active samples
//!   (the amplitude for a sinusoidal fault). Non-finite truth values are skipped here.
//! * `crosstalk_abs`: the largest `|estimate|` over the samples that are outside the
//!   fault's own windows while at least one *other* fault is active, excited, and not near
//!   a considered transition (its own end is always considered, so the estimate has
//!   `settle_exclusion` to decay after the fault ends). The period before the first onset
//!   and periods where no fault is active are not crosstalk; the former is reported as
//!   `fault_free_max`.
//! * `settle_s`: for each window, the time from its onset to the first excited sample from
//!   which on every excited sample of the window has an error `<= settle_band · size`;
//!   `None` when the last excited sample of a window is outside the band or a window has no
//!   excited sample. With several windows the largest (worst) settle time is reported, and
//!   `None` if any window never settles. Transition exclusion does not apply here.
//! * `fault_free_max`: the largest `|estimate|` over the excited samples before the first
//!   onset of any fault of the run (the whole run if no fault has a window).
//! * Relative values (`rms_rel`, `max_rel`, `crosstalk`, `fault_free_rel`) are the absolute
//!   ones divided by `size`. When `size` is `0` (the fault is never active, or its truth is
//!   zero) a relative value is `0` if the absolute one is `0` and `+∞` otherwise.
//!
//! An empty set of samples gives `0` for a maximum, a root mean square or a fraction
//! (`settle_s` is `None` instead). No metric is ever NaN.
//!
//! # Detection
//!
//! Where the run decides alarms (a scenario's `detection`), each observer has a per-sample
//! *alarm* flag ([`lda_kernel::Alarm`]: `|d̂| > threshold` from `arm_s` on), and
//! [`detection_metrics`] reduces it, with the fault's active windows, to one
//! [`DetectionMetrics`] (`FaultMetrics::detection`, absent without detection):
//!
//! * **Fault-free samples**: samples at `t >= arm_s` outside every window of *this* fault
//!   (other faults may be active: an alarm of this fault's observer there is a false alarm
//!   for this fault, whatever its cause). `fault_free_samples` is their number,
//!   `false_alarm_samples` the number of them alarmed, and `false_alarm_fraction` the ratio
//!   (`0` without fault-free samples): the per-sample false-alarm probability a threshold
//!   is chosen for.
//! * `false_alarm_onsets`: the false alarms counted as episodes — the alarmed fault-free
//!   samples whose previous sample is not an alarmed fault-free one (so an alarm still on
//!   when a window ends, or at `arm_s`, starts one).
//! * `windows`: the fault's windows with at least one sample (a window outside the
//!   recorded run can be neither detected nor missed, and is not counted).
//! * `detection_delay_s`: per counted window, the time from its start to its first alarmed
//!   sample; the largest (worst) over the windows, `None` if a window has no alarmed sample
//!   (or none is counted).
//! * `missed`: the number of counted windows without any alarmed sample.
//!
//! The delays are those of the run's samples: they include the observers' latency of three
//! samples ([`lda_kernel::LATENCY`]) and any decimation of the recorded trace.
//!
//! # Serialization
//!
//! `serde_json` writes non-finite floats as `null`; [`FaultMetrics`] deserializes `null`
//! in any float field back to `+∞` (the only non-finite value it produces), so a JSON round
//! trip is lossless.

use serde::{Deserialize, Deserializer, Serialize};

/// Options of [`fault_metrics`].
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct MetricOptions {
    /// Length in seconds of the exclusion after each considered transition (default 0.3 s).
    pub settle_exclusion: f64,
    /// Band for `settle_s`, relative to the fault's size (default 0.02, i.e. 2 %).
    pub settle_band: f64,
    /// Also exclude the samples shortly after other faults' onsets and ends (default
    /// `true`); the fault's own transitions are always excluded.
    pub exclude_other_transitions: bool,
}

impl Default for MetricOptions {
    fn default() -> Self {
        Self {
            settle_exclusion: 0.3,
            settle_band: 0.02,
            exclude_other_transitions: true,
        }
    }
}

/// A half-open time interval `[start, end)` during which a fault is active.
///
/// Windows with `end <= start` (or a NaN bound) are empty and ignored entirely.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct Window {
    /// Onset time in seconds (inclusive).
    pub start: f64,
    /// End time in seconds (exclusive).
    pub end: f64,
}

impl Window {
    fn is_empty(&self) -> bool {
        self.start.partial_cmp(&self.end) != Some(std::cmp::Ordering::Less)
    }

    fn contains(&self, t: f64) -> bool {
        t >= self.start && t < self.end
    }
}

/// The sampled traces of one fault of a run; every slice has one value per sample time.
#[derive(Debug, Clone)]
pub struct FaultTrace<'a> {
    /// Fault name (informational).
    pub name: &'a str,
    /// Active windows of this fault.
    pub windows: Vec<Window>,
    /// True fault size at each sample.
    pub truth: &'a [f64],
    /// Physical estimate of the fault size at each sample.
    pub estimate: &'a [f64],
    /// Whether the estimator considers the fault excited (identifiable) at each sample.
    pub excited: &'a [bool],
}

/// Accuracy metrics of one fault; see the [module documentation](self) for definitions.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct FaultMetrics {
    /// Characteristic size: `max |truth|` over the active windows.
    #[serde(deserialize_with = "f64_or_inf")]
    pub size: f64,
    /// RMS error over the counted active samples.
    #[serde(deserialize_with = "f64_or_inf")]
    pub rms_error: f64,
    /// Maximum error over the counted active samples.
    #[serde(deserialize_with = "f64_or_inf")]
    pub max_error: f64,
    /// `rms_error / size`.
    #[serde(deserialize_with = "f64_or_inf")]
    pub rms_rel: f64,
    /// `max_error / size`.
    #[serde(deserialize_with = "f64_or_inf")]
    pub max_rel: f64,
    /// Share of the active samples excluded (near a transition or unexcited).
    #[serde(deserialize_with = "f64_or_inf")]
    pub excluded_fraction: f64,
    /// `crosstalk_abs / size`.
    #[serde(deserialize_with = "f64_or_inf")]
    pub crosstalk: f64,
    /// Largest `|estimate|` while the fault is absent and another fault is active.
    #[serde(deserialize_with = "f64_or_inf")]
    pub crosstalk_abs: f64,
    /// Settle time after onset into the `settle_band` (worst window); `None` if never.
    pub settle_s: Option<f64>,
    /// Largest `|estimate|` before the first onset of any fault.
    #[serde(deserialize_with = "f64_or_inf")]
    pub fault_free_max: f64,
    /// `fault_free_max / size`.
    #[serde(deserialize_with = "f64_or_inf")]
    pub fault_free_rel: f64,
    /// Number of counted active samples.
    pub samples: usize,
    /// How the alarms went, where the run decided alarms.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub detection: Option<DetectionMetrics>,
}

/// Detection metrics of one fault's observer; see the [module documentation](self).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct DetectionMetrics {
    /// The threshold on |d̂| (+∞: no alarm).
    #[serde(deserialize_with = "f64_or_inf")]
    pub threshold: f64,
    /// Alarms from this time on (s).
    pub arm_s: f64,
    /// `false_alarm_samples / fault_free_samples`.
    pub false_alarm_fraction: f64,
    /// Fault-free samples alarmed.
    pub false_alarm_samples: usize,
    /// Samples at `t >= arm_s` outside this fault's windows.
    pub fault_free_samples: usize,
    /// Episodes of false alarm (each run of alarmed fault-free samples).
    pub false_alarm_onsets: usize,
    /// Worst time from a window's start to its first alarm; `None` if a window is missed.
    pub detection_delay_s: Option<f64>,
    /// Windows without any alarm.
    pub missed: usize,
    /// Windows counted (those with samples).
    pub windows: usize,
}

/// Deserializes a float, mapping `null` (how `serde_json` writes non-finite floats) to `+∞`.
fn f64_or_inf<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::INFINITY))
}

/// `|a − b|`, or `+∞` when either is non-finite.
pub(crate) fn error(estimate: f64, truth: f64) -> f64 {
    if estimate.is_finite() && truth.is_finite() {
        (estimate - truth).abs()
    } else {
        f64::INFINITY
    }
}

/// `|x|`, or `+∞` when `x` is non-finite.
pub(crate) fn magnitude(x: f64) -> f64 {
    if x.is_finite() {
        x.abs()
    } else {
        f64::INFINITY
    }
}

/// `value / size`, with `0 / 0 = 0` and `x / 0 = +∞`.
pub(crate) fn relative(value: f64, size: f64) -> f64 {
    if size > 0.0 {
        value / size
    } else if value == 0.0 {
        0.0
    } else {
        f64::INFINITY
    }
}

fn near(t: f64, transitions: &[f64], exclusion: f64) -> bool {
    transitions.iter().any(|&tr| t >= tr && t < tr + exclusion)
}

/// Computes the metrics of every fault of a run, in the order of `faults`.
///
/// `t` are the sample times (increasing), `faults` all faults of the run: the transitions
/// of every fault are taken from its windows. See the [module documentation](self) for the
/// definitions.
///
/// # Panics
///
/// If a fault's `truth`, `estimate` or `excited` slice does not have the length of `t`.
pub fn fault_metrics(t: &[f64], faults: &[FaultTrace], opts: &MetricOptions) -> Vec<FaultMetrics> {
    let n = t.len();
    for f in faults {
        assert!(
            f.truth.len() == n && f.estimate.len() == n && f.excited.len() == n,
            "fault `{}`: truth/estimate/excited have lengths {}/{}/{}, expected {n}",
            f.name,
            f.truth.len(),
            f.estimate.len(),
            f.excited.len()
        );
    }
    let windows: Vec<Vec<Window>> = faults
        .iter()
        .map(|f| {
            f.windows
                .iter()
                .copied()
                .filter(|w| !w.is_empty())
                .collect()
        })
        .collect();
    let transitions_of =
        |w: &[Window]| -> Vec<f64> { w.iter().flat_map(|w| [w.start, w.end]).collect::<Vec<_>>() };
    let first_onset = windows
        .iter()
        .flatten()
        .map(|w| w.start)
        .fold(f64::INFINITY, f64::min);
    let active = |k: usize, time: f64| windows[k].iter().any(|w| w.contains(time));

    (0..faults.len())
        .map(|k| {
            let f = &faults[k];
            let own = &windows[k];
            let mut transitions = transitions_of(own);
            if opts.exclude_other_transitions {
                for (j, w) in windows.iter().enumerate() {
                    if j != k {
                        transitions.extend(transitions_of(w));
                    }
                }
            }
            let size = (0..n)
                .filter(|&i| active(k, t[i]) && f.truth[i].is_finite())
                .map(|i| f.truth[i].abs())
                .fold(0.0, f64::max);

            let mut active_count = 0usize;
            let mut samples = 0usize;
            let mut sum_sq = 0.0f64;
            let mut max_error = 0.0f64;
            let mut crosstalk_abs = 0.0f64;
            let mut fault_free_max = 0.0f64;
            for (i, &ti) in t.iter().enumerate() {
                if ti < first_onset && f.excited[i] {
                    fault_free_max = fault_free_max.max(magnitude(f.estimate[i]));
                }
                let counted = f.excited[i] && !near(ti, &transitions, opts.settle_exclusion);
                if active(k, ti) {
                    active_count += 1;
                    if counted {
                        samples += 1;
                        let e = error(f.estimate[i], f.truth[i]);
                        sum_sq += e * e;
                        max_error = max_error.max(e);
                    }
                } else if counted && (0..faults.len()).any(|j| j != k && active(j, ti)) {
                    crosstalk_abs = crosstalk_abs.max(magnitude(f.estimate[i]));
                }
            }
            let rms_error = if samples > 0 {
                (sum_sq / samples as f64).sqrt()
            } else {
                0.0
            };
            let excluded_fraction = if active_count > 0 {
                (active_count - samples) as f64 / active_count as f64
            } else {
                0.0
            };

            let band = opts.settle_band * size;
            let mut settle_s: Option<f64> = if own.is_empty() { None } else { Some(0.0) };
            for w in own {
                let mut settled_at: Option<f64> = None;
                for i in (0..n).filter(|&i| w.contains(t[i]) && f.excited[i]) {
                    if error(f.estimate[i], f.truth[i]) <= band {
                        settled_at.get_or_insert(t[i] - w.start);
                    } else {
                        settled_at = None;
                    }
                }
                settle_s = match (settle_s, settled_at) {
                    (Some(a), Some(b)) => Some(a.max(b)),
                    _ => None,
                };
            }

            FaultMetrics {
                size,
                rms_error,
                max_error,
                rms_rel: relative(rms_error, size),
                max_rel: relative(max_error, size),
                excluded_fraction,
                crosstalk: relative(crosstalk_abs, size),
                crosstalk_abs,
                settle_s,
                fault_free_max,
                fault_free_rel: relative(fault_free_max, size),
                samples,
                detection: None,
            }
        })
        .collect()
}

/// The detection metrics of one observer from its per-sample `alarm` flags, decided by
/// `decision` (its threshold and arming time are reported), over the fault's `windows`
/// (empty ones ignored). See the [module documentation](self) for the definitions.
///
/// # Panics
///
/// If `alarm` does not have the length of `t`.
pub fn detection_metrics(
    t: &[f64],
    windows: &[Window],
    alarm: &[bool],
    decision: lda_kernel::Alarm<f64>,
) -> DetectionMetrics {
    assert_eq!(alarm.len(), t.len(), "one alarm flag per sample");
    let windows: Vec<Window> = windows.iter().copied().filter(|w| !w.is_empty()).collect();
    let free: Vec<bool> = t
        .iter()
        .map(|&ti| ti >= decision.arm_s && !windows.iter().any(|w| w.contains(ti)))
        .collect();
    let false_alarm = |i: usize| free[i] && alarm[i];
    let fault_free_samples = free.iter().filter(|&&f| f).count();
    let false_alarm_samples = (0..t.len()).filter(|&i| false_alarm(i)).count();
    let false_alarm_onsets = (0..t.len())
        .filter(|&i| false_alarm(i) && (i == 0 || !false_alarm(i - 1)))
        .count();
    let (delay, missed, counted) = window_delays(t, &windows, alarm);
    DetectionMetrics {
        threshold: decision.threshold,
        arm_s: decision.arm_s,
        false_alarm_fraction: if fault_free_samples > 0 {
            false_alarm_samples as f64 / fault_free_samples as f64
        } else {
            0.0
        },
        false_alarm_samples,
        fault_free_samples,
        false_alarm_onsets,
        detection_delay_s: delay,
        missed,
        windows: counted,
    }
}

/// Over the windows with samples: the worst delay to the first alarm (`None` if one has
/// none, or no window has samples), the number without alarm, and the number counted.
fn window_delays(t: &[f64], windows: &[Window], alarm: &[bool]) -> (Option<f64>, usize, usize) {
    let (mut worst, mut missed, mut counted) = (Some(0.0f64), 0, 0);
    for w in windows {
        let mut inside = (0..t.len()).filter(|&i| w.contains(t[i])).peekable();
        if inside.peek().is_none() {
            continue;
        }
        counted += 1;
        match inside.find(|&i| alarm[i]) {
            Some(i) => worst = worst.map(|d| d.max(t[i] - w.start)),
            None => {
                missed += 1;
                worst = None;
            }
        }
    }
    (worst.filter(|_| counted > 0), missed, counted)
}

#[cfg(test)]
mod tests {
    use super::*;
    use lda_kernel::Alarm;

    #[test]
    fn detection_counts_delays_misses_and_false_alarms_by_hand() {
        // t = 0, 0.1, …, 2.0 (21 samples); the fault is active on [0.5, 1.0) and [1.5, 1.8),
        // plus an empty window and one past the run's end; armed from 0.2.
        let t: Vec<f64> = (0..=20).map(|k| k as f64 / 10.0).collect();
        let windows = [
            Window {
                start: 0.5,
                end: 1.0,
            },
            Window {
                start: 1.5,
                end: 1.8,
            },
            Window {
                start: 1.2,
                end: 1.2,
            },
            Window {
                start: 5.0,
                end: 6.0,
            },
        ];
        // Alarmed samples: 0 (before arming), 3, 4 (fault-free: one episode), 6, 7 (in the
        // first window: first alarm at 0.6), 10 (just after the window ends: a new episode),
        // 12 (another), and none in the second window.
        let mut alarm = vec![false; 21];
        for i in [0, 3, 4, 6, 7, 10, 12] {
            alarm[i] = true;
        }
        let m = detection_metrics(&t, &windows, &alarm, Alarm::new(0.25, 0.2));
        // Fault-free: t >= 0.2 outside [0.5, 1.0) and [1.5, 1.8): samples 2, 3, 4, 10…14,
        // 18, 19, 20 (11 samples); alarmed among them 3, 4, 10, 12 (4).
        assert_eq!(m.fault_free_samples, 11);
        assert_eq!(m.false_alarm_samples, 4);
        assert_eq!(m.false_alarm_fraction, 4.0 / 11.0);
        // Episodes: {3, 4}, {10}, {12}; sample 0 is not armed.
        assert_eq!(m.false_alarm_onsets, 3);
        // The second window has no alarm: missed, and no worst delay.
        assert_eq!((m.windows, m.missed, m.detection_delay_s), (2, 1, None));
        assert_eq!((m.threshold, m.arm_s), (0.25, 0.2));
        // With an alarm at 1.7 in the second window, the worst delay is its 0.2 s (the
        // first window's is 0.6 − 0.5 = 0.1 s, from its first alarm).
        let delay_with = |i: usize| {
            let mut a = alarm.clone();
            a[i] = true;
            let m = detection_metrics(&t, &windows, &a, Alarm::new(0.25, 0.2));
            assert_eq!((m.missed, m.false_alarm_samples), (0, 4));
            m.detection_delay_s.unwrap_or(f64::NAN)
        };
        assert!((delay_with(17) - 0.2).abs() < 1e-12);
        // At 1.6 both windows take 0.1 s.
        assert!((delay_with(16) - 0.1).abs() < 1e-12);
    }

    #[test]
    fn an_alarm_held_over_the_whole_run_is_one_episode_and_a_fault_free_run_no_window() {
        let t: Vec<f64> = (0..10).map(f64::from).collect();
        let m = detection_metrics(&t, &[], &[true; 10], Alarm::new(1.0, 3.0));
        assert_eq!((m.fault_free_samples, m.false_alarm_samples), (7, 7));
        assert_eq!((m.false_alarm_onsets, m.false_alarm_fraction), (1, 1.0));
        assert_eq!((m.windows, m.missed, m.detection_delay_s), (0, 0, None));
        // Nothing armed: no fault-free sample, a fraction of 0, never NaN.
        let m = detection_metrics(&t, &[], &[true; 10], Alarm::new(1.0, 100.0));
        assert_eq!((m.fault_free_samples, m.false_alarm_fraction), (0, 0.0));
    }

    #[test]
    fn metrics_without_detection_serialize_as_before() {
        let t = [0.0, 1.0];
        let f = FaultTrace {
            name: "d",
            windows: vec![],
            truth: &[0.0, 0.0],
            estimate: &[0.0, 0.0],
            excited: &[true, true],
        };
        let mut m = fault_metrics(&t, &[f], &MetricOptions::default()).remove(0);
        let json = serde_json::to_string(&m).unwrap_or_default();
        assert!(!json.contains("detection"), "{json}");
        m.detection = Some(detection_metrics(&t, &[], &[false, true], Alarm::off()));
        let json = serde_json::to_string(&m).unwrap_or_default();
        assert!(json.contains("\"threshold\":null"), "{json}");
        let back: FaultMetrics = serde_json::from_str(&json).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(back, m, "∞ comes back from null");
    }
}
