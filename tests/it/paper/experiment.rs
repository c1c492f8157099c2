//! The section-5 experiment: accuracy of the exact observers, and metrics that do not depend
//! on the discretisation (plant step halved and sample rate doubled together).
//!
//! The observers are the ones `observers!` generates from `models/servo.json`: the generic
//! runtime computes the same estimates to the last bit (`generated_equivalence.rs` checks it
//! on both scenarios), in a fraction of the time.

use lda_runtime::assess::metrics::FaultMetrics;
use lda_runtime::observe::bank::generated;
use lda_runtime::observe::observer::Variant;
use lda_runtime::run::scenario::Scenario;
use lda_runtime::run::simulate::{run_with, ScenarioMetrics};
use lda_synth::Model;
use std::path::Path;

use lda_test_support::generated::exact;

fn scenario(name: &str) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("models/scenarios/{name}.json"));
    Scenario::from_file(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// The metrics of the exact observers on `s`.
fn metrics(s: &Scenario) -> ScenarioMetrics {
    let model = Model::from_file(&s.model).unwrap_or_else(|e| panic!("{e}"));
    let mut s = s.clone();
    s.variants = vec![Variant::Exact];
    let mut banks = vec![generated::<exact::servo::Cores>(Variant::Exact)];
    run_with(&s, &model, &mut banks, &mut |_| {})
        .unwrap_or_else(|e| panic!("{e}"))
        .metrics
}

/// The metrics that must agree, by name, with the floor below which differences do not
/// count: 1e-4 of the fault's size for absolute metrics, 1e-4 for relative ones.
fn values(m: &FaultMetrics) -> [(&'static str, f64, f64); 7] {
    let abs = 1e-4 * m.size;
    [
        ("rms_error", m.rms_error, abs),
        ("max_error", m.max_error, abs),
        ("rms_rel", m.rms_rel, 1e-4),
        ("max_rel", m.max_rel, 1e-4),
        ("excluded_fraction", m.excluded_fraction, 1e-4),
        ("crosstalk", m.crosstalk, 1e-4),
        ("fault_free_max", m.fault_free_max, abs),
    ]
}

/// The accuracy the section-5 issue asks of the exact observers.
fn assert_accuracy(name: &str, m: &ScenarioMetrics) {
    for (fault, x) in &m.variants["exact"] {
        let at = format!("{name} {fault}");
        if name == "paper-constant" {
            assert!(x.rms_rel <= 0.01 && x.max_rel <= 0.05, "{at}: {x:?}");
        } else {
            assert!(x.rms_rel <= 0.02, "{at}: {x:?}");
        }
        assert!(x.crosstalk <= 1e-3, "{at}: crosstalk {}", x.crosstalk);
        assert!(
            x.excluded_fraction <= 0.1,
            "{at}: excluded {}",
            x.excluded_fraction
        );
    }
    // The loop keeps the plant physical: peaks of 22.6 A and 16.3 V are measured.
    let servo = m
        .plant
        .servo
        .as_ref()
        .unwrap_or_else(|| panic!("{name}: no servo summary"));
    assert!(
        servo.peak_current < 30.0 && servo.peak_voltage < 24.0,
        "{name}: {:?}",
        m.plant
    );
}

#[test]
fn section5_accuracy_and_independence_of_the_discretisation() {
    for name in ["paper-constant", "paper-variable"] {
        let base = scenario(name);
        let mut fine = base.clone();
        fine.plant_step /= 2.0;
        fine.sample_rate *= 2.0;
        let (a, b) = (metrics(&base), metrics(&fine));
        assert_accuracy(name, &a);
        for (fault, mb) in &b.variants["exact"] {
            let ma = &a.variants["exact"][fault];
            for ((what, x, floor), (_, y, _)) in values(ma).iter().zip(values(mb)) {
                let tol = (0.1 * x.abs().max(y.abs())).max(*floor);
                println!("{name} {fault} {what}: {x:.4e} vs {y:.4e}");
                assert!(
                    (x - y).abs() <= tol,
                    "{name} {fault} {what}: {x:e} vs {y:e}"
                );
            }
        }
    }
}
