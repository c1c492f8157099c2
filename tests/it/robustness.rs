//! The analysis's drift and noise predictions against simulations of the closed loop.

use indexmap::IndexMap;
use lda_runtime::observe::observer::Variant;
use lda_runtime::predict::prediction::Trajectory;
use lda_runtime::run::scenario::{Scenario, Sensor};
use lda_runtime::run::simulate::{run, Mode};
use lda_synth::{Analysis, Design, Model};
use std::path::Path;

fn load(file: &str) -> (Scenario, Model, Design) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("models/scenarios")
        .join(file);
    let mut s = Scenario::from_file(&path).expect("scenario");
    s.variants = vec![Variant::Exact];
    let model = Model::from_file(&s.model).expect("model");
    let design = Design::new(&Analysis::of(&model).expect("analysis")).expect("design");
    (s, model, design)
}

/// Least-squares slope of (t, v) over t ∈ [a, b].
fn slope(points: impl Iterator<Item = (f64, f64)>, a: f64, b: f64) -> f64 {
    let p: Vec<(f64, f64)> = points.filter(|(t, _)| *t >= a && *t <= b).collect();
    let n = p.len() as f64;
    let (mt, mv) = p
        .iter()
        .fold((0.0, 0.0), |(x, y), (t, v)| (x + t / n, y + v / n));
    let num: f64 = p.iter().map(|(t, v)| (t - mt) * (v - mv)).sum();
    let den: f64 = p.iter().map(|(t, _)| (t - mt) * (t - mt)).sum();
    num / den
}

/// `paper-constant` before its first fault with a motor-speed bias of 0.01 rad/s: the drift
/// of the d̂ of O1 and O2 (their open-loop rows integrate the speed) is the analysis's
/// within 10 %.
#[test]
fn the_drift_of_o1_and_o2_under_a_tachometer_bias_is_the_predicted_one() {
    let (mut s, model, design) = load("paper-constant.json");
    s.duration = 4.9;
    let bias: IndexMap<String, Sensor> = [(
        "a_m_dot".to_string(),
        Sensor {
            bias: 0.01,
            ..Sensor::default()
        },
    )]
    .into_iter()
    .collect();
    let traj = Trajectory::of(&s, &model, &design).expect("trajectory");
    let mut biased = s.clone();
    biased.sensors = bias.clone();
    let out = run(&biased, &model, &design, Mode::Full, &mut |_| {}).expect("run");
    for fault in ["d1", "d2"] {
        let predicted = traj.additive_error(fault, &bias).expect("prediction");
        let p = slope(predicted.iter().map(|(t, m, _)| (*t, *m)), 1.0, 4.9);
        let simulated = slope(additive(&out, fault).into_iter(), 1.0, 4.9);
        let ratio = simulated / p;
        println!("{fault}: d̂ drifts {simulated:.5e}/s, predicted {p:.5e}/s (ratio {ratio:.4})");
        assert!(
            (0.9..=1.1).contains(&ratio),
            "{fault}: d̂ drifts {simulated}/s, predicted {p}/s"
        );
    }
}

/// d̂ of `fault` in a run's trace.
fn additive(out: &lda_runtime::run::simulate::Outcome, fault: &str) -> Vec<(f64, f64)> {
    let o = out
        .trace
        .observers
        .iter()
        .find(|o| o.fault == fault)
        .expect("observer");
    out.trace
        .t
        .iter()
        .copied()
        .zip(o.additive.iter().copied())
        .collect()
}

/// A delay of n samples is, to first order, the bias −n·Δt·ẏ (the module docs of
/// `predict::prediction`): `paper-constant` before its first fault with every output 20
/// samples (1 ms) late moves each d̂ by the predicted error. The simulated change (delayed
/// run minus ideal run) is regressed on the prediction over [1, 4.9] s: the slope is within
/// 10 % of 1 and what the prediction leaves is under 20 % of it (RMS).
#[test]
fn a_delay_moves_the_estimates_as_its_first_order_bias_predicts() {
    let (mut s, model, design) = load("paper-constant.json");
    s.duration = 4.9;
    let late = Sensor {
        delay: 20,
        ..Sensor::default()
    };
    let delay: IndexMap<String, Sensor> = ["a_g", "a_m_dot", "I"]
        .iter()
        .map(|y| (y.to_string(), late.clone()))
        .collect();
    let traj = Trajectory::of(&s, &model, &design).expect("trajectory");
    let ideal = run(&s, &model, &design, Mode::Full, &mut |_| {}).expect("ideal run");
    let mut delayed = s.clone();
    delayed.sensors = delay.clone();
    let out = run(&delayed, &model, &design, Mode::Full, &mut |_| {}).expect("delayed run");
    let mut checked = 0;
    for fault in ["d1", "d2", "d3"] {
        let predicted = traj.additive_error(fault, &delay).expect("prediction");
        let (a, b) = (additive(&ideal, fault), additive(&out, fault));
        // The prediction's kept samples, matched to the trace by time.
        let (mut sp, mut pp, mut n) = (0.0, 0.0, 0);
        let mut pairs = Vec::new();
        for (t, mean, _) in predicted.iter().filter(|p| p.0 >= 1.0 && p.0 <= 4.9) {
            let k = a.partition_point(|(u, _)| u < t);
            let (Some(x), Some(y)) = (a.get(k), b.get(k)) else {
                continue;
            };
            let change = y.1 - x.1;
            sp += change * mean;
            pp += mean * mean;
            n += 1;
            pairs.push((change, *mean));
        }
        let rms_p = (pp / n as f64).sqrt();
        if n == 0 || rms_p == 0.0 {
            continue;
        }
        let slope = sp / pp;
        let left = (pairs
            .iter()
            .map(|(c, m)| (c - slope * m).powi(2))
            .sum::<f64>()
            / n as f64)
            .sqrt();
        println!("{fault}: slope {slope:.4}, predicted RMS {rms_p:.4e}, left {left:.4e}");
        assert!((0.9..=1.1).contains(&slope), "{fault}: slope {slope}");
        assert!(left <= 0.2 * rms_p, "{fault}: {left} left of {rms_p}");
        checked += 1;
    }
    assert!(checked > 0, "the delay moves some estimate");
}
