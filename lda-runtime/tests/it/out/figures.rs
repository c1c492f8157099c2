//! The figures of a run (`output::figures`) on small traces built by hand: the error panel
//! (absolute and relative), the held samples, a variant far off the fault's scale on its
//! own axis, the physical names in the titles, and a trace without true sizes (a replay).
#![cfg(feature = "plot")]

use lda_runtime::observe::observer::Variant;
use lda_runtime::out::output::figures;
use lda_runtime::run::trace::{ObserverTrace, Trace};
use lda_synth::Model;
use std::path::Path;

/// The cart of `common`, its fault described.
fn model() -> Model {
    let mut m = crate::common::cart();
    m["faults"][0]["description"] = "push on the cart".into();
    Model::from_json_str(&m.to_string(), "cart.json").unwrap_or_else(|e| panic!("{e}"))
}

/// 20 s at 100 Hz; fault d of size 2 N during 5–15 s.
fn times() -> Vec<f64> {
    (0..=2000).map(|i| i as f64 * 0.01).collect()
}

fn truth(t: &[f64]) -> Vec<f64> {
    t.iter()
        .map(|&t| if (5.0..15.0).contains(&t) { 2.0 } else { 0.0 })
        .collect()
}

/// An observer of d whose estimate is `size(t, true size)`, held where `held(t)`.
fn run(
    variant: Variant,
    t: &[f64],
    truth: &[f64],
    size: impl Fn(f64, f64) -> f64,
    held: impl Fn(f64) -> bool,
) -> ObserverTrace {
    let mut o = ObserverTrace::new("d", variant);
    for (&t, &x) in t.iter().zip(truth) {
        o.size.push(size(t, x));
        o.additive.push(0.0);
        o.residual.push(0.0);
        o.excited.push(!held(t));
    }
    o
}

fn trace(truth_row: &[f64], observers: Vec<ObserverTrace>) -> Trace {
    Trace {
        t: times(),
        faults: vec!["d".into()],
        truth: vec![truth_row.to_vec()],
        observers,
        ..Trace::default()
    }
}

/// The exact observer: the true size plus a small error, held during 8–9 s.
fn exact(t: &[f64], x: &[f64]) -> ObserverTrace {
    run(
        Variant::Exact,
        t,
        x,
        |t, x| x + 0.01 * (3.0 * t).sin(),
        |t| (8.0..9.0).contains(&t),
    )
}

fn svg(dir: &Path, stem: &str) -> String {
    let path = dir.join(format!("{stem}.svg"));
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Width and height of a PNG (its IHDR chunk).
fn png_size(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "not a PNG");
    let be = |i: usize| u32::from_be_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
    (be(16), be(20))
}

fn draw(tr: &Trace) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    figures(tr, "test run", dir.path(), &model()).unwrap_or_else(|e| panic!("{e}"));
    dir
}

#[test]
fn fault_figure_has_error_axes_held_band_and_physical_title() {
    let t = times();
    let x = truth(&t);
    let tr = trace(&x, vec![exact(&t, &x)]);
    let dir = draw(&tr);
    let s = svg(dir.path(), "fault_d");
    for text in [
        // Description, symbol and unit of the model's fault.
        "d — push on the cart (dF, N)",
        "estimate, exact observer",
        "true size",
        // The error panel: absolute (left) and relative to the largest true size (right).
        "estimate − true, N",
        "error, % of max |dF|",
        "in % of the largest true size, 2.00 N",
        "error, exact observer",
        // 1 s of 20 held: 5 %.
        "held (unexcited), 5.0 % of samples",
    ] {
        assert!(s.contains(text), "fault_d.svg lacks {text:?}");
    }
    // Estimates over the error, no third panel.
    assert_eq!(png_size(&dir.path().join("fault_d.png")), (1200, 880));
    assert!(!s.contains("own scale"));
    let o = svg(dir.path(), "overview");
    assert!(o.contains("d — push on the cart (dF, N)") && o.contains("held (unexcited)"));
    // The overview too: the fault's estimates (380 px), their error beneath (260 px).
    assert!(o.contains("estimate − true, N") && o.contains("error, % of max |dF|"));
    assert_eq!(png_size(&dir.path().join("overview.png")), (1200, 640));
}

#[test]
fn without_held_samples_there_is_no_held_band() {
    let t = times();
    let x = truth(&t);
    let o = run(Variant::Exact, &t, &x, |_, x| x, |_| false);
    let dir = draw(&trace(&x, vec![o]));
    for stem in ["fault_d", "overview"] {
        assert!(!svg(dir.path(), stem).contains("held"), "{stem}");
    }
}

#[test]
fn a_replay_without_true_size_has_no_error_panel() {
    let t = times();
    let x = truth(&t);
    let o = exact(&t, &x);
    // As a replay of a log without truth: the row is empty, or missing altogether.
    for rows in [vec![Vec::new()], Vec::new()] {
        let tr = Trace {
            truth: rows,
            ..trace(&[], vec![o.clone()])
        };
        let dir = draw(&tr);
        let s = svg(dir.path(), "fault_d");
        assert!(s.contains("estimate, exact observer") && s.contains("held (unexcited)"));
        for text in ["estimate − true", "% of max", "true size", "error,"] {
            assert!(!s.contains(text), "fault_d.svg has {text:?}");
        }
        assert_eq!(png_size(&dir.path().join("fault_d.png")), (1200, 500));
        let o = svg(dir.path(), "overview");
        assert!(!o.contains("estimate − true") && !o.contains("% of max"));
    }
}

#[test]
fn a_variant_far_off_scale_gets_its_own_axis_and_is_named_everywhere() {
    let t = times();
    let x = truth(&t);
    // The frozen estimate spans ±500 N: 250× the fault's 2 N.
    let frozen = run(
        Variant::Frozen,
        &t,
        &x,
        |t, _| 500.0 * (0.5 * t).sin(),
        |_| false,
    );
    let dir = draw(&trace(&x, vec![exact(&t, &x), frozen]));
    let s = svg(dir.path(), "fault_d");
    for text in [
        "frozen: own scale, ±500 N, panel below",
        "frozen observer on its own scale (±500 N",
        "estimate, frozen observer",
    ] {
        assert!(s.contains(text), "fault_d.svg lacks {text:?}");
    }
    // The error panel shows the exact observer only; the frozen one would flatten it.
    assert!(s.contains("error, exact observer") && !s.contains("error, frozen observer"));
    assert_eq!(png_size(&dir.path().join("fault_d.png")), (1200, 1240));
    // The overview says where the frozen estimate is.
    let o = svg(dir.path(), "overview");
    assert!(
        o.contains("frozen: own scale, ±500 N, in fault_d.png"),
        "{o}"
    );
    // Its own figure as before, with its error against the true size.
    let own = svg(dir.path(), "fault_d_frozen");
    assert!(own.contains("estimate, frozen observer") && own.contains("error, frozen observer"));
}

#[test]
fn variants_on_one_scale_share_the_panel() {
    let t = times();
    let x = truth(&t);
    // 3× the other's span: within 10×, so drawn together.
    let frozen = run(Variant::Frozen, &t, &x, |_, x| 3.0 * x, |_| false);
    let dir = draw(&trace(&x, vec![exact(&t, &x), frozen]));
    let s = svg(dir.path(), "fault_d");
    assert!(s.contains("error, frozen observer") && !s.contains("own scale"));
    assert!(!dir.path().join("fault_d_frozen.svg").exists());
}

#[test]
fn the_error_axis_zooms_past_onset_transients_and_says_so() {
    let t = times();
    let x = truth(&t);
    // A 1e-3 N error, and an estimate that lags 0.05 s behind each step (a 2 N error).
    let lagging = |t: f64, x: f64| {
        let late = (5.0..5.05).contains(&t) || (15.0..15.05).contains(&t);
        if late {
            2.0 - x
        } else {
            x + 1e-3 * t.sin()
        }
    };
    let o = run(Variant::Exact, &t, &x, lagging, |_| false);
    let dir = draw(&trace(&x.clone(), vec![o]));
    let s = svg(dir.path(), "fault_d");
    assert!(
        s.contains("zoomed to 98 % of samples; full range −2.00 to 2.00 N"),
        "no zoom note"
    );
    // Without the transients the full range is shown.
    let o = run(Variant::Exact, &t, &x, |t, x| x + 1e-3 * t.sin(), |_| false);
    let dir = draw(&trace(&x, vec![o]));
    assert!(!svg(dir.path(), "fault_d").contains("zoomed"));
}

#[test]
fn a_fault_never_active_has_no_relative_error() {
    let t = times();
    let zero = vec![0.0; t.len()];
    let o = run(Variant::Exact, &t, &zero, |t, _| 1e-3 * t.sin(), |_| false);
    let dir = draw(&trace(&zero, vec![o]));
    let s = svg(dir.path(), "fault_d");
    assert!(s.contains("estimate − true, N") && s.contains("no relative error"));
    assert!(!s.contains("% of max"));
}
