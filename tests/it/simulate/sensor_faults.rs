//! A sensor fault through synthesis, identification, the runtime and code generation: the
//! bias of the servo's current sensor (`models/servo-current-bias.json`, y_I = I + b_I).
//!
//! By hand: the observer of the bias is x* = I (order 1) with ẋ* = −R/L·y_I − k_w/L·y_ω +
//! k_u/L·u, so M*_{1,I} = −R/L. With e = Φx − x*, a constant bias b gives ė = F*e − M*_{:,I} b
//! and r = e₁ + N_I b; ẽ = e + N_I b obeys ė̃ = F*ẽ + (R/L) b: the bias acts as an actuator
//! fault of row 1 with f_v = R/L = 1000, which the integral scheme identifies. The friction
//! observers must not read the biased current: their N and M* are zero in the I column.

use lda_runtime::observe::bank::generated;
use lda_runtime::observe::observer::Variant;
use lda_runtime::run::scenario::Scenario;
use lda_runtime::run::simulate::{run_with, runtime_banks};
use lda_synth::{Analysis, Design, Model};
use std::path::Path;

mod gen {
    lda_macros::observers!("models/servo-current-bias.json", module = servo);
}

fn model() -> Model {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/servo-current-bias.json");
    Model::from_file(&path).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn the_bias_observer_is_the_current_row_with_f_v_r_over_l() {
    let m = model();
    let a = Analysis::of(&m).unwrap_or_else(|e| panic!("{e}"));
    let ev = &a.evaluated;
    let (r, l) = (ev.values["R"], ev.values["L"]);
    let i_out = m
        .outputs
        .iter()
        .position(|o| o == "I")
        .unwrap_or_else(|| panic!("no I"));
    let bias = m.fault_index("d_I").unwrap_or_else(|| panic!("no d_I"));
    let o = match &a.observers[bias] {
        Ok(o) => o,
        Err(e) => panic!("{e}"),
    };
    assert_eq!((o.order, o.entry_row), (1, 0));
    assert!((o.fv - r / l).abs() <= 1e-12 * r / l, "f_v = {}", o.fv);
    assert!((o.mstar[(0, i_out)] + r / l).abs() <= 1e-12 * r / l);
    for f in ["d1", "d2"] {
        let i = m.fault_index(f).unwrap_or_else(|| panic!("no {f}"));
        let o = match &a.observers[i] {
            Ok(o) => o,
            Err(e) => panic!("{f}: {e}"),
        };
        assert_eq!(o.n[i_out], 0.0, "{f} reads the biased current in N");
        assert!(
            (0..o.order).all(|k| o.mstar[(k, i_out)] == 0.0),
            "{f} reads the biased current in M*"
        );
        assert!(!o.sees.contains(&bias), "{f} sees the bias");
    }
}

#[test]
fn the_current_sensor_bias_is_identified_within_2_percent_by_runtime_and_generated_observers() {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("models/scenarios/servo-current-bias.json");
    let mut s = Scenario::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
    s.variants = vec![Variant::Exact];
    let m = Model::from_file(&s.model).unwrap_or_else(|e| panic!("{e}"));
    let d = Analysis::of(&m)
        .and_then(|a| Design::new(&a))
        .unwrap_or_else(|e| panic!("{e}"));
    let mut rt = runtime_banks(&s, &d).unwrap_or_else(|e| panic!("{e}"));
    let a = run_with(&s, &m, &mut rt, &mut |_| {}).unwrap_or_else(|e| panic!("{e}"));
    let mut gen = vec![generated::<gen::servo::Cores>(Variant::Exact)];
    let b = run_with(&s, &m, &mut gen, &mut |_| {}).unwrap_or_else(|e| panic!("{e}"));
    for (what, out) in [("runtime", &a), ("generated", &b)] {
        let x = &out.metrics.variants["exact"]["d_I"];
        assert!(x.rms_rel <= 0.02, "{what}: {x:?}");
        assert!(x.excluded_fraction <= 0.1, "{what}: {x:?}");
    }
    let (ea, eb) = (&a.trace.observers, &b.trace.observers);
    let k = ea
        .iter()
        .position(|o| o.fault == "d_I")
        .unwrap_or_else(|| panic!("no d_I"));
    let size = 0.1;
    let worst = ea[k]
        .size
        .iter()
        .zip(&eb[k].size)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    assert!(
        worst <= 1e-9 * size,
        "runtime and generated differ by {worst} A"
    );
}
