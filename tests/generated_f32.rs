//! Single precision: the servo's observers generated with `float = f32`, run on both
//! section-5 scenarios (samples rounded to f32 as a firmware would store them), against the
//! same observers in f64.
//!
//! The f32 bank is right where its estimate stays within 1 % of the fault's size (RMS over
//! the samples where the fault is active and both banks excited) of the f64 bank's. O1 is the
//! hard case: its x*₃ = c·i_g/H·a_m integrates the motor angle open loop (~10⁴ in f32, an
//! ulp of 10⁻³) against c·i_g²/H·a_g, where the fault moves the difference by ~10⁻³. Three
//! things keep it (lda_kernel): the intervals on the window's own clock, the state summed in
//! two words, and Δt stepped as hi + lo (`Period`: 5·10⁻⁵ s is not exact in f32, and a clock
//! gain error of 2.6·10⁻⁸ alone costs O1 4 % of d1).

use lda_runtime::bank::{generated, generated_f32, VariantBank};
use lda_runtime::observer::Variant;
use lda_runtime::scenario::Scenario;
use lda_runtime::simulate::{run_with, Outcome};
use lda_synth::Model;
use std::path::Path;

mod f64_banks {
    lda_macros::observers!("models/servo.json", module = servo);
}

mod f32_banks {
    lda_macros::observers!("models/servo.json", float = f32, module = servo);
}

fn run(name: &str, bank: VariantBank) -> Outcome {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("models/scenarios/{name}.json"));
    let mut s = Scenario::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
    s.variants = vec![Variant::Exact];
    let model = Model::from_file(&s.model).unwrap_or_else(|e| panic!("{e}"));
    run_with(&s, &model, &mut [bank], &mut |_| {}).unwrap_or_else(|e| panic!("{e}"))
}

fn compare(name: &str) {
    let wide = run(name, generated::<f64_banks::servo::Cores>(Variant::Exact));
    let narrow = run(
        name,
        generated_f32::<f32_banks::servo::Cores>(Variant::Exact),
    );
    let (mw, mn) = (
        &wide.metrics.variants["exact"],
        &narrow.metrics.variants["exact"],
    );
    let mut worst = Vec::new();
    for (k, fault) in wide.trace.faults.iter().enumerate() {
        let (a, b) = (&wide.trace.observers[k], &narrow.trace.observers[k]);
        assert_eq!((&a.fault, &b.fault), (fault, fault));
        let size = mw[fault].size;
        // RMS of the f32 − f64 difference over the samples where the fault is active and
        // both are excited (the held samples repeat an earlier value).
        let (mut sum, mut n) = (0.0, 0usize);
        for j in 0..a.size.len() {
            if wide.trace.truth[k][j] != 0.0 && a.excited[j] && b.excited[j] {
                sum += (a.size[j] - b.size[j]).powi(2);
                n += 1;
            }
        }
        let diff = (sum / n as f64).sqrt() / size;
        eprintln!(
            "{name} {fault}: rms_rel f64 {:.4} %, f32 {:.4} %; f32 − f64 RMS {:.4} % of the size",
            100.0 * mw[fault].rms_rel,
            100.0 * mn[fault].rms_rel,
            100.0 * diff
        );
        assert!(n > 1000, "{name} {fault}: only {n} samples compared");
        worst.push((fault.clone(), diff));
    }
    for (fault, diff) in worst {
        assert!(
            diff <= 0.01,
            "{name} {fault}: the f32 observer differs from the f64 one by {:.3} % RMS of the size",
            100.0 * diff
        );
    }
}

#[test]
fn f32_observers_follow_f64_on_constant_faults() {
    compare("paper-constant");
}

#[test]
fn f32_observers_follow_f64_on_sinusoidal_faults() {
    compare("paper-variable");
}
