//! The lag a varying fault is seen with: predicted from the placed poles (the first
//! moment of the closed loop's lag), scored by the metrics code against the measured error.

use lda_runtime::assess::metrics::{fault_metrics, FaultTrace, MetricOptions, Window};
use lda_runtime::observe::observer::Variant;
use lda_runtime::out::format::{percent, pole, two_digits, NONE};
use lda_runtime::run::scenario::Scenario;
use lda_runtime::run::simulate::Outcome;
use lda_runtime::run::trace::{ObserverTrace, Trace};
use lda_synth::design::feedback::Complex64;
use lda_synth::report::GainsReport;
use lda_synth::Design;
use std::fmt::Write;

/// The lag of one fault's estimate: predicted from the poles, and measured.
struct Lag {
    fault: String,
    poles: Vec<Complex64>,
    /// τ = Σ 1/|p| (s).
    tau: f64,
    /// rms_rel of the true size delayed by τ, over the counted samples of the run.
    predicted: f64,
    /// rms_rel of the exact observer.
    measured: f64,
}

/// The first moment of 1/P(s) for the poles p_i: τ = P'(0)/P(0) = Σ −1/p_i (the real part;
/// conjugate pairs sum to a real number).
fn lag_of(poles: &[Complex64]) -> f64 {
    poles.iter().map(|p| (-1.0 / p).re).sum()
}

/// `y` at time `tq` by linear interpolation in the samples `(t, y)` (held at the ends).
fn at(t: &[f64], y: &[f64], tq: f64) -> f64 {
    let i = t.partition_point(|&x| x <= tq);
    match (i.checked_sub(1), y.get(i)) {
        (None, _) => y.first().copied().unwrap_or(0.0),
        (Some(k), None) => y.get(k).copied().unwrap_or(0.0),
        (Some(k), Some(&b)) => {
            let a = y[k];
            let w = (tq - t[k]) / (t[i] - t[k]);
            a + (b - a) * w
        }
    }
}

/// A fault the lag is predicted for: its index in the trace, its exact observer's trace,
/// its poles.
type Row<'a> = (usize, &'a ObserverTrace, Vec<Complex64>);

/// The faults whose rows fit the trace. A fault left out here would not exclude the samples
/// after its transitions, so every fault with an exact observer enters (τ = 0 without
/// poles: no lag).
fn rows<'a>(tr: &'a Trace, d: &Design) -> Vec<Row<'a>> {
    let g = GainsReport::new(d);
    let n = tr.t.len();
    tr.faults
        .iter()
        .enumerate()
        .filter_map(|(j, f)| {
            let ob = tr
                .observers
                .iter()
                .find(|ob| ob.variant == Variant::Exact && ob.fault == *f)?;
            let poles = g
                .observers
                .iter()
                .find(|e| e.fault == *f)
                .map_or(Vec::new(), |e| e.feedback.poles.clone());
            (tr.truth.get(j)?.len() == n && ob.excited.len() == n).then_some((j, ob, poles))
        })
        .collect()
}

/// The lag each exact observer's estimate has behind its fault, predicted from the poles of
/// `d` and measured in `o`: the true size delayed by τ is scored by the metrics code over
/// the samples the measured metric counts (same windows, transitions, excited flags).
fn lags(s: &Scenario, o: &Outcome, d: &Design) -> Vec<Lag> {
    let tr = &o.trace;
    let rows = rows(tr, d);
    let delayed: Vec<Vec<f64>> = rows
        .iter()
        .map(|(j, _, poles)| {
            let tau = lag_of(poles);
            tr.t.iter()
                .map(|&t| at(&tr.t, &tr.truth[*j], t - tau))
                .collect()
        })
        .collect();
    let traces: Vec<FaultTrace> = rows
        .iter()
        .zip(&delayed)
        .map(|((j, ob, _), est)| FaultTrace {
            name: &tr.faults[*j],
            windows: s
                .faults
                .iter()
                .filter(|f| f.fault == tr.faults[*j])
                .map(|f| Window {
                    start: f.start,
                    end: f.end,
                })
                .collect(),
            truth: &tr.truth[*j],
            estimate: est,
            excited: &ob.excited,
        })
        .collect();
    // The options `lda_runtime::run::simulate` scores every run with.
    let predicted = fault_metrics(&tr.t, &traces, &MetricOptions::default());
    rows.iter()
        .zip(predicted)
        .filter_map(|((j, _, poles), p)| {
            let f = &tr.faults[*j];
            let measured = o.metrics.variants.get(Variant::Exact.name())?.get(f)?;
            Some(Lag {
                fault: f.clone(),
                poles: poles.clone(),
                tau: lag_of(poles),
                predicted: p.rms_rel,
                measured: measured.rms_rel,
            })
        })
        .collect()
}

/// The lag paragraph of a scenario whose faults vary (nothing where the lag costs nothing).
pub(super) fn lag_section(out: &mut String, s: &Scenario, o: &Outcome, d: &Design) {
    let lags = lags(s, o, d);
    if !lags.iter().any(|l| l.predicted > 0.0) {
        return;
    }
    let _ = writeln!(
        out,
        "**Lag of a varying fault.** The additive estimate d̂ follows the fault d through \
         1/P(s), P the closed loop's characteristic polynomial with P(0) = 1 (eq. 20; T/(s + T) \
         for the proportional scheme), and the size divides it by the regressor passed through \
         the same lag, so a size θ that varies is seen late by the first moment of that lag, \
         τ = P'(0) = Σ 1/|p_i| over the poles (T_v of the integral scheme, 1/T of the \
         proportional one): an error of about τ·dθ/dt, for a sinusoid of amplitude A and \
         angular rate ω an RMS of A·ωτ/√2 over whole periods. \"Lag alone\" scores the true size \
         delayed by τ, θ(t − τ), with the metrics code over the samples the measured `rms_rel` \
         counts:\n"
    );
    let _ = writeln!(
        out,
        "| fault | poles | τ (ms) | lag alone: rms_rel (% of size) | exact: rms_rel (% of size) | lag / measured |\n|---|---|---|---|---|---|"
    );
    for l in &lags {
        let poles: Vec<String> = l
            .poles
            .iter()
            .filter(|p| p.im >= 0.0)
            .map(|p| pole(*p))
            .collect();
        let ratio = if l.measured > 0.0 {
            percent(l.predicted / l.measured)
        } else {
            NONE.into()
        };
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} | {} | {ratio} |",
            l.fault,
            poles.join(", "),
            two_digits(1e3 * l.tau),
            percent(l.predicted),
            percent(l.measured)
        );
    }
    let _ = writeln!(
        out,
        "\nWhere the ratio is near 100 %, the error of the exact observer is the lag the \
         placed poles imply; faster poles shorten it, at the price of more noise.\n"
    );
}
