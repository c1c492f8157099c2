//! `OnlineMetrics` against the batch `fault_metrics` + `detection_metrics` on random traces,
//! and a few edge cases by hand.
//!
//! The online code does the batch code's float operations in the same order (the sum of
//! squares too), so every field, `rms_error` included, is compared exactly.

use lda_kernel::Alarm;
use lda_runtime::assess::metrics::{
    detection_metrics, fault_metrics, FaultMetrics, FaultTrace, MetricOptions, Window,
};
use lda_runtime::assess::online_metrics::OnlineMetrics;
use proptest::prelude::*;

/// A run held in memory: per fault its flags and truth, per observer its traces.
#[derive(Debug, Clone)]
struct Run {
    t: Vec<f64>,
    active: Vec<Vec<bool>>,
    truth: Vec<Vec<f64>>,
    fault_of: Vec<usize>,
    estimate: Vec<Vec<f64>>,
    excited: Vec<Vec<bool>>,
    alarm: Vec<Vec<bool>>,
    alarms: Option<Vec<Alarm<f64>>>,
    opts: MetricOptions,
}

impl Run {
    /// Fault `j`'s windows from its flags' transition times (open ones end at +∞).
    fn windows(&self, j: usize) -> Vec<Window> {
        let mut out: Vec<Window> = Vec::new();
        let mut was = false;
        for (&ti, &a) in self.t.iter().zip(&self.active[j]) {
            match (was, a, out.last_mut()) {
                (false, true, _) => out.push(Window {
                    start: ti,
                    end: f64::INFINITY,
                }),
                (true, false, Some(w)) => w.end = ti,
                _ => {}
            }
            was = a;
        }
        out
    }

    fn online(&self) -> (Vec<FaultMetrics>, Vec<Vec<Window>>) {
        let names: Vec<String> = (0..self.active.len()).map(|j| format!("f{j}")).collect();
        let mut m = OnlineMetrics::new(&names, &self.fault_of, self.alarms.clone(), self.opts);
        for i in 0..self.t.len() {
            let column = |rows: &[Vec<bool>]| rows.iter().map(|r| r[i]).collect::<Vec<_>>();
            let values = |rows: &[Vec<f64>]| rows.iter().map(|r| r[i]).collect::<Vec<_>>();
            m.push(
                self.t[i],
                &column(&self.active),
                &values(&self.truth),
                &values(&self.estimate),
                &column(&self.excited),
                &column(&self.alarm),
            );
        }
        let windows = (0..names.len()).map(|j| m.windows(j)).collect();
        (m.finish(), windows)
    }

    /// The documented equivalent: fault `j`'s trace for every fault, observer `k`'s
    /// estimate on its own.
    fn batch(&self, k: usize) -> FaultMetrics {
        let f = self.fault_of[k];
        let n = self.t.len();
        let (zeros, on) = (vec![0.0; n], vec![true; n]);
        let traces: Vec<FaultTrace> = (0..self.active.len())
            .map(|j| FaultTrace {
                name: "",
                windows: self.windows(j),
                truth: &self.truth[j],
                estimate: if j == f { &self.estimate[k] } else { &zeros },
                excited: if j == f { &self.excited[k] } else { &on },
            })
            .collect();
        let mut m = fault_metrics(&self.t, &traces, &self.opts).remove(f);
        m.detection = self
            .alarms
            .as_ref()
            .map(|a| detection_metrics(&self.t, &self.windows(f), &self.alarm[k], a[k]));
        m
    }

    /// One batch call over all observers at once (as `simulate` does for a variant), plus a
    /// trace for every fault no observer watches.
    fn batch_together(&self) -> Vec<FaultMetrics> {
        let n = self.t.len();
        let (zeros, on) = (vec![0.0; n], vec![true; n]);
        let mut traces: Vec<FaultTrace> = self
            .fault_of
            .iter()
            .enumerate()
            .map(|(k, &f)| FaultTrace {
                name: "",
                windows: self.windows(f),
                truth: &self.truth[f],
                estimate: &self.estimate[k],
                excited: &self.excited[k],
            })
            .collect();
        for j in (0..self.active.len()).filter(|j| !self.fault_of.contains(j)) {
            traces.push(FaultTrace {
                name: "",
                windows: self.windows(j),
                truth: &self.truth[j],
                estimate: &zeros,
                excited: &on,
            });
        }
        fault_metrics(&self.t, &traces, &self.opts)
    }
}

/// A value, now and then NaN or ±∞.
fn wild(typical: impl Strategy<Value = f64>) -> impl Strategy<Value = f64> {
    prop_oneof![
        20 => typical,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
    ]
}

/// The flags of a fault over `n` samples: 0 to 6 toggles (an odd count leaves the last
/// window open at the end).
fn flags(n: usize) -> impl Strategy<Value = Vec<bool>> {
    prop::collection::vec(0..n.max(1), 0..=6).prop_map(move |toggles| {
        let toggles: std::collections::BTreeSet<usize> = toggles.into_iter().collect();
        let mut on = false;
        (0..n)
            .map(|i| {
                on ^= toggles.contains(&i);
                on
            })
            .collect()
    })
}

fn options() -> impl Strategy<Value = MetricOptions> {
    (
        0.0..0.5f64,
        prop_oneof![Just(0.0), 0.0..0.5f64],
        any::<bool>(),
    )
        .prop_map(
            |(settle_exclusion, settle_band, exclude_other_transitions)| MetricOptions {
                settle_exclusion,
                settle_band,
                exclude_other_transitions,
            },
        )
}

fn run() -> impl Strategy<Value = Run> {
    (
        0usize..40,
        1usize..=3,
        prop::collection::vec(0usize..3, 1..=4),
    )
        .prop_flat_map(|(n, faults, fault_of)| {
            let fault_of: Vec<usize> = fault_of.iter().map(|&f| f % faults).collect();
            let obs = fault_of.len();
            let truth = prop_oneof![
                1 => Just(0.0),
                1 => Just(0.5),
                4 => -1.0..1.0f64,
            ];
            let error = prop_oneof![2 => Just(0.0), 3 => -0.05..0.05f64, 2 => -1.0..1.0f64];
            (
                (-1.0..1.0f64, prop::collection::vec(1e-3..0.3f64, n)),
                prop::collection::vec(flags(n), faults),
                prop::collection::vec(prop::collection::vec(wild(truth), n), faults),
                Just(fault_of),
                prop::collection::vec(prop::collection::vec(wild(error), n), obs),
                prop::collection::vec(prop::collection::vec(prop::bool::weighted(0.8), n), obs),
                prop::collection::vec(prop::collection::vec(any::<bool>(), n), obs),
                prop::option::of(prop::collection::vec((0.0..1.0f64, -1.0..5.0f64), obs)),
                options(),
            )
        })
        .prop_map(
            |((t0, steps), active, truth, fault_of, error, excited, alarm, alarms, opts)| {
                let t = steps
                    .iter()
                    .scan(t0, |t, dt| {
                        *t += dt;
                        Some(*t)
                    })
                    .collect();
                // Estimates near the truth of the observer's fault, with the odd NaN/∞.
                let estimate = error
                    .iter()
                    .zip(&fault_of)
                    .map(|(e, &f)| e.iter().zip(&truth[f]).map(|(e, x)| x + e).collect())
                    .collect();
                let alarms = alarms.map(|a: Vec<(f64, f64)>| {
                    a.iter().map(|&(th, arm)| Alarm::new(th, arm)).collect()
                });
                Run {
                    t,
                    active,
                    truth,
                    fault_of,
                    estimate,
                    excited,
                    alarm,
                    alarms,
                    opts,
                }
            },
        )
}

/// Every float of the metrics, to check none is NaN.
fn floats(m: &FaultMetrics) -> Vec<f64> {
    let mut v = vec![
        m.size,
        m.rms_error,
        m.max_error,
        m.rms_rel,
        m.max_rel,
        m.excluded_fraction,
        m.crosstalk,
        m.crosstalk_abs,
        m.fault_free_max,
        m.fault_free_rel,
    ];
    v.extend(m.settle_s);
    if let Some(d) = &m.detection {
        v.extend([d.false_alarm_fraction]);
        v.extend(d.detection_delay_s);
    }
    v
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn online_equals_batch(r in run()) {
        let (online, windows) = r.online();
        for (j, w) in windows.iter().enumerate() {
            prop_assert_eq!(w, &r.windows(j));
        }
        let together = r.batch_together();
        prop_assert_eq!(online.len(), r.fault_of.len());
        for (k, m) in online.iter().enumerate() {
            prop_assert!(floats(m).iter().all(|x| !x.is_nan()), "{:?}", m);
            // PartialEq on every field: exact, rms included.
            prop_assert_eq!(m, &r.batch(k), "observer {}", k);
            let mut alone = together[k].clone();
            alone.detection = m.detection.clone();
            prop_assert_eq!(m, &alone, "observer {} in one call", k);
        }
    }
}

fn names(n: usize) -> Vec<String> {
    (0..n).map(|j| format!("f{j}")).collect()
}

fn one(m: Vec<FaultMetrics>) -> FaultMetrics {
    m.into_iter()
        .next()
        .unwrap_or_else(|| panic!("one observer"))
}

#[test]
fn no_active_sample_gives_zeros_and_no_settle_or_delay() {
    let mut m = OnlineMetrics::new(
        &names(1),
        &[0],
        Some(vec![Alarm::new(0.5, 1.0)]),
        MetricOptions::default(),
    );
    for i in 0..10 {
        let e = if i == 4 { f64::NAN } else { 0.1 * i as f64 };
        m.push(i as f64, &[false], &[0.0], &[e], &[i != 7], &[i >= 8]);
    }
    assert!(m.windows(0).is_empty());
    let r = one(m.finish());
    assert_eq!((r.size, r.samples, r.settle_s), (0.0, 0, None));
    assert_eq!(
        (r.rms_error, r.max_error, r.excluded_fraction),
        (0.0, 0.0, 0.0)
    );
    assert_eq!((r.crosstalk_abs, r.crosstalk), (0.0, 0.0));
    // No fault ever: the whole run is fault-free, and the NaN at 4 s shows as +∞.
    assert_eq!(
        (r.fault_free_max, r.fault_free_rel),
        (f64::INFINITY, f64::INFINITY)
    );
    let d = r.detection.unwrap_or_else(|| panic!("alarms decided"));
    assert_eq!((d.windows, d.missed, d.detection_delay_s), (0, 0, None));
    // Armed from 1 s: 9 fault-free samples, alarmed at 8 and 9 (one episode).
    assert_eq!((d.fault_free_samples, d.false_alarm_samples), (9, 2));
    assert_eq!(d.false_alarm_onsets, 1);
}

#[test]
fn a_window_that_never_settles_has_no_settle_time() {
    let opts = MetricOptions {
        settle_exclusion: 0.0,
        ..MetricOptions::default()
    };
    let mut m = OnlineMetrics::new(&names(1), &[0], None, opts);
    // Active on [1, 6): in the band at 2 and 3, then out of it again at the last sample.
    let est = [0.0, 0.0, 1.0, 1.0, 1.0, 2.0, 0.0];
    for (i, &e) in est.iter().enumerate() {
        let on = (1..6).contains(&i);
        m.push(
            i as f64,
            &[on],
            &[if on { 1.0 } else { 0.0 }],
            &[e],
            &[true],
            &[],
        );
    }
    assert_eq!(
        m.windows(0),
        [Window {
            start: 1.0,
            end: 6.0
        }]
    );
    let r = one(m.finish());
    assert_eq!((r.size, r.settle_s, r.max_error), (1.0, None, 1.0));
    assert!(r.detection.is_none());
}

#[test]
fn a_fault_active_from_the_first_sample() {
    let mut m = OnlineMetrics::new(
        &names(2),
        &[0, 0, 1],
        Some(vec![Alarm::new(0.5, 0.0); 3]),
        MetricOptions::default(),
    );
    // Fault 0 from t = 0 to the end, estimated exactly from 0.5 s on; fault 1 never.
    for i in 0..20 {
        let t = 0.1 * i as f64;
        let e = if i < 5 { 0.0 } else { 2.0 };
        m.push(
            t,
            &[true, false],
            &[2.0, 0.0],
            &[e, 2.0, 0.3],
            &[true; 3],
            &[i >= 5, true, false],
        );
    }
    assert_eq!(
        m.windows(0),
        [Window {
            start: 0.0,
            end: f64::INFINITY
        }]
    );
    let r = m.finish();
    // Nothing precedes the first onset; observer 0 settles at its first exact sample.
    assert!(r.iter().all(|r| r.fault_free_max == 0.0));
    assert_eq!((r[0].size, r[0].settle_s), (2.0, Some(0.5)));
    assert_eq!(r[1].settle_s, Some(0.0));
    let delay = |k: usize| r[k].detection.as_ref().map(|d| d.detection_delay_s);
    assert_eq!(delay(0), Some(Some(0.5)));
    assert_eq!(delay(1), Some(Some(0.0)));
    // Observer 2 watches fault 1, never active: its estimate while fault 0 is active is
    // crosstalk (0.3, after the first 0.3 s), relative to a size of 0: +∞.
    assert_eq!((r[2].crosstalk_abs, r[2].crosstalk), (0.3, f64::INFINITY));
}

#[test]
fn a_long_settled_run_holds_little() {
    let mut m = OnlineMetrics::new(&names(1), &[0], None, MetricOptions::default());
    for i in 0..100_000u32 {
        let t = f64::from(i) * 1e-3;
        let on = (i / 10_000) % 2 == 1;
        // A decaying error, settled after a few hundred samples of each window.
        let e = 1.0 + (-f64::from(i % 10_000) * 1e-2).exp();
        m.push(t, &[on], &[1.0], &[e], &[true], &[]);
    }
    assert_eq!(m.windows(0).len(), 5);
    // Each window keeps the 392 samples of its transient out of the 2 % band (any of them
    // may be the last one out of the final band), none after.
    assert_eq!(m.retained(), 5 + 5 * 392);
    let r = one(m.finish());
    assert!(
        r.settle_s.is_some_and(|s| s > 0.0 && s < 1.0),
        "{:?}",
        r.settle_s
    );
}
