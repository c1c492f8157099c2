//! The generated observers (`lda_macros::observers!`) and the generic runtime give the same
//! estimates, additive estimates and residuals to the last bit at every sample of both
//! section-5 scenarios, every variant (exact, frozen, drift-free), and the drift-free
//! observers the same bits under a motor-speed bias (that the generated drift-free bank steps
//! without allocating is `tests/allocations.rs`).
//!
//! They share the kernel (`lda-kernel`: the window, RK4, the identification law) and the
//! evaluation order of every expression, and neither Rust nor the kernel reassociates or
//! contracts floating-point arithmetic, so the same IEEE operations give the same bits.
//!
//! Single precision (`float = f32`, the f32 tests below): the servo's observers run on both
//! section-5 scenarios (samples rounded to f32 as a firmware would store them), against the
//! same observers in f64. The f32 bank is right where its estimate stays within 1 % of the
//! fault's size (RMS over the samples where the fault is active and both banks excited) of
//! the f64 bank's. O1 is the hard case: its x*₃ = c·i_g/H·a_m integrates the motor angle open
//! loop (~10⁴, an f32 ulp of 10⁻³) against c·i_g²/H·a_g, where the fault moves the difference
//! by ~10⁻³. Three things keep it (lda_kernel): the intervals on the window's own clock, the
//! state summed in two words, and Δt stepped as hi + lo (`Period`: 5·10⁻⁵ s is not exact in
//! f32, and a clock gain error of 2.6·10⁻⁸ alone costs O1 4 % of d1).

use lda_runtime::observe::bank::{generated_f32, VariantBank};
use lda_runtime::observe::observer::Variant;
use lda_runtime::run::scenario::Scenario;
use lda_runtime::run::simulate::{run_with, runtime_banks, Outcome};
use lda_runtime::run::trace::Trace;
use lda_synth::{Analysis, Design, Model};
use std::path::Path;

use lda_test_support::generated::{exact_bank, generated_banks};

fn traces(name: &str) -> (Trace, Trace) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("models/scenarios/{name}.json"));
    let s = Scenario::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
    let model = Model::from_file(&s.model).unwrap_or_else(|e| panic!("{e}"));
    let d = Analysis::of(&model)
        .and_then(|a| Design::new(&a))
        .unwrap_or_else(|e| panic!("{e}"));
    let mut rt = runtime_banks(&s, &d).unwrap_or_else(|e| panic!("{e}"));
    let a = run_with(&s, &model, &mut rt, &mut |_| {}).unwrap_or_else(|e| panic!("{e}"));
    let mut gen = generated_banks(&s);
    let b = run_with(&s, &model, &mut gen, &mut |_| {}).unwrap_or_else(|e| panic!("{e}"));
    (a.trace, b.trace)
}

/// The first sample where `a` and `b` differ in a bit (`None` where every one is the same).
fn first_difference(a: &[f64], b: &[f64]) -> Option<usize> {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .position(|(x, y)| x.to_bits() != y.to_bits())
}

/// Largest |a − b| / max(|a|, |b|) over the samples (0 where both are 0).
fn worst(a: &[f64], b: &[f64]) -> (f64, usize) {
    assert_eq!(a.len(), b.len());
    let mut w = (0.0, 0);
    for (k, (x, y)) in a.iter().zip(b).enumerate() {
        let scale = x.abs().max(y.abs());
        let rel = if x == y { 0.0 } else { (x - y).abs() / scale };
        if rel > w.0 || rel.is_nan() {
            w = (rel, k);
        }
    }
    w
}

fn assert_same(name: &str) {
    let (a, b) = traces(name);
    assert_eq!(a.observers.len(), b.observers.len());
    assert!(a.observers.len() >= 3);
    for (oa, ob) in a.observers.iter().zip(&b.observers) {
        assert_eq!((&oa.fault, &oa.variant), (&ob.fault, &ob.variant));
        // Not vacuous: the observers see their faults.
        assert!(
            oa.size.iter().any(|v| v.abs() > 1e-3),
            "{name}: {} never estimates",
            oa.fault
        );
        for (what, x, y) in [
            ("size", &oa.size, &ob.size),
            ("additive", &oa.additive, &ob.additive),
            ("residual", &oa.residual, &ob.residual),
        ] {
            let k = first_difference(x, y);
            assert!(
                k.is_none(),
                "{name}: {} {} {what} differs at sample {k:?} (relative {:.3e})",
                oa.variant,
                oa.fault,
                worst(x, y).0
            );
        }
        assert_eq!(
            oa.excited, ob.excited,
            "{name}: {} {} excited flags",
            oa.variant, oa.fault
        );
    }
}

#[test]
fn constant_faults_agree() {
    assert_same("paper-constant");
}

#[test]
fn variable_faults_agree() {
    assert_same("paper-variable");
}

#[test]
fn drift_free_observers_agree_to_the_last_bit() {
    let (a, b) = traces("paper-constant-speed-bias");
    let drift: Vec<_> = a
        .observers
        .iter()
        .zip(&b.observers)
        .filter(|(o, _)| o.variant == Variant::DriftFree)
        .collect();
    assert_eq!(drift.len(), 3);
    for (oa, ob) in drift {
        assert_eq!(oa.fault, ob.fault);
        for (what, x, y) in [
            ("size", &oa.size, &ob.size),
            ("additive", &oa.additive, &ob.additive),
            ("residual", &oa.residual, &ob.residual),
        ] {
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            let k = bits(x).iter().zip(bits(y)).position(|(p, q)| *p != q);
            assert!(k.is_none(), "{} {what}: differs at sample {k:?}", oa.fault);
        }
        assert_eq!(oa.excited, ob.excited, "{} excited flags", oa.fault);
    }
}

mod f32_banks {
    lda_macros::observers!("models/servo.json", float = f32, module = servo);
}

fn run_exact(name: &str, bank: VariantBank) -> Outcome {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("models/scenarios/{name}.json"));
    let mut s = Scenario::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
    s.variants = vec![Variant::Exact];
    let model = Model::from_file(&s.model).unwrap_or_else(|e| panic!("{e}"));
    run_with(&s, &model, &mut [bank], &mut |_| {}).unwrap_or_else(|e| panic!("{e}"))
}

fn compare_f32(name: &str) {
    let wide = run_exact(name, exact_bank());
    let narrow = run_exact(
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
    compare_f32("paper-constant");
}

#[test]
fn f32_observers_follow_f64_on_sinusoidal_faults() {
    compare_f32("paper-variable");
}
