//! Every scenario of the model library runs and identifies each fault's size: the exact
//! observers (generic runtime, with the Φ̇x correction) on ideal sensors reach rms_rel ≤ 2 %
//! for every fault, see the other faults come and go without a large crosstalk, and count
//! enough samples for the figure to mean something.
//!
//! Cost: the five runs take about 9 s together with opt-level 3 (the 20 kHz, 30 s servo
//! scenario is nearly all of it); only the `exact` variant is run.

use lda_runtime::observe::observer::Variant;
use lda_runtime::run::scenario::Scenario;
use lda_runtime::run::simulate::{run_with, runtime_banks, ScenarioMetrics};
use lda_synth::{Analysis, Design, Model};
use std::path::Path;

/// Largest rms_rel accepted (the 2 %).
const RMS_REL: f64 = 0.02;
/// Largest crosstalk accepted, relative to the fault's size: an observer must be blind to
/// the other faults, up to the discretisation.
const CROSSTALK: f64 = 0.05;
/// Largest share of a fault's active samples that may be excluded (transitions, not
/// excited): above it the rms figure would describe too little of the window.
const EXCLUDED: f64 = 0.5;

/// The library's scenarios and the faults each must identify.
const SCENARIOS: [(&str, &[&str]); 5] = [
    ("servo-encoder", &["d1", "d2", "d3"]),
    ("servo-encoder-1khz", &["d1", "d2", "d3"]),
    ("dc-motor", &["d1", "d2"]),
    ("two-mass", &["d1", "d2", "d3"]),
    ("electro-hydraulic", &["d1", "d2", "d3"]),
];

/// The metrics of the exact runtime observers on the scenario `name`.
fn metrics(name: &str) -> ScenarioMetrics {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("models/scenarios/{name}.json"));
    let mut s = Scenario::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
    assert!(
        s.sensors.is_empty(),
        "{name}: the library scenarios use ideal sensors"
    );
    s.variants = vec![Variant::Exact];
    let model = Model::from_file(&s.model).unwrap_or_else(|e| panic!("{e}"));
    let design = Analysis::of(&model)
        .and_then(|a| Design::new(&a))
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    let mut banks = runtime_banks(&s, &design).unwrap_or_else(|e| panic!("{name}: {e}"));
    run_with(&s, &model, &mut banks, &mut |_| {})
        .unwrap_or_else(|e| panic!("{name}: {e}"))
        .metrics
}

#[test]
fn every_library_fault_is_identified_within_two_percent() {
    for (name, faults) in SCENARIOS {
        let m = metrics(name);
        assert_eq!(m.controller, "expressions", "{name}: controller kind");
        let exact = &m.variants["exact"];
        let got: Vec<&str> = exact.keys().map(String::as_str).collect();
        assert_eq!(got, faults, "{name}: faults with metrics");
        for (fault, x) in exact {
            let at = format!("{name} {fault}");
            assert!(x.size > 0.0 && x.samples > 0, "{at}: never active: {x:?}");
            assert!(
                x.rms_rel <= RMS_REL,
                "{at}: rms_rel {} > {RMS_REL}: {x:?}",
                x.rms_rel
            );
            assert!(
                x.crosstalk <= CROSSTALK,
                "{at}: crosstalk {}: {x:?}",
                x.crosstalk
            );
            assert!(
                x.excluded_fraction <= EXCLUDED,
                "{at}: excluded {}: {x:?}",
                x.excluded_fraction
            );
        }
    }
}
