//! The generated observers (`lda_macros::observers!`) and the generic runtime give the same
//! estimates at every sample of both section-5 scenarios, exact and frozen variants, and the
//! drift-free observers the same bits under a motor-speed bias; the generated drift-free bank
//! steps without allocating.
//!
//! They share the kernel (`lda-kernel`: the window, RK4, the identification law) and the
//! evaluation order of every expression, so in f64 they agree to round-off; the test allows
//! 1e-12 relative.

use lda_runtime::observer::Variant;
use lda_runtime::scenario::Scenario;
use lda_runtime::simulate::{run_with, runtime_banks};
use lda_runtime::trace::Trace;
use lda_synth::{Analysis, Design, Model};
use std::path::Path;

#[path = "common/servo_banks.rs"]
mod servo_banks;
use servo_banks::generated_banks;

#[path = "../lda-runtime/tests/common/counting.rs"]
mod counting;

#[path = "common/trajectory.rs"]
mod trajectory;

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
            let (rel, k) = worst(x, y);
            eprintln!(
                "{name} {} {} {what}: worst relative difference {rel:.3e} at sample {k}",
                oa.variant, oa.fault
            );
            assert!(
                rel <= 1e-12,
                "{name}: {} {} {what} differs by {rel:.3e} (relative) at t = {}: {} vs {}",
                oa.variant,
                oa.fault,
                a.t[k],
                x[k],
                y[k]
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

#[test]
fn the_generated_drift_free_bank_does_not_allocate() {
    use servo_banks::drift_free::servo;
    // The motor speed biased, so that the nuisance is not zero.
    let sample = |t: f64| {
        let (mut y, u, r) = trajectory::sample(t);
        y[1] += 0.01;
        (y, u, r)
    };
    let dt = 1.0 / 20_000.0;
    let (y, u, r) = sample(0.0);
    let mut bank = servo::Bank::new(0.0, &y, &u, &r);
    let before = counting::allocations();
    let mut finite = 0;
    for k in 1..=20_000 {
        let (y, u, r) = sample(k as f64 * dt);
        finite += bank
            .step(&y, &u, &r, dt)
            .iter()
            .filter(|e| e.size.is_finite())
            .count();
    }
    let during = counting::allocations() - before;
    assert_eq!(during, 0, "{during} allocations in 20 000 steps");
    assert_eq!(finite, 3 * 20_000);
    let v = std::hint::black_box(vec![1u8; 16]);
    assert_eq!(counting::allocations() - before, 1, "{}", v.len());
}
