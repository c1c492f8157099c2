//! Metrics on synthetic traces whose expected values are worked out by hand.
//!
//! Sampling: `t_i = i / 100` for `i = 0..2000` (0 s to 19.99 s, 100 Hz). Times are computed
//! by a correctly rounded division, so `t_530 == 5.0 + 0.3` etc. hold exactly and sample
//! counts at window boundaries are exact.

use lda_runtime::assess::metrics::{
    fault_metrics, FaultMetrics, FaultTrace, MetricOptions, Window,
};

const N: usize = 2000;
const DT: f64 = 0.01;

fn times() -> Vec<f64> {
    (0..N).map(|i| i as f64 / 100.0).collect()
}

/// Owned traces of one fault.
struct Traces {
    windows: Vec<Window>,
    truth: Vec<f64>,
    estimate: Vec<f64>,
    excited: Vec<bool>,
}

impl Traces {
    /// A fault of constant size `size` over `windows`, estimated exactly, always excited.
    fn constant(t: &[f64], windows: &[(f64, f64)], size: f64) -> Self {
        let windows: Vec<Window> = windows
            .iter()
            .map(|&(start, end)| Window { start, end })
            .collect();
        let truth: Vec<f64> = t
            .iter()
            .map(|&ti| {
                if windows.iter().any(|w| ti >= w.start && ti < w.end) {
                    size
                } else {
                    0.0
                }
            })
            .collect();
        Self {
            windows,
            estimate: truth.clone(),
            truth,
            excited: vec![true; t.len()],
        }
    }

    fn trace<'a>(&'a self, name: &'a str) -> FaultTrace<'a> {
        FaultTrace {
            name,
            windows: self.windows.clone(),
            truth: &self.truth,
            estimate: &self.estimate,
            excited: &self.excited,
        }
    }
}

/// Sample index of time `t` (exact on the grid).
fn idx(t: f64) -> usize {
    (t * 100.0).round() as usize
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * b.abs().max(1e-300)
}

#[test]
fn default_options() {
    let o = MetricOptions::default();
    assert_eq!(o.settle_exclusion, 0.3);
    assert_eq!(o.settle_band, 0.02);
    assert!(o.exclude_other_transitions);
    // Missing fields take their defaults.
    let o: MetricOptions = serde_json::from_str(r#"{"settle_exclusion": 0.5}"#).unwrap();
    assert_eq!(o.settle_exclusion, 0.5);
    assert_eq!(o.settle_band, 0.02);
    assert!(o.exclude_other_transitions);
    assert!(serde_json::from_str::<MetricOptions>(r#"{"bogus": 1}"#).is_err());
}

#[test]
fn constant_offset_gives_exact_errors() {
    let t = times();
    let mut a = Traces::constant(&t, &[(5.0, 15.0)], 0.02);
    for e in &mut a.estimate {
        *e += 0.001;
    }
    let m = &fault_metrics(&t, &[a.trace("a")], &MetricOptions::default())[0];
    // Active: t in [5, 15) -> 1000 samples; excluded: [5, 5.3) -> 30 samples.
    assert_eq!(m.size, 0.02);
    assert_eq!(m.samples, 970);
    assert!(close(m.excluded_fraction, 0.03, 1e-12));
    assert!(close(m.rms_error, 0.001, 1e-9));
    assert!(close(m.max_error, 0.001, 1e-9));
    assert!(close(m.rms_rel, 0.05, 1e-9));
    assert!(close(m.max_rel, 0.05, 1e-9));
    // No other fault: nothing counts as crosstalk.
    assert_eq!(m.crosstalk_abs, 0.0);
    assert_eq!(m.crosstalk, 0.0);
    // Before t = 5 the estimate is the offset alone.
    assert_eq!(m.fault_free_max, 0.001);
    assert!(close(m.fault_free_rel, 0.05, 1e-12));
    // An offset of 5 % never enters the 2 % band.
    assert_eq!(m.settle_s, None);
}

#[test]
fn sinusoidal_ripple_rms_is_amp_over_sqrt2() {
    let t = times();
    let amp = 0.002;
    let mut a = Traces::constant(&t, &[(5.0, 15.0)], 0.02);
    for (e, &ti) in a.estimate.iter_mut().zip(&t) {
        *e += amp * (2.0 * std::f64::consts::PI * 10.0 * ti).sin();
    }
    let m = &fault_metrics(&t, &[a.trace("a")], &MetricOptions::default())[0];
    // Counted: [5.3, 15) = 9.7 s = 97 whole periods of 0.1 s, 10 samples each.
    assert_eq!(m.samples, 970);
    let rms = amp / 2f64.sqrt();
    assert!(close(m.rms_error, rms, 1e-9), "{} vs {rms}", m.rms_error);
    assert!(close(m.rms_rel, rms / 0.02, 1e-9));
    // Samples at phases 2πk/10: the largest |sin| is sin(0.4π).
    let max = amp * (0.4 * std::f64::consts::PI).sin();
    assert!(close(m.max_error, max, 1e-9), "{} vs {max}", m.max_error);
    assert!(close(m.max_rel, max / 0.02, 1e-9));
}

#[test]
fn spike_inside_exclusion_window_is_ignored() {
    let t = times();
    let mut a = Traces::constant(&t, &[(5.0, 15.0)], 0.02);
    for e in &mut a.estimate {
        *e += 0.001;
    }
    // After the own onset, and after the onset of `b` inside a's window.
    a.estimate[idx(5.1)] = 1.0;
    a.estimate[idx(10.1)] = 1.0;
    let b = Traces::constant(&t, &[(10.0, 12.0)], 0.05);
    let faults = [a.trace("a"), b.trace("b")];

    let m = &fault_metrics(&t, &faults, &MetricOptions::default())[0];
    // Excluded: [5, 5.3), [10, 10.3), [12, 12.3) -> 90 of 1000.
    assert_eq!(m.samples, 910);
    assert!(close(m.excluded_fraction, 0.09, 1e-12));
    assert!(close(m.max_error, 0.001, 1e-9));

    // Without the other fault's transitions the spike at 10.1 counts.
    let opts = MetricOptions {
        exclude_other_transitions: false,
        ..MetricOptions::default()
    };
    let m = &fault_metrics(&t, &faults, &opts)[0];
    assert_eq!(m.samples, 970);
    assert!(close(m.excluded_fraction, 0.03, 1e-12));
    assert!(close(m.max_error, 0.98, 1e-12));
}

#[test]
fn unexcited_samples_are_excluded_and_counted() {
    let t = times();
    let mut a = Traces::constant(&t, &[(5.0, 15.0)], 0.02);
    for e in &mut a.estimate {
        *e += 0.001;
    }
    for i in idx(8.0)..idx(9.0) {
        a.excited[i] = false;
        a.estimate[i] = 5.0;
    }
    a.estimate[idx(8.5)] = f64::NAN; // even a NaN is ignored while unexcited
    let m = &fault_metrics(&t, &[a.trace("a")], &MetricOptions::default())[0];
    // 30 samples after onset + 100 unexcited of 1000.
    assert_eq!(m.samples, 870);
    assert!(close(m.excluded_fraction, 0.13, 1e-12));
    assert!(close(m.max_error, 0.001, 1e-9));
    assert!(close(m.rms_error, 0.001, 1e-9));
}

#[test]
fn crosstalk_from_bump_during_other_fault() {
    let t = times();
    let mut a = Traces::constant(&t, &[(5.0, 10.0)], 0.02);
    let mut b = Traces::constant(&t, &[(12.0, 18.0)], 0.05);
    // a's estimate while a is absent:
    for i in idx(14.0)..idx(15.0) {
        a.estimate[i] = 0.004; // during b: crosstalk
    }
    a.estimate[idx(10.1)] = 0.5; // within settle_exclusion after a's own end
    a.estimate[idx(11.0)] = 0.9; // no fault active: not crosstalk
    a.estimate[idx(12.1)] = 0.3; // after b's onset
    a.estimate[idx(14.5)] = 0.8; // unexcited
    a.excited[idx(14.5)] = false;
    a.estimate[idx(19.0)] = 0.7; // no fault active
                                 // b's estimate while b is absent and a is active:
    for i in idx(6.0)..idx(7.0) {
        b.estimate[i] = 0.001;
    }
    b.estimate[idx(5.1)] = 0.6; // after a's onset
    let faults = [a.trace("a"), b.trace("b")];

    let m = fault_metrics(&t, &faults, &MetricOptions::default());
    assert_eq!(m[0].crosstalk_abs, 0.004);
    assert!(close(m[0].crosstalk, 0.2, 1e-12));
    assert_eq!(m[1].crosstalk_abs, 0.001);
    assert!(close(m[1].crosstalk, 0.02, 1e-12));
    // Exact estimates inside the windows.
    assert_eq!(m[0].max_error, 0.0);
    assert_eq!(m[1].max_error, 0.0);

    let opts = MetricOptions {
        exclude_other_transitions: false,
        ..MetricOptions::default()
    };
    let m = fault_metrics(&t, &faults, &opts);
    // Own end stays excluded; the other fault's onsets no longer are.
    assert_eq!(m[0].crosstalk_abs, 0.3);
    assert_eq!(m[1].crosstalk_abs, 0.6);
}

#[test]
fn settle_time_of_first_order_approach() {
    let t = times();
    let tau = 0.5;
    let mut a = Traces::constant(&t, &[(5.0, 15.0)], 0.02);
    for (i, &ti) in t.iter().enumerate() {
        if (5.0..15.0).contains(&ti) {
            a.estimate[i] = 0.02 * (1.0 - (-(ti - 5.0) / tau).exp());
        }
    }
    // A large error while unexcited does not reset the settling.
    a.estimate[idx(14.0)] = 1.0;
    a.excited[idx(14.0)] = false;
    // A 5 % bias never settles into the 2 % band.
    let mut b = Traces::constant(&t, &[(5.0, 15.0)], 0.02);
    for e in &mut b.estimate {
        *e *= 0.95;
    }
    let m = fault_metrics(&t, &[a.trace("a"), b.trace("b")], &MetricOptions::default());
    // |error| = 0.02 e^{-(t-5)/τ} <= 0.02 · 0.02  <=>  t - 5 >= τ ln 50.
    let expected = tau * 50f64.ln();
    let settle = m[0].settle_s.expect("settles");
    assert!(
        settle >= expected && settle < expected + DT,
        "{settle} vs {expected}"
    );
    assert_eq!(m[1].settle_s, None);
}

#[test]
fn multiple_windows_take_joint_size_and_worst_settle() {
    let t = times();
    let mut a = Traces::constant(&t, &[(2.0, 4.0), (10.0, 14.0)], 0.0);
    for (i, &ti) in t.iter().enumerate() {
        let (onset, size, tau) = if (2.0..4.0).contains(&ti) {
            (2.0, 0.01, 0.1)
        } else if (10.0..14.0).contains(&ti) {
            (10.0, -0.03, 0.4)
        } else {
            continue;
        };
        a.truth[i] = size;
        a.estimate[i] = size * (1.0 - (-(ti - onset) / tau).exp());
    }
    let m = &fault_metrics(&t, &[a.trace("a")], &MetricOptions::default())[0];
    assert_eq!(m.size, 0.03);
    // 600 active samples, 30 excluded after each onset.
    assert_eq!(m.samples, 540);
    assert!(close(m.excluded_fraction, 0.1, 1e-12));
    // Band = 0.02 · 0.03 = 6e-4. Window 1: 0.01 e^{-s/0.1} <= 6e-4 -> s = 0.1 ln(50/3);
    // window 2: 0.03 e^{-s/0.4} <= 6e-4 -> s = 0.4 ln 50 (the worst).
    let expected = 0.4 * 50f64.ln();
    let settle = m.settle_s.expect("settles");
    assert!(
        settle >= expected && settle < expected + DT,
        "{settle} vs {expected}"
    );
    // Largest counted error: window 2 at its first counted sample s = 0.3.
    let max = 0.03 * (-0.3f64 / 0.4).exp();
    assert!(close(m.max_error, max, 1e-9), "{} vs {max}", m.max_error);
    // Nothing precedes the first onset at t = 2 except zeros.
    assert_eq!(m.fault_free_max, 0.0);
}

#[test]
fn fault_free_max_from_pre_fault_bump() {
    let t = times();
    let mut a = Traces::constant(&t, &[(5.0, 15.0)], 0.02);
    let b = Traces::constant(&t, &[(4.0, 4.8)], 0.05);
    for i in idx(2.0)..idx(2.5) {
        a.estimate[i] = 0.003;
    }
    a.estimate[idx(3.0)] = 1.0; // unexcited: ignored
    a.excited[idx(3.0)] = false;
    // After b's onset (the first onset of the run) this is crosstalk, not fault-free.
    a.estimate[idx(4.5)] = 0.009;
    let m = &fault_metrics(&t, &[a.trace("a"), b.trace("b")], &MetricOptions::default())[0];
    assert_eq!(m.fault_free_max, 0.003);
    assert!(close(m.fault_free_rel, 0.15, 1e-12));
    assert_eq!(m.crosstalk_abs, 0.009);
}

#[test]
fn non_finite_estimate_counts_as_infinite_error() {
    let t = times();
    let mut a = Traces::constant(&t, &[(5.0, 10.0)], 0.02);
    let b = Traces::constant(&t, &[(12.0, 18.0)], 0.05);
    a.estimate[idx(8.0)] = f64::NAN;
    a.estimate[idx(14.0)] = f64::NEG_INFINITY;
    a.estimate[idx(1.0)] = f64::NAN;
    let m = fault_metrics(&t, &[a.trace("a"), b.trace("b")], &MetricOptions::default());
    let a = &m[0];
    assert_eq!(a.max_error, f64::INFINITY);
    assert_eq!(a.rms_error, f64::INFINITY);
    assert_eq!(a.max_rel, f64::INFINITY);
    assert_eq!(a.rms_rel, f64::INFINITY);
    assert_eq!(a.crosstalk_abs, f64::INFINITY);
    assert_eq!(a.crosstalk, f64::INFINITY);
    assert_eq!(a.fault_free_max, f64::INFINITY);
    assert_eq!(a.fault_free_rel, f64::INFINITY);
    // The NaN at t = 8 is outside the band: settled only from the next sample on.
    assert!(close(a.settle_s.expect("settles"), 3.01, 1e-12));
    assert_eq!(a.samples, 470);

    // JSON writes +inf as null and reads null back as +inf.
    let json = serde_json::to_string(&m).unwrap();
    assert!(json.contains("\"max_error\":null"), "{json}");
    let back: Vec<FaultMetrics> = serde_json::from_str(&json).unwrap();
    assert_eq!(back, m);
}

#[test]
fn empty_sets_give_zero() {
    let t = times();
    let a = Traces::constant(&t, &[(5.0, 15.0)], 0.02);
    // Never active, with a small estimate while `a` is active.
    let mut never = Traces::constant(&t, &[], 0.0);
    never.estimate[idx(8.0)] = 0.001;
    // Active but never excited.
    let mut dark = Traces::constant(&t, &[(6.0, 7.0)], 0.01);
    dark.excited = vec![false; N];
    let faults = [a.trace("a"), never.trace("never"), dark.trace("dark")];
    let m = fault_metrics(&t, &faults, &MetricOptions::default());

    let n = &m[1];
    assert_eq!(n.size, 0.0);
    assert_eq!(n.samples, 0);
    assert_eq!(n.rms_error, 0.0);
    assert_eq!(n.max_error, 0.0);
    assert_eq!(n.rms_rel, 0.0);
    assert_eq!(n.max_rel, 0.0);
    assert_eq!(n.excluded_fraction, 0.0);
    assert_eq!(n.settle_s, None);
    assert_eq!(n.fault_free_max, 0.0);
    assert_eq!(n.fault_free_rel, 0.0);
    assert_eq!(n.crosstalk_abs, 0.001);
    assert_eq!(n.crosstalk, f64::INFINITY); // nonzero relative to size 0

    let d = &m[2];
    assert_eq!(d.size, 0.01);
    assert_eq!(d.samples, 0);
    assert_eq!(d.rms_error, 0.0);
    assert_eq!(d.max_error, 0.0);
    assert_eq!(d.excluded_fraction, 1.0);
    assert_eq!(d.settle_s, None);
    assert_eq!(d.crosstalk_abs, 0.0);

    // No faults, no samples.
    assert!(fault_metrics(&[], &[], &MetricOptions::default()).is_empty());
}

#[test]
#[should_panic(expected = "expected 2000")]
fn mismatched_lengths_panic() {
    let t = times();
    let a = Traces::constant(&t, &[(5.0, 15.0)], 0.02);
    let short = &a.estimate[..10];
    let trace = FaultTrace {
        estimate: short,
        ..a.trace("a")
    };
    fault_metrics(&t, &[trace], &MetricOptions::default());
}
