//! Multiplicative input faults: a fault whose regressor holds an input, d = Δk_u·u/L for a
//! change of the servo's amplifier gain (`models/servo-amplifier.json`, scenario
//! `models/scenarios/servo-amplifier.json`: k_u − 10 %, dk_u = −80, during 1–5 s).
//!
//! - The plant gives the regressor the u it applies: the current equation recomputed from
//!   the recorded samples, L·İ = −k_w·ȧ_m − R·I + (k_u + Δk_u)·u with u held over each
//!   sample interval, gives back Δk_u (trapezoidal rule over each interval, least squares
//!   over the window).
//! - The runtime observers and the generated ones (`lda_macros::observers!` on the same
//!   model file) identify it within 2 % RMS of its size, the lag-matched regressor ψ_f of
//!   ψ = u/L included, and agree with each other to 1e-12 relative at every sample, as on
//!   the paper's scenarios (`tests/it/generated/equivalence.rs`).
//! - The model file may use inputs in a fault's `regressor` and `excitation`, still not in B or
//!   a named expression; the default threshold and ψ scale take the input's `value`.
//!
//! Cost: two runs of 6 s at 20 kHz (exact observers only), about a second each.

use crate::cli;

use cli::{describe, has, input_error, lda, load, Scratch};
use lda_runtime::observe::bank::{generated, VariantBank};
use lda_runtime::observe::observer::Variant;
use lda_runtime::run::scenario::Scenario;
use lda_runtime::run::simulate::{run_recorded, runtime_banks, Outcome, RunOptions};
use lda_runtime::run::trace::{Recorder, Sample, Trace};
use lda_synth::{Analysis, Design, Model};
use serde_json::json;
use std::path::Path;

mod amplifier {
    lda_macros::observers!("models/servo-amplifier.json", module = servo_amplifier);
}

/// The bound on the RMS error of the identified size, relative to the size.
const RMS_REL: f64 = 0.02;

/// What the equivalence tests allow between generated and runtime estimates.
const SAME: f64 = 1e-12;

/// The change of k_u of the scenario (its `size`).
const DK_U: f64 = -80.0;

/// Keeps t, the states and u of every sample.
#[derive(Default)]
struct Samples {
    t: Vec<f64>,
    x: Vec<Vec<f64>>,
    u: Vec<f64>,
}

impl Recorder for Samples {
    fn start(&mut self, _: &Trace) -> std::io::Result<()> {
        Ok(())
    }

    fn sample(&mut self, s: &Sample<'_>) -> std::io::Result<()> {
        self.t.push(s.t);
        self.x.push(s.x.to_vec());
        self.u.push(s.u[0]);
        Ok(())
    }

    fn finish(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

fn scenario() -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/scenarios/servo-amplifier.json");
    let s = Scenario::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
    assert!(s.sensors.is_empty(), "ideal sensors");
    assert_eq!(s.variants, [Variant::Exact]);
    s
}

fn design(model: &Model) -> Design {
    Analysis::of(model)
        .and_then(|a| Design::new(&a))
        .unwrap_or_else(|e| panic!("{e}"))
}

/// A run of `s` with `banks`, and its samples.
fn run(s: &Scenario, model: &Model, banks: &mut [VariantBank]) -> (Outcome, Samples) {
    let mut rec = Samples::default();
    let mut go_on = |_| true;
    let options = RunOptions {
        limits: Default::default(),
        decimate: 1,
        recorder: Some(&mut rec),
        progress: &mut go_on,
    };
    let out = run_recorded(s, model, banks, options).unwrap_or_else(|e| panic!("{e}"));
    (out, rec)
}

/// Parameter `name` of the model.
fn param(model: &Model, name: &str) -> f64 {
    let q = model.parameters.iter().find(|q| q.name == name);
    q.unwrap_or_else(|| panic!("no parameter {name}")).value
}

/// Δk_u from the samples in [a, b): per interval
/// L(I₁ − I₀) + ∫(k_w ȧ_m + R I) dt − k_u u₀ Δt = Δk_u u₀ Δt, solved by least squares.
fn gain_change(model: &Model, rec: &Samples, (a, b): (f64, f64)) -> f64 {
    let [l, r, kw, ku] = ["L", "R", "k_w", "k_u"].map(|p| param(model, p));
    let [i, w] = ["I", "a_m_dot"].map(|n| model.state_index(n).expect("state"));
    let (mut num, mut den) = (0.0, 0.0);
    for k in 0..rec.t.len() - 1 {
        if !(a <= rec.t[k] && rec.t[k] < b) {
            continue;
        }
        let (x0, x1, dt, u) = (&rec.x[k], &rec.x[k + 1], rec.t[k + 1] - rec.t[k], rec.u[k]);
        let losses = 0.5 * dt * (kw * (x0[w] + x1[w]) + r * (x0[i] + x1[i]));
        let rest = l * (x1[i] - x0[i]) + losses - ku * u * dt;
        num += rest * u * dt;
        den += (u * dt) * (u * dt);
    }
    num / den
}

/// Largest |a − b| / max(|a|, |b|) over the samples (0 where both are equal).
fn worst(a: &[f64], b: &[f64]) -> (f64, usize) {
    assert_eq!(a.len(), b.len());
    let mut w = (0.0, 0);
    for (k, (x, y)) in a.iter().zip(b).enumerate() {
        let rel = if x == y {
            0.0
        } else {
            (x - y).abs() / x.abs().max(y.abs())
        };
        if rel > w.0 || rel.is_nan() {
            w = (rel, k);
        }
    }
    w
}

#[test]
fn an_amplifier_gain_fault_is_identified_by_runtime_and_generated_observers_alike() {
    let s = scenario();
    let model = Model::from_file(&s.model).unwrap_or_else(|e| panic!("{e}"));
    let d = design(&model);
    let od = d.observer("d_ku").expect("an observer for d_ku");
    // Like d3 of servo.json, whose row it enters: a first-order observer.
    assert_eq!((od.order, od.entry_row), (1, 0));
    assert_eq!(od.identification.regressor.to_string(), "u/L");

    let mut rt = runtime_banks(&s, &d).unwrap_or_else(|e| panic!("{e}"));
    let (a, rec) = run(&s, &model, &mut rt);
    let mut gen = vec![generated::<amplifier::servo_amplifier::Cores>(
        Variant::Exact,
    )];
    let (b, _) = run(&s, &model, &mut gen);

    // The plant made the fault from the u it applied: the current equation gives Δk_u back
    // inside the window (away from its edges) and nothing outside it.
    let inside = gain_change(&model, &rec, (1.01, 4.99));
    eprintln!("Δk_u from the current equation: {inside}");
    assert!((inside - DK_U).abs() <= 1e-3 * DK_U.abs(), "{inside}");
    for window in [(0.0, 0.99), (5.01, 6.0)] {
        let outside = gain_change(&model, &rec, window);
        assert!(outside.abs() <= 1e-3 * DK_U.abs(), "{window:?}: {outside}");
    }

    for (who, out) in [("runtime", &a), ("generated", &b)] {
        let m = &out.metrics.variants["exact"]["d_ku"];
        eprintln!("{who}: d_ku rms_rel {:.3e}, {m:?}", m.rms_rel);
        assert_eq!(m.size, DK_U.abs(), "{who}: the size is the scenario's");
        assert!(m.samples > 20_000, "{who}: counted samples {m:?}");
        assert!(m.rms_rel <= RMS_REL, "{who}: rms_rel {}: {m:?}", m.rms_rel);
        // u passes through zero inside the window (about 4.64 s): the division is held there.
        let o = out.trace.observers.iter().find(|o| o.fault == "d_ku");
        let held = o
            .expect("d_ku traced")
            .excited
            .iter()
            .filter(|e| !**e)
            .count();
        assert!(held > 0, "{who}: never held");
    }

    assert_eq!(a.trace.observers.len(), b.trace.observers.len());
    for (oa, ob) in a.trace.observers.iter().zip(&b.trace.observers) {
        assert_eq!((&oa.fault, oa.variant), (&ob.fault, ob.variant));
        for (what, x, y) in [
            ("size", &oa.size, &ob.size),
            ("additive", &oa.additive, &ob.additive),
            ("residual", &oa.residual, &ob.residual),
        ] {
            let (rel, k) = worst(x, y);
            eprintln!("{} {what}: worst relative difference {rel:.3e}", oa.fault);
            assert!(
                rel <= SAME,
                "{} {what} differs by {rel:.3e} at t = {}: {} vs {}",
                oa.fault,
                a.trace.t[k],
                x[k],
                y[k]
            );
        }
        assert_eq!(oa.excited, ob.excited, "{} excited flags", oa.fault);
    }
}

/// `models/servo-amplifier.json` changed by `change`, written into `dir`.
fn amplifier_with(
    dir: &Scratch,
    name: &str,
    change: impl FnOnce(&mut serde_json::Value),
) -> String {
    let mut m = load("models/servo-amplifier.json");
    change(&mut m);
    dir.json(name, &m)
}

#[test]
fn inputs_may_be_in_a_regressor_or_an_excitation_but_not_in_b_or_a_named_expression() {
    let dir = Scratch::new();
    // The file as it is: `u/L` and `u`.
    let ok = lda(&["derive", "models/servo-amplifier.json"]);
    assert_eq!(ok.status, Some(0), "{}", describe(&ok));
    assert!(ok.stdout.contains("dk_u = d/(u/L)"), "{}", describe(&ok));
    let in_b = amplifier_with(&dir, "b.json", |m| m["B"][4] = json!("u"));
    let in_named = amplifier_with(&dir, "named.json", |m| {
        m["expressions"]["U"] = json!({ "expr": "k_u*u", "unit": "V" });
    });
    for (file, path) in [(in_b, "$.B[4]"), (in_named, "$.expressions.U.expr")] {
        let line = input_error(&lda(&["derive", file.as_str()]));
        has(
            &line,
            &[
                path,
                "the input `u` may enter only through G",
                "`regressor`",
            ],
        );
    }
}

#[test]
fn the_default_threshold_and_scale_take_the_input_value() {
    let dir = Scratch::new();
    let file = amplifier_with(&dir, "defaults.json", |m| {
        let f = m["faults"][2].as_object_mut().expect("fault");
        f.remove("min_excitation");
        f.remove("excitation");
    });
    let model = Model::from_file(Path::new(&file)).unwrap_or_else(|e| panic!("{e}"));
    let d = design(&model);
    let law = &d.observer("d_ku").expect("d_ku").identification;
    // ψ = u/L at u = 0.0025 V (the input's value), L = 0.5 mH: 5; the excitation defaults to
    // ψ, its threshold to 10⁻³ of it.
    let u = model.inputs[0].value;
    let psi = u / param(&model, "L");
    assert_eq!(u, 0.0025);
    assert!((law.psi_ref - psi).abs() <= 1e-12 * psi, "{}", law.psi_ref);
    assert!(
        (law.min_excitation - 1e-3 * psi).abs() <= 1e-15,
        "{}",
        law.min_excitation
    );
}
