//! The prediction at one point from a hand-made table: every counted field adds what the
//! module docs say, squares never overflow, and the limits are named as not predicted.

use indexmap::IndexMap;
use lda_runtime::predict::prediction::{at_point, effective_noise};
use lda_runtime::sim::sensors::{Saturation, Sensor, MAX_MAGNITUDE};
use lda_synth::diagnose::robustness::{Bias, FaultRobustness, Noise, OutputEffect};

fn effect(bias: Bias, rms: f64, delay: Bias) -> OutputEffect {
    OutputEffect {
        bias,
        noise_rms_per_unit: rms,
        noise: Noise::Stationary { rms },
        delay_per_sample: delay,
    }
}

fn table() -> FaultRobustness {
    let outputs = [
        (
            "y".to_string(),
            effect(
                Bias::Offset { gain: 2.0 },
                1e200,
                Bias::Offset { gain: 0.5 },
            ),
        ),
        (
            "z".to_string(),
            effect(
                Bias::Drift {
                    rate: 0.1,
                    rows: vec![2],
                },
                0.0,
                Bias::Drift {
                    rate: -0.01,
                    rows: vec![2],
                },
            ),
        ),
    ]
    .into_iter()
    .collect();
    FaultRobustness {
        size: "d".into(),
        unit: "N·m".into(),
        regressor: 1.0,
        outputs,
        parameters: IndexMap::new(),
    }
}

/// y: bias 3 through gain 2 and 4 samples of delay through 0.5 per sample give the offset
/// 2·3 + 0.5·4 = 8; z: 10 samples at −0.01/s per sample drift −0.1/s (its bias is 0); the
/// noise σ = 10¹² through 10²⁰⁰ per unit is 10²¹², whose square would overflow.
#[test]
fn delay_bias_and_huge_noise_add_as_derived() {
    let sensors: IndexMap<String, Sensor> = [
        (
            "y".to_string(),
            Sensor {
                bias: 3.0,
                delay: 4,
                noise: MAX_MAGNITUDE,
                ..Sensor::default()
            },
        ),
        (
            "z".to_string(),
            Sensor {
                delay: 10,
                saturation: Some(Saturation::Symmetric(5.0)),
                ..Sensor::default()
            },
        ),
    ]
    .into_iter()
    .collect();
    let p = at_point(&table(), &sensors, 30.0);
    assert_eq!(p.offset, 8.0);
    assert!((p.drift_rate + 0.1).abs() < 1e-15, "{}", p.drift_rate);
    assert!((p.noise_rms / 1e212 - 1.0).abs() < 1e-12, "{}", p.noise_rms);
    assert!(
        p.rms.is_finite() && (p.rms / 1e212 - 1.0).abs() < 1e-12,
        "{}",
        p.rms
    );
    assert_eq!(p.unpredicted, ["z.saturation"]);
    // Without the noise: √(8² + (0.1·30)²/3) = √(64 + 3) exactly as the docs' RMS.
    let mut quiet = sensors.clone();
    quiet["y"].noise = 0.0;
    let p = at_point(&table(), &quiet, 30.0);
    assert!((p.rms - 67f64.sqrt()).abs() < 1e-12, "{}", p.rms);
}

/// σ_eff = √(σ² + q²/12): at the largest σ = q = 10¹² it is 10¹²·√(13/12).
#[test]
fn effective_noise_at_the_largest_values() {
    let s = Sensor {
        noise: MAX_MAGNITUDE,
        quantum: MAX_MAGNITUDE,
        ..Sensor::default()
    };
    let want = MAX_MAGNITUDE * (13.0f64 / 12.0).sqrt();
    assert!((effective_noise(&s) / want - 1.0).abs() < 1e-15);
}
