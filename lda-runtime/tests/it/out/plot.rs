//! Tests of the figure writer: files exist, PNG header and size, SVG text, decimation.
#![cfg(feature = "plot")]

use std::path::{Path, PathBuf};

use lda_runtime::out::plot::{chart, decimate, overview, Dash, Panel, PlotError, Series};

const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', 0x0D, 0x0A, 0x1A, 0x0A];

/// Synthetic traces: time, a unit step at t = 1, a sine with a NaN gap, a noisy estimate.
struct Data {
    t: Vec<f64>,
    step: Vec<f64>,
    sine: Vec<f64>,
    estimate: Vec<f64>,
}

fn data(n: usize) -> Data {
    let dt = 3.0 / n as f64;
    let t: Vec<f64> = (0..n).map(|i| i as f64 * dt).collect();
    let step = t
        .iter()
        .map(|&t| if t >= 1.0 { 1.0 } else { 0.0 })
        .collect();
    let sine = t
        .iter()
        .map(|&t| {
            if (1.6..1.9).contains(&t) {
                f64::NAN
            } else {
                0.8 * (2.0 * std::f64::consts::PI * 2.0 * t).sin()
            }
        })
        .collect();
    let estimate = t
        .iter()
        .enumerate()
        .map(|(i, &t)| {
            let target = if t >= 1.0 { 1.0 } else { 0.0 };
            let lag = 1.0 - (-(t - 1.0).max(0.0) / 0.15).exp();
            // Deterministic "noise".
            let noise = 0.03 * ((i as f64 * 12.9898).sin() * 43758.5453).fract();
            target * lag + noise
        })
        .collect();
    Data {
        t,
        step,
        sine,
        estimate,
    }
}

fn panel<'a>(d: &'a Data, title: &str, x_label: &str) -> Panel<'a> {
    Panel {
        title: title.to_string(),
        x_label: x_label.to_string(),
        y_label: "gain k [-]".to_string(),
        series: vec![
            Series {
                label: "true k".into(),
                t: &d.t,
                y: &d.step,
                color: 0,
                dash: Dash::Solid,
                width: 2,
            },
            Series {
                label: "estimate k\u{302}".into(),
                t: &d.t,
                y: &d.estimate,
                color: 1,
                dash: Dash::Solid,
                width: 2,
            },
            Series {
                label: "sine input".into(),
                t: &d.t,
                y: &d.sine,
                color: 2,
                dash: Dash::Dashed,
                width: 2,
            },
        ],
        shade: vec![(1.0, 1.4), (2.5, 10.0)],
        ..Panel::default()
    }
}

fn file(stem: &Path, ext: &str) -> PathBuf {
    let mut s = stem.as_os_str().to_owned();
    s.push(".");
    s.push(ext);
    PathBuf::from(s)
}

/// Checks the PNG signature and reads width and height from the IHDR chunk.
fn png_size(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).expect("read png");
    assert!(bytes.len() > 33, "PNG too short");
    assert_eq!(bytes[..8], PNG_SIGNATURE, "PNG signature");
    assert_eq!(
        u32::from_be_bytes(bytes[8..12].try_into().unwrap()),
        13,
        "IHDR length"
    );
    assert_eq!(&bytes[12..16], b"IHDR", "first chunk is IHDR");
    let w = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
    let h = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
    (w, h)
}

fn svg_text(path: &Path) -> String {
    let s = std::fs::read_to_string(path).expect("read svg");
    assert!(s.contains("<svg"), "not an SVG");
    s
}

#[test]
fn chart_writes_svg_and_png_with_text() {
    let dir = tempfile::tempdir().unwrap();
    let stem = dir.path().join("chart.v1");
    let d = data(3000);
    chart(&stem, &panel(&d, "Gain identification", "time t [s]")).unwrap();

    let (svg, png) = (file(&stem, "svg"), file(&stem, "png"));
    assert!(svg.is_file() && png.is_file());
    assert_eq!(png_size(&png), (1200, 700));

    let s = svg_text(&svg);
    for text in [
        "Gain identification",
        "time t [s]",
        "gain k [-]",
        "true k",
        "estimate k\u{302}",
        "sine input",
    ] {
        assert!(s.contains(text), "SVG lacks {text:?}");
    }
    assert!(
        !s.contains("NaN"),
        "non-finite values must not reach the SVG"
    );
}

#[test]
fn overview_stacks_panels_with_shared_x_label() {
    let dir = tempfile::tempdir().unwrap();
    let stem = dir.path().join("overview");
    let d = data(3000);
    let panels = vec![
        panel(&d, "Panel one", "hidden x label"),
        panel(&d, "Panel two", "hidden x label"),
        panel(&d, "Panel three", "time t [s]"),
    ];
    overview(&stem, "Scenario overview", &panels).unwrap();

    let (svg, png) = (file(&stem, "svg"), file(&stem, "png"));
    assert!(svg.is_file() && png.is_file());
    assert_eq!(png_size(&png), (1200, 3 * 380));

    let s = svg_text(&svg);
    for text in [
        "Scenario overview",
        "Panel one",
        "Panel two",
        "Panel three",
        "time t [s]",
        "gain k [-]",
        "true k",
        "sine input",
    ] {
        assert!(s.contains(text), "SVG lacks {text:?}");
    }
    assert_eq!(
        s.matches("time t [s]").count(),
        1,
        "x label is shown once, at the bottom"
    );
    assert!(
        !s.contains("hidden x label"),
        "only the bottom panel's x label is drawn"
    );
}

#[test]
fn degenerate_data_still_renders() {
    let dir = tempfile::tempdir().unwrap();
    let stem = dir.path().join("degenerate");
    let t = [0.0, 1.0, 2.0];
    let flat = [0.5, 0.5, 0.5];
    let nan = [f64::NAN, f64::INFINITY, f64::NAN];
    let p = Panel {
        title: "Flat".into(),
        x_label: "t".into(),
        y_label: "y".into(),
        series: vec![
            Series {
                label: "flat".into(),
                t: &t,
                y: &flat,
                color: 0,
                dash: Dash::Solid,
                width: 1,
            },
            Series {
                label: "nothing".into(),
                t: &t,
                y: &nan,
                color: 9,
                dash: Dash::Dashed,
                width: 0,
            },
        ],
        shade: vec![],
        ..Panel::default()
    };
    chart(&stem, &p).unwrap();
    assert_eq!(png_size(&file(&stem, "png")), (1200, 700));
    let s = svg_text(&file(&stem, "svg"));
    assert!(
        s.contains("flat") && s.contains("nothing"),
        "legend keeps entries without finite data"
    );

    // No panels at all: just the title.
    let stem = dir.path().join("empty");
    overview(&stem, "Nothing to show", &[]).unwrap();
    assert_eq!(png_size(&file(&stem, "png")), (1200, 380));
}

#[test]
fn unwritable_destination_is_reported() {
    let dir = tempfile::tempdir().unwrap();
    let stem = dir.path().join("no_such_dir").join("fig");
    let d = data(100);
    let err = chart(&stem, &panel(&d, "x", "t")).unwrap_err();
    let PlotError::Write { path, message } = &err;
    assert!(path.ends_with("fig.svg"), "{path}");
    assert!(!message.is_empty());
    assert!(err.to_string().starts_with(path.as_str()));
}

#[test]
fn decimation_keeps_spike_min_and_max() {
    let n = 30_000;
    let t: Vec<f64> = (0..n).map(|i| i as f64 * 1e-3).collect();
    let mut y: Vec<f64> = t.iter().map(|&t| 0.1 * (7.0 * t).sin()).collect();
    y[12_345] = 5.0; // one-sample positive spike
    y[20_001] = -3.0; // one-sample negative spike
    let columns = 1000;
    let pieces = decimate(&t, &y, (0.0, 30.0), columns);
    assert_eq!(pieces.len(), 1);
    let pts = &pieces[0];
    assert!(pts.len() <= 4 * columns, "{} points", pts.len());
    assert!(pts.len() >= columns);
    let max = pts.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
    let min = pts.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
    assert_eq!(max, 5.0);
    assert_eq!(min, -3.0);
    assert!(pts.contains(&(t[12_345], 5.0)) && pts.contains(&(t[20_001], -3.0)));
    // Endpoints are kept and time order is preserved.
    assert_eq!(pts.first(), Some(&(t[0], y[0])));
    assert_eq!(pts.last(), Some(&(t[n - 1], y[n - 1])));
    assert!(pts.windows(2).all(|w| w[0].0 < w[1].0));
}

#[test]
fn decimation_breaks_lines_at_non_finite_values() {
    let t: Vec<f64> = (0..100).map(f64::from).collect();
    let mut y: Vec<f64> = t.iter().map(|&t| t * 0.5).collect();
    y[30] = f64::NAN;
    y[31] = f64::NAN;
    y[60] = f64::INFINITY;
    let pieces = decimate(&t, &y, (0.0, 99.0), 10);
    assert_eq!(pieces.len(), 3);
    assert!(pieces
        .iter()
        .flatten()
        .all(|p| p.0.is_finite() && p.1.is_finite()));
    assert_eq!(pieces[0].last(), Some(&(29.0, 14.5)));
    assert_eq!(pieces[1].first(), Some(&(32.0, 16.0)));
    assert_eq!(pieces[2].first(), Some(&(61.0, 30.5)));
    // Short traces (fewer samples than columns) are kept unchanged.
    let pieces = decimate(&t[..5], &y[..5], (0.0, 4.0), 1000);
    assert_eq!(
        pieces,
        vec![(0..5)
            .map(|i| (i as f64, i as f64 * 0.5))
            .collect::<Vec<_>>()]
    );
}

#[test]
fn long_traces_render_quickly() {
    let dir = tempfile::tempdir().unwrap();
    let d = data(30_000);
    let panels = vec![
        panel(&d, "a", "t"),
        panel(&d, "b", "t"),
        panel(&d, "c", "t"),
    ];
    let start = std::time::Instant::now();
    chart(&dir.path().join("long"), &panels[0]).unwrap();
    overview(&dir.path().join("long_overview"), "long", &panels).unwrap();
    let elapsed = start.elapsed();
    eprintln!("chart + 3-panel overview of 30 000-point traces: {elapsed:?}");
    // Generous bound for unoptimised test builds; release is far below a second.
    assert!(elapsed.as_secs_f64() < 10.0, "{elapsed:?}");
    let svg = std::fs::metadata(file(&dir.path().join("long"), "svg"))
        .unwrap()
        .len();
    assert!(svg < 2_000_000, "SVG of a decimated chart is {svg} bytes");
}
