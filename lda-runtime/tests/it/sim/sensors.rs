//! Every sensor imperfection of a scenario, on a run of the cart model, against the expected
//! measurement computed from the recorded true states another way: by the defining property
//! of each effect (an offset, a multiple of the step, a clamp, a shift by whole samples) or,
//! for the random ones, by their statistics. And the seed: the same seed gives the same
//! trace byte for byte, another seed another trace.

use crate::common::{cart, column, run, scenario, Files};
use serde_json::{json, Value};

/// Open loop u = 3 sin 5t, so x and v swing both ways; 2 s at 1 kHz.
fn with_sensors(sensors: Value) -> (Files, crate::common::Kept) {
    let mut s = scenario(
        "model.json",
        json!({ "kind": "open_loop", "u": { "u": "3*sin(5*t)" } }),
    );
    s["sensors"] = sensors;
    let files = Files::new(&cart(), &s);
    let kept = run(&files.scenario(), &files.model()).unwrap_or_else(|e| panic!("{e}"));
    (files, kept)
}

/// (true x, measured x) over the run.
fn x_pair(k: &crate::common::Kept) -> (Vec<f64>, Vec<f64>) {
    (column(&k.x, 0), column(&k.y, 0))
}

#[test]
fn a_bias_is_an_offset_and_the_other_output_is_untouched() {
    let (_f, k) = with_sensors(json!({ "x": { "bias": 0.25 } }));
    let (x, y) = x_pair(&k);
    assert!(x
        .iter()
        .zip(&y)
        .all(|(x, y)| (y - x - 0.25).abs() <= 1e-15 * (1.0 + x.abs())));
    assert_eq!(column(&k.x, 1), column(&k.y, 1), "v is measured ideally");
}

#[test]
fn a_quantum_gives_multiples_of_the_step_within_half_a_step() {
    let q = 0.01;
    let (_f, k) = with_sensors(json!({ "x": { "quantum": q } }));
    let (x, y) = x_pair(&k);
    let levels: std::collections::BTreeSet<i64> =
        y.iter().map(|v| (v / q).round() as i64).collect();
    for (x, y) in x.iter().zip(&y) {
        let n = y / q;
        assert!((n - n.round()).abs() < 1e-9, "{y} is not a multiple of {q}");
        assert!((y - x).abs() <= q / 2.0 * (1.0 + 1e-9), "{y} vs {x}");
    }
    assert!(
        levels.len() > 10,
        "the swing crosses many levels: {}",
        levels.len()
    );
}

#[test]
fn bits_over_a_range_quantize_at_the_span_over_two_to_the_bits() {
    // 8 bits over [−0.5, 0.5]: q = 1/256, and values beyond the range saturate.
    let (_f, k) = with_sensors(json!({ "x": { "bits": 8, "range": [-0.5, 0.5] } }));
    let (x, y) = x_pair(&k);
    let q = 1.0 / 256.0;
    for (x, y) in x.iter().zip(&y) {
        let clamped = x.clamp(-0.5, 0.5);
        assert!((y - clamped).abs() <= q / 2.0 * (1.0 + 1e-9), "{y} vs {x}");
        let n = y / q;
        assert!((n - n.round()).abs() < 1e-9);
    }
}

#[test]
// The limits written out, not by `clamp`, which the sensor itself uses.
#[allow(clippy::manual_clamp)]
fn saturation_clamps_to_its_limits() {
    let (_f, k) = with_sensors(json!({ "v": { "saturation": [-0.2, 0.3] } }));
    let (v, y) = (column(&k.x, 1), column(&k.y, 1));
    let hits = v.iter().filter(|v| **v > 0.3 || **v < -0.2).count();
    assert!(hits > 100, "the speed leaves the limits: {hits} samples");
    for (v, y) in v.iter().zip(&y) {
        let limited = if *v > 0.3 {
            0.3
        } else if *v < -0.2 {
            -0.2
        } else {
            *v
        };
        assert_eq!(*y, limited);
    }
}

#[test]
fn a_delay_shifts_the_measurement_by_whole_samples() {
    let d = 7;
    let (_f, k) = with_sensors(json!({ "x": { "delay": d } }));
    let (x, y) = x_pair(&k);
    for i in 0..y.len() {
        assert_eq!(y[i], x[i.saturating_sub(d)], "sample {i}");
    }
}

#[test]
fn noise_is_white_with_the_deviation_given() {
    let sigma = 0.05;
    let (_f, k) = with_sensors(json!({ "x": { "noise": sigma } }));
    let (x, y) = x_pair(&k);
    let e: Vec<f64> = y.iter().zip(&x).map(|(y, x)| y - x).collect();
    let n = e.len() as f64;
    let mean = e.iter().sum::<f64>() / n;
    let sd = (e.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt();
    let lag1 = e
        .windows(2)
        .map(|w| (w[0] - mean) * (w[1] - mean))
        .sum::<f64>()
        / n
        / sd.powi(2);
    // 2001 samples: standard errors σ/√n ≈ 0.0011 (mean), σ/√(2n) ≈ 0.0008 (sd), 1/√n ≈
    // 0.022 (lag-1 correlation); bounds at about 4.5 standard errors.
    assert!(mean.abs() < 0.005, "{mean}");
    assert!((sd - sigma).abs() < 0.004, "{sd}");
    assert!(lag1.abs() < 0.1, "{lag1}");
}

#[test]
fn drift_is_a_random_walk_of_the_bias_at_its_rate() {
    // Increments of y − x have variance drift² Δt = 0.2² · 1e-3 = 4e-5, and they are
    // uncorrelated; the walk starts at the bias.
    let (_f, k) = with_sensors(json!({ "x": { "bias": 0.1, "drift": 0.2 } }));
    let (x, y) = x_pair(&k);
    let e: Vec<f64> = y.iter().zip(&x).map(|(y, x)| y - x).collect();
    assert!((e[0] - 0.1).abs() < 1e-12, "{}", e[0]);
    let inc: Vec<f64> = e.windows(2).map(|w| w[1] - w[0]).collect();
    let var = inc.iter().map(|d| d * d).sum::<f64>() / inc.len() as f64;
    // Relative standard error of a variance of 2000 draws: √(2/2000) ≈ 3.2 %.
    assert!((var / 4e-5 - 1.0).abs() < 0.15, "{var}");
    let lag1 = inc.windows(2).map(|w| w[0] * w[1]).sum::<f64>() / inc.len() as f64 / var;
    assert!(lag1.abs() < 0.1, "{lag1}");
}

#[test]
fn the_controller_sees_the_measured_outputs() {
    // An expressions controller u = −10·x_measured: with a bias b on x, u = −10(x + b).
    let mut s = scenario(
        "model.json",
        json!({ "kind": "expressions", "references": {}, "u": { "u": "-10*x + 3*sin(5*t)" } }),
    );
    s["sensors"] = json!({ "x": { "bias": 0.5 } });
    let files = Files::new(&cart(), &s);
    let k = run(&files.scenario(), &files.model()).unwrap_or_else(|e| panic!("{e}"));
    for ((t, x), u) in k.t.iter().zip(column(&k.x, 0)).zip(column(&k.u, 0)) {
        let expected = -10.0 * (x + 0.5) + 3.0 * (5.0 * t).sin();
        assert!(
            (u - expected).abs() <= 1e-12 * (1.0 + expected.abs()),
            "{u} vs {expected}"
        );
    }
}

/// trace.csv of a run of every random effect with `seed`.
fn trace_with_seed(seed: u64) -> Vec<u8> {
    use lda_runtime::out::output::CsvRecorder;
    let mut s = scenario(
        "model.json",
        json!({ "kind": "open_loop", "u": { "u": "3*sin(5*t)" } }),
    );
    s["seed"] = json!(seed);
    s["sensors"] = json!({
        "x": { "noise": 0.01, "bias": 0.02, "drift": 0.1, "quantum": 1e-3, "delay": 2 },
        "v": { "noise": 0.05, "saturation": 1.0 }
    });
    let files = Files::new(&cart(), &s);
    let path = files.path("trace.csv");
    let mut csv = CsvRecorder::create(&path).unwrap_or_else(|e| panic!("{e}"));
    let mut go = |_: f64| true;
    let options = lda_runtime::run::simulate::RunOptions {
        limits: lda_runtime::run::cost::Limits::default(),
        decimate: 1,
        recorder: Some(&mut csv),
        progress: &mut go,
    };
    lda_runtime::run::simulate::run_recorded(&files.scenario(), &files.model(), &mut [], options)
        .unwrap_or_else(|e| panic!("{e}"));
    drop(csv);
    std::fs::read(&path).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn the_same_seed_gives_the_same_trace_byte_for_byte_another_seed_another() {
    let a = trace_with_seed(42);
    assert!(a.len() > 10_000);
    assert_eq!(a, trace_with_seed(42));
    assert_ne!(a, trace_with_seed(43));
}

#[test]
fn invalid_sensors_are_refused_at_their_json_path() {
    for (sensor, path, says) in [
        (
            json!({ "x": { "noise": -1.0 } }),
            "$.sensors.x.noise",
            "must be 0 or between 1e-12 and 1e12, got -1",
        ),
        (
            json!({ "x": { "bits": 12 } }),
            "$.sensors.x.bits",
            "needs a `range`",
        ),
        (
            json!({ "x": { "saturation": [1.0, -1.0] } }),
            "$.sensors.x.saturation",
            "lo < hi",
        ),
        (
            json!({ "x": { "saturation": "high" } }),
            "$.sensors.x.saturation",
            "[lo, hi]",
        ),
        (
            json!({ "x": { "bits": 8, "range": [-1e308, 1e308] } }),
            "$.sensors.x.range",
            "|value| ≤ 1e12, got -1e308",
        ),
        (
            json!({ "x": { "quantum": 0.1, "bits": 8, "range": [0, 1] } }),
            "$.sensors.x.quantum",
            "not both",
        ),
    ] {
        let mut s = scenario(
            "model.json",
            json!({ "kind": "open_loop", "u": { "u": "0" } }),
        );
        s["sensors"] = sensor;
        let files = Files::new(&cart(), &s);
        let e = lda_runtime::run::scenario::Scenario::from_file(&files.path("scenario.json"))
            .err()
            .unwrap_or_else(|| panic!("{path}: accepted"));
        assert_eq!(e.location.path.as_deref(), Some(path), "{e}");
        assert!(e.to_string().contains(says), "{e}");
    }
    // An output the model does not have: at the start of the run.
    let mut s = scenario(
        "model.json",
        json!({ "kind": "open_loop", "u": { "u": "0" } }),
    );
    s["sensors"] = json!({ "xx": { "bias": 1.0 } });
    let files = Files::new(&cart(), &s);
    let e = run(&files.scenario(), &files.model())
        .err()
        .unwrap_or_else(|| panic!("ran"));
    let text = e.to_string();
    assert!(
        text.contains("$.sensors.xx") && text.contains("did you mean"),
        "{text}"
    );
}

/// A feedback u = −10x − 2v + 3 sin 5t of the measured outputs, with noisy sensors: with
/// `"controller_inputs": "true"` the controller reads the true outputs, so the plant and u are
/// bit for bit those of the ideal run while the recorded outputs are noisy; with the default
/// the noise reaches u.
#[test]
fn a_controller_on_the_true_outputs_leaves_the_plant_as_with_ideal_sensors() {
    let feedback = json!({ "kind": "expressions", "u": { "u": "-10*x - 2*v + 3*sin(5*t)" } });
    let runs = |inputs: Option<&str>, sensors: Value| {
        let mut s = scenario("model.json", feedback.clone());
        s["sensors"] = sensors;
        if let Some(i) = inputs {
            s["controller_inputs"] = json!(i);
        }
        let files = Files::new(&cart(), &s);
        run(&files.scenario(), &files.model()).unwrap_or_else(|e| panic!("{e}"))
    };
    let noisy = json!({ "x": { "noise": 0.05, "bias": 0.1 }, "v": { "noise": 0.2 } });
    let ideal = runs(None, json!({}));
    let truth = runs(Some("true"), noisy.clone());
    let measured = runs(Some("measured"), noisy);
    assert_eq!(truth.x, ideal.x, "the plant follows the ideal run");
    assert_eq!(truth.u, ideal.u, "u is computed from the true outputs");
    assert_ne!(truth.y, ideal.y, "the observers' outputs are still noisy");
    assert_ne!(measured.u, ideal.u, "by default the noise reaches u");
}
