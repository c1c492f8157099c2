//! Observer banks with nalgebra's vectors (features `nalgebra` of lda-kernel and
//! lda-runtime): the generated servo bank stepped with `SVector`s and the generic runtime
//! with `DVector`s give the estimates of the array and slice steps, and of each other.

use lda_kernel::vectors::SVectorBank;
use lda_kernel::{Estimate, ObserverBank};
use lda_runtime::observe::observer::{RuntimeBank, Variant};
use lda_runtime::observe::vectors::DVectorBank;
use lda_synth::{Analysis, Design, Model};
use nalgebra::{DVector, SVector};

use lda_test_support::generated::exact::servo;
use lda_test_support::trajectory::sample;

fn runtime() -> RuntimeBank {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/models/servo.json");
    let model = Model::from_file(path.as_ref()).unwrap_or_else(|e| panic!("{e}"));
    let design = Analysis::of(&model)
        .and_then(|a| Design::new(&a))
        .unwrap_or_else(|e| panic!("{e}"));
    RuntimeBank::new(&design, Variant::Exact, 1).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn vector_steps_give_the_estimates_of_array_steps() {
    let dt = 1.0 / 20_000.0;
    let (y, u, r) = sample(0.0);
    let x0 = <servo::Frame as lda_kernel::Frame<f64>>::measured(&y);
    let (mut arrays, mut svectors) = (
        servo::Bank::with_state(0.0, &y, &u, &r, &x0),
        servo::Bank::with_state(0.0, &y, &u, &r, &x0),
    );
    let (mut slices, mut dvectors) = (runtime(), runtime());
    slices
        .restart(0.0, &y, &u, &r, &x0)
        .unwrap_or_else(|e| panic!("{e}"));
    let dv = |v: &[f64]| DVector::from_column_slice(v);
    dvectors
        .restart_dvector(0.0, &dv(&y), &dv(&u), &dv(&r), &dv(&x0))
        .unwrap_or_else(|e| panic!("{e}"));
    let mut excited = 0;
    for k in 1..=4000 {
        let (y, u, r) = sample(k as f64 * dt);
        let a = arrays.step(&y, &u, &r, dt);
        let s = svectors
            .step_svector::<3, 1, 5, 3>(&SVector::from(y), &SVector::from(u), &SVector::from(r), dt)
            .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(s.size, SVector::from(a.map(|e| e.size)), "sample {k}");
        assert_eq!(
            s.residual,
            SVector::from(a.map(|e| e.residual)),
            "sample {k}"
        );
        assert_eq!(s.excited, a.map(|e| e.excited), "sample {k}");
        let mut out = [Estimate::default(); 3];
        slices
            .step(&y, &u, &r, dt, &mut out)
            .unwrap_or_else(|e| panic!("{e}"));
        let d = dvectors
            .step_dvector(&dv(&y), &dv(&u), &dv(&r), dt)
            .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(
            d.size,
            DVector::from_iterator(3, out.iter().map(|e| e.size))
        );
        assert_eq!(
            d.additive,
            DVector::from_iterator(3, out.iter().map(|e| e.additive))
        );
        // The runtime and the generated code: the same observers, to the last bit.
        assert_eq!(d.size.as_slice(), s.size.as_slice(), "sample {k}");
        excited += s.excited.iter().filter(|e| **e).count();
    }
    assert!(
        excited > 3 * 3000,
        "the estimates are mostly computed: {excited}"
    );
}

#[test]
fn vectors_of_the_wrong_length_are_errors() {
    let mut bank = runtime();
    let z = DVector::zeros(2);
    let e = bank.step_dvector(&z, &DVector::zeros(1), &DVector::zeros(5), 1e-3);
    assert_eq!(
        e.err().map(|e| (e.what, e.expected, e.found)),
        Some(("y", 3, 2))
    );
    let (y, u, r) = sample(0.0);
    let mut g = servo::Bank::new(0.0, &y, &u, &r);
    let e = g.step_svector::<3, 1, 5, 2>(
        &SVector::from(y),
        &SVector::from(u),
        &SVector::from(r),
        1e-3,
    );
    assert_eq!(e.err().map(|e| e.what), Some("estimates"));
}
