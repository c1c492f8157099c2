//! Files of a run: `trace.csv`, `metrics.json`, and the figures (as Figures 2–7 of the paper:
//! per fault the true size and its estimates over time, their error beneath; plus one
//! overview).

#[cfg(feature = "plot")]
use crate::observe::observer::Variant;
#[cfg(feature = "plot")]
use crate::out::plot::{stack, Axis2, Band, Dash, Panel, PlotError, Series};
use crate::run::simulate::Outcome;
use crate::run::trace::{Recorder, Sample, Trace};
use lda_synth::Model;
use std::io::Write;
use std::path::Path;

/// Why the output could not be written.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// A file could not be written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
    /// A figure could not be drawn.
    #[cfg(feature = "plot")]
    #[error(transparent)]
    Plot(#[from] PlotError),
    /// JSON could not be written.
    #[error("metrics.json: {0}")]
    Json(#[from] serde_json::Error),
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> OutputError + '_ {
    move |source| OutputError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// Write `metrics.json` and (with the `plot` feature) the figures of a run of `model` into
/// `dir` (created if needed); `trace.csv` is written during the run by a [`CsvRecorder`].
///
/// # Errors
/// A file cannot be written or a figure drawn.
pub fn write(outcome: &Outcome, dir: &Path, model: &Model) -> Result<(), OutputError> {
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let path = dir.join("metrics.json");
    let text = serde_json::to_string_pretty(&outcome.metrics)?;
    std::fs::write(&path, text + "\n").map_err(io(&path))?;
    #[cfg(feature = "plot")]
    {
        let title = format!(
            "scenario {}: true fault sizes and their estimates",
            outcome.metrics.scenario
        );
        figures(&outcome.trace, &title, dir, model)?;
    }
    #[cfg(not(feature = "plot"))]
    let _ = model;
    Ok(())
}

/// `trace.csv`, one row per recorded sample: t, states, measured outputs, u, true sizes,
/// then per observer run the size estimate, d̂, the residual and the excited flag (1/0),
/// and where the run decides alarms ([`Trace::alarms`]) the alarm flag (1/0). With
/// [`CsvRecorder::every`] only every N-th recorded sample is written (the first included):
/// the file gets lighter, the run (its [`Trace`], metrics and figures) does not change.
pub struct CsvRecorder {
    path: std::path::PathBuf,
    w: std::io::BufWriter<std::fs::File>,
    row: String,
    /// Whether the rows have alarm columns (set by `start`).
    alarms: bool,
    /// Write every `every`-th sample given (1: all).
    every: u64,
    /// Samples to skip before the next one written.
    skip: u64,
}

impl CsvRecorder {
    /// Create (or truncate) the file at `path`.
    ///
    /// # Errors
    /// The file cannot be created.
    pub fn create(path: &Path) -> Result<CsvRecorder, OutputError> {
        let file = std::fs::File::create(path).map_err(io(path))?;
        Ok(CsvRecorder {
            path: path.to_path_buf(),
            w: std::io::BufWriter::with_capacity(1 << 20, file),
            row: String::new(),
            alarms: false,
            every: 1,
            skip: 0,
        })
    }

    /// Write only every `n`-th sample given, starting with the first (0 and 1: every one).
    #[must_use]
    pub fn every(mut self, n: u64) -> CsvRecorder {
        self.every = n.max(1);
        self
    }

    /// An I/O error that names the file.
    fn named(&self, e: std::io::Error) -> std::io::Error {
        std::io::Error::new(e.kind(), format!("{}: {e}", self.path.display()))
    }
}

impl Recorder for CsvRecorder {
    fn start(&mut self, tr: &Trace) -> std::io::Result<()> {
        let mut head: Vec<String> = vec!["t".into()];
        head.extend(tr.states.iter().cloned());
        head.extend(tr.outputs.iter().map(|o| format!("y_{o}")));
        head.extend(tr.inputs.iter().cloned());
        head.extend(tr.faults.iter().map(|f| format!("true_{f}")));
        self.alarms = tr.alarms;
        let columns: &[&str] = if tr.alarms {
            &["size", "d", "r", "excited", "alarm"]
        } else {
            &["size", "d", "r", "excited"]
        };
        for o in &tr.observers {
            for what in columns {
                head.push(format!("{what}_{}_{}", o.variant, o.fault));
            }
        }
        writeln!(self.w, "{}", head.join(",")).map_err(|e| self.named(e))
    }

    fn sample(&mut self, s: &Sample<'_>) -> std::io::Result<()> {
        if self.skip > 0 {
            self.skip -= 1;
            return Ok(());
        }
        self.skip = self.every - 1;
        // The shortest decimals that read back to the same f64 (Żmij; `{:e}` gave the same
        // digits), several
        // times faster, which matters at 20 kHz (3·10⁷ numbers per 30 s run).
        let mut num = zmij::Buffer::new();
        let row = &mut self.row;
        row.clear();
        row.push_str(num.format(s.t));
        for v in s.x.iter().chain(s.y).chain(s.u).chain(s.truth) {
            row.push(',');
            row.push_str(num.format(*v));
        }
        for e in s.estimates {
            for v in [e.size, e.additive, e.residual] {
                row.push(',');
                row.push_str(num.format(v));
            }
            row.push_str(if e.excited { ",1" } else { ",0" });
            if self.alarms {
                row.push_str(if e.alarm { ",1" } else { ",0" });
            }
        }
        row.push('\n');
        let result = self.w.write_all(row.as_bytes());
        result.map_err(|e| self.named(e))
    }

    fn finish(&mut self) -> std::io::Result<()> {
        let result = self.w.flush().and_then(|()| self.w.get_ref().sync_all());
        result.map_err(|e| self.named(e))
    }
}

/// How a fault is named on its figures, from the model (the bare fault name where the model
/// does not know it, e.g. a replayed log's extra column).
#[cfg(feature = "plot")]
struct FaultNames {
    /// "d1 — change of the Coulomb friction … (dM_cfg0, N·m)".
    title: String,
    /// The size's symbol (dM_cfg0), or the fault name.
    symbol: String,
    /// The size's unit; may be empty.
    unit: String,
}

#[cfg(feature = "plot")]
impl FaultNames {
    fn of(model: &Model, fault: &str) -> FaultNames {
        let Some(f) = model.fault(fault) else {
            return FaultNames {
                title: fault.to_string(),
                symbol: fault.to_string(),
                unit: String::new(),
            };
        };
        let symbol = if f.size.is_empty() {
            fault.to_string()
        } else {
            f.size.clone()
        };
        let mut title = fault.to_string();
        if !f.description.is_empty() {
            title = format!("{title} — {}", f.description);
        }
        let paren: Vec<&str> = [symbol.as_str(), f.unit.as_str()]
            .into_iter()
            .filter(|s| !s.is_empty() && *s != fault)
            .collect();
        if !paren.is_empty() {
            title = format!("{title} ({})", paren.join(", "));
        }
        FaultNames {
            title,
            symbol,
            unit: f.unit.clone(),
        }
    }

    /// `value unit`, or the value alone.
    fn with_unit(&self, value: &str) -> String {
        if self.unit.is_empty() {
            value.to_string()
        } else {
            format!("{value} {}", self.unit)
        }
    }

    /// An axis label: `what, unit`.
    fn axis(&self, what: &str) -> String {
        if self.unit.is_empty() {
            what.to_string()
        } else {
            format!("{what}, {}", self.unit)
        }
    }
}

/// A variant whose estimate spans more than this many times the fault's scale (the largest
/// true size, or the smallest span among the variants) is drawn on an axis of its own.
#[cfg(feature = "plot")]
const OWN_SCALE: f64 = 10.0;

/// The largest finite |value|, 0 if there is none.
#[cfg(feature = "plot")]
fn span(v: &[f64]) -> f64 {
    v.iter()
        .filter(|x| x.is_finite())
        .fold(0.0f64, |a, x| a.max(x.abs()))
}

/// A value with three significant digits, thousands grouped with a thin space (6 500).
#[cfg(feature = "plot")]
fn amount(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 || !a.is_finite() {
        return format!("{v}");
    }
    if !(1e-3..1e7).contains(&a) {
        return format!("{v:.2e}");
    }
    let e = a.log10().floor() as i32;
    let digits = (2 - e).max(0) as usize;
    // Three significant digits also left of the point (6 505 → 6 510).
    let a = if e > 2 {
        let q = 10f64.powi(e - 2);
        (a / q).round() * q
    } else {
        a
    };
    let text = format!("{a:.digits$}");
    let (int, frac) = text.split_once('.').unwrap_or((&text, ""));
    let mut grouped = String::new();
    for (k, c) in int.chars().enumerate() {
        if k > 0 && (int.len() - k) % 3 == 0 {
            grouped.push('\u{2009}');
        }
        grouped.push(c);
    }
    let sign = if v < 0.0 { "−" } else { "" };
    if frac.is_empty() {
        format!("{sign}{grouped}")
    } else {
        format!("{sign}{grouped}.{frac}")
    }
}

/// The observers of fault j with their variants' colours and line styles, split into those
/// on the fault's scale and those drawn on their own axes.
#[cfg(feature = "plot")]
struct FaultRuns<'a> {
    /// On the true size's scale: drawn with it, their errors in the error panel.
    near: Vec<Run<'a>>,
    /// Spanning more than [`OWN_SCALE`] times the fault's scale.
    far: Vec<Run<'a>>,
}

/// One observer of a fault as drawn.
#[cfg(feature = "plot")]
#[derive(Clone, Copy)]
struct Run<'a> {
    o: &'a crate::run::trace::ObserverTrace,
    color: usize,
    dash: Dash,
    /// Largest finite |estimate|.
    span: f64,
}

#[cfg(feature = "plot")]
impl<'a> FaultRuns<'a> {
    fn of(tr: &'a Trace, j: usize, variants: &[Variant], truth: &[f64]) -> FaultRuns<'a> {
        let runs: Vec<Run<'a>> = tr
            .observers
            .iter()
            .filter(|o| o.fault == tr.faults[j])
            .map(|o| Run {
                o,
                // The colour follows the variant, the same in every panel and figure.
                color: variants.iter().position(|&v| v == o.variant).unwrap_or(0) + 1,
                dash: if o.variant == Variant::Frozen {
                    Dash::Dashed
                } else {
                    Dash::Solid
                },
                span: span(&o.size),
            })
            .collect();
        // The smallest variant always stays with the true size, so the shared panel is
        // never empty; a fault with no true size (a replay) is judged by the variants alone.
        let smallest = runs.iter().map(|r| r.span).fold(f64::INFINITY, f64::min);
        let scale = span(truth).max(if smallest.is_finite() { smallest } else { 0.0 });
        let (near, far) = runs
            .into_iter()
            .partition(|r| r.span <= OWN_SCALE * scale || r.span == smallest);
        FaultRuns { near, far }
    }
}

/// The samples where any of `runs` holds its estimate (excited flag false), as time
/// intervals (from the first held sample to the next excited one), and their share.
#[cfg(feature = "plot")]
fn held(t: &[f64], runs: &[Run]) -> (Vec<(f64, f64)>, f64) {
    let mut spans = Vec::new();
    let mut start: Option<f64> = None;
    let mut count = 0usize;
    for (i, &ti) in t.iter().enumerate() {
        let h = runs.iter().any(|r| r.o.excited.get(i).is_some_and(|&e| !e));
        if h {
            count += 1;
            start = start.or(Some(ti));
        } else if let Some(s) = start.take() {
            spans.push((s, ti));
        }
    }
    if let (Some(s), Some(&last)) = (start, t.last()) {
        spans.push((s, last));
    }
    (spans, count as f64 / t.len().max(1) as f64)
}

/// The grey band of the held samples of `runs`, with its legend entry; none if every
/// sample is excited.
#[cfg(feature = "plot")]
fn held_band(t: &[f64], runs: &[Run]) -> Vec<Band> {
    let (spans, share) = held(t, runs);
    if spans.is_empty() {
        return Vec::new();
    }
    // Variants may hold at different samples (the frozen observer's excitation differs):
    // the band is then their union and says so.
    let same = runs.windows(2).all(|w| w[0].o.excited == w[1].o.excited);
    let label = if same || runs.len() < 2 {
        format!("held (unexcited), {:.1} % of samples", share * 100.0)
    } else {
        format!(
            "held (unexcited) by any of these, {:.1} % of samples",
            share * 100.0
        )
    };
    vec![Band { label, spans }]
}

/// The series of an estimate.
#[cfg(feature = "plot")]
fn estimate<'a>(tr: &'a Trace, r: &Run<'a>) -> Series<'a> {
    Series {
        label: format!("estimate, {} observer", r.o.variant),
        t: &tr.t,
        y: &r.o.size,
        color: r.color,
        dash: r.dash,
        width: 2,
    }
}

/// The series of the true size (thin, near-black, drawn last so that it stays visible).
#[cfg(feature = "plot")]
fn true_size<'a>(tr: &'a Trace, truth: &'a [f64]) -> Series<'a> {
    Series {
        label: "true size".into(),
        t: &tr.t,
        y: truth,
        color: 0,
        dash: Dash::Solid,
        width: 1,
    }
}

/// The panel of one fault: the estimates of the `near` runs, then the true size on top,
/// the held samples shaded, and a legend line for every run drawn on its own axis (`far`)
/// saying where it is, so that none is dropped silently.
#[cfg(feature = "plot")]
fn fault_panel<'a>(
    tr: &'a Trace,
    truth: &'a [f64],
    names: &FaultNames,
    runs: &FaultRuns<'a>,
    title: String,
    far_where: &str,
) -> Panel<'a> {
    let mut series: Vec<Series<'a>> = runs.near.iter().map(|r| estimate(tr, r)).collect();
    for r in &runs.far {
        // A legend entry without data, in the variant's colour and style.
        series.push(Series {
            label: format!(
                "{}: own scale, ±{}, {far_where}",
                r.o.variant,
                names.with_unit(&amount(r.span))
            ),
            t: &[],
            y: &[],
            color: r.color,
            dash: r.dash,
            width: 2,
        });
    }
    if !truth.is_empty() {
        series.push(true_size(tr, truth));
    }
    Panel {
        title,
        x_label: "time t, s".into(),
        y_label: names.axis(&names.symbol),
        series,
        bands: held_band(&tr.t, &runs.near),
        ..Panel::default()
    }
}

/// The errors estimate − true size of `runs` (NaN where either is missing).
#[cfg(feature = "plot")]
fn errors(runs: &[Run], truth: &[f64]) -> Vec<Vec<f64>> {
    runs.iter()
        .map(|r| r.o.size.iter().zip(truth).map(|(&e, &x)| e - x).collect())
        .collect()
}

/// A y range that shows the bulk of the errors: the 1–99 % quantiles (and 0) with a margin,
/// when the full range is more than 4 times wider (onset transients would flatten the
/// steady error to a line); `None` to show the full range. Also returns the full range.
#[cfg(feature = "plot")]
fn error_zoom(errors: &[Vec<f64>]) -> (Option<(f64, f64)>, (f64, f64)) {
    let mut all: Vec<f64> = errors
        .iter()
        .flatten()
        .copied()
        .filter(|e| e.is_finite())
        .collect();
    let full = all
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &e| {
            (lo.min(e), hi.max(e))
        });
    if all.len() < 100 {
        return (None, full);
    }
    let n = all.len();
    let (k_lo, k_hi) = (n / 100, n - 1 - n / 100);
    let q_lo = *all.select_nth_unstable_by(k_lo, f64::total_cmp).1;
    let q_hi = *all.select_nth_unstable_by(k_hi, f64::total_cmp).1;
    let (lo, hi) = (q_lo.min(0.0), q_hi.max(0.0));
    let w = hi - lo;
    // w is finite (quantiles of finite values), so `w <= 0.0` covers "no spread".
    if w <= 0.0 || full.1 - full.0 <= 4.0 * w {
        return (None, full);
    }
    (Some((lo - 0.3 * w, hi + 0.3 * w)), full)
}

/// The error panel: estimate − true size of the `near` runs in the fault's unit (left axis)
/// and in % of the largest |true size| of the run (right axis; there is none where the
/// true size stays 0), held samples shaded, zoomed to the bulk of the errors where the
/// onsets' transients would hide it (the title then gives the full range).
#[cfg(feature = "plot")]
fn error_panel<'a>(
    tr: &'a Trace,
    truth: &[f64],
    names: &FaultNames,
    runs: &[Run<'a>],
    errs: &'a [Vec<f64>],
) -> Panel<'a> {
    let size = span(truth);
    let (zoom, full) = error_zoom(errs);
    let title = if size > 0.0 {
        format!(
            "error = estimate − true size; right axis: in % of the largest true size, {}",
            names.with_unit(&amount(size))
        )
    } else {
        "error = estimate − true size (no relative error: the true size is 0 throughout)"
            .to_string()
    };
    let notes = match zoom {
        Some(_) => vec![format!(
            "zoomed to 98 % of samples; full range {} to {}",
            amount(full.0),
            names.with_unit(&amount(full.1))
        )],
        None => Vec::new(),
    };
    let series = runs
        .iter()
        .zip(errs)
        .map(|(r, e)| Series {
            label: format!("error, {} observer", r.o.variant),
            t: &tr.t,
            y: e,
            color: r.color,
            dash: r.dash,
            width: 1,
        })
        .collect();
    Panel {
        title,
        x_label: "time t, s".into(),
        y_label: names.axis("estimate − true"),
        series,
        // The band's legend entry is in the panel above; here it would hide the errors.
        bands: held_band(&tr.t, runs)
            .into_iter()
            .map(|b| Band {
                label: String::new(),
                ..b
            })
            .collect(),
        y_range: zoom,
        notes,
        y2: (size > 0.0).then(|| Axis2 {
            label: format!("error, % of max |{}|", names.symbol),
            scale: 100.0 / size,
        }),
        ..Panel::default()
    }
}

/// Heights of the panels of a fault figure, px.
#[cfg(feature = "plot")]
const ESTIMATE_HEIGHT: u32 = 500;
#[cfg(feature = "plot")]
const ERROR_HEIGHT: u32 = 380;
#[cfg(feature = "plot")]
const OWN_HEIGHT: u32 = 360;
#[cfg(feature = "plot")]
const OVERVIEW_HEIGHT: u32 = 380;
#[cfg(feature = "plot")]
const OVERVIEW_ERROR_HEIGHT: u32 = 260;

/// Writes the figure `stem` of fault j: the estimates of the runs on the true size's scale
/// with the true size, their error beneath (where the true size is known), then a panel
/// per run on its own scale.
#[cfg(feature = "plot")]
fn fault_figure(
    stem: &Path,
    tr: &Trace,
    truth: &[f64],
    names: &FaultNames,
    runs: &FaultRuns,
) -> Result<(), OutputError> {
    let near_names: Vec<&str> = runs.near.iter().map(|r| r.o.variant.name()).collect();
    let title = if truth.is_empty() {
        format!(
            "estimates: {} (no truth in the log, so no error panel)",
            near_names.join(", ")
        )
    } else {
        format!("true size and estimates: {}", near_names.join(", "))
    };
    let mut panels = vec![fault_panel(tr, truth, names, runs, title, "panel below")];
    let mut heights = vec![ESTIMATE_HEIGHT];
    let errs = if truth.is_empty() {
        Vec::new()
    } else {
        errors(&runs.near, truth)
    };
    if !truth.is_empty() && !runs.near.is_empty() {
        panels.push(error_panel(tr, truth, names, &runs.near, &errs));
        heights.push(ERROR_HEIGHT);
    }
    for r in &runs.far {
        let own = FaultRuns {
            near: vec![*r],
            far: Vec::new(),
        };
        let title = format!(
            "{} observer on its own scale (±{}, over {OWN_SCALE}× the scale above){}",
            r.o.variant,
            names.with_unit(&amount(r.span)),
            if truth.is_empty() {
                ""
            } else {
                " with the true size"
            }
        );
        panels.push(fault_panel(tr, truth, names, &own, title, ""));
        heights.push(OWN_HEIGHT);
    }
    stack(stem, &names.title, &panels, &heights)?;
    Ok(())
}

/// The figures of a trace of `model` into `dir`:
/// - per fault `fault_<f>`: the true size and the estimates; beneath, their error
///   (estimate − true, in the fault's unit and in % of the largest |true size| in the run)
///   with the held (unexcited) samples shaded grey; then, for a variant spanning over 10×
///   the fault's scale (the frozen observer), a panel on its own scale;
/// - `fault_<f>_<variant>` for each such variant: the same figure of that variant alone;
/// - `overview`, titled `title`: per fault a panel with the estimates and the true size, the
///   variants on their own scale named in the legend, and beneath it their error (where the
///   true size is known).
///
/// A fault whose row of [`Trace::truth`] is empty (a replay without the true sizes) is drawn
/// without its true size and without an error panel.
///
/// # Errors
/// A figure cannot be drawn or written.
#[cfg(feature = "plot")]
pub fn figures(tr: &Trace, title: &str, dir: &Path, model: &Model) -> Result<(), OutputError> {
    let mut variants: Vec<Variant> = Vec::new();
    for o in &tr.observers {
        if !variants.contains(&o.variant) {
            variants.push(o.variant);
        }
    }
    let mut faults = Vec::new();
    for (j, fault) in tr.faults.iter().enumerate() {
        let truth: &[f64] = tr.truth.get(j).map(Vec::as_slice).unwrap_or(&[]);
        let names = FaultNames::of(model, fault);
        let runs = FaultRuns::of(tr, j, &variants, truth);
        fault_figure(
            &dir.join(format!("fault_{fault}")),
            tr,
            truth,
            &names,
            &runs,
        )?;
        for r in &runs.far {
            let own = FaultRuns {
                near: vec![*r],
                far: Vec::new(),
            };
            let stem = dir.join(format!("fault_{fault}_{}", r.o.variant.name()));
            fault_figure(&stem, tr, truth, &names, &own)?;
        }
        let errs = if truth.is_empty() {
            Vec::new()
        } else {
            errors(&runs.near, truth)
        };
        faults.push((fault, truth, names, runs, errs));
    }
    // Per fault its estimates, then (where the true size is known) their error.
    let mut panels = Vec::new();
    let mut heights = Vec::new();
    for (fault, truth, names, runs, errs) in &faults {
        let where_ = format!("in fault_{fault}.png");
        panels.push(fault_panel(
            tr,
            truth,
            names,
            runs,
            names.title.clone(),
            &where_,
        ));
        heights.push(OVERVIEW_HEIGHT);
        if !truth.is_empty() && !runs.near.is_empty() {
            panels.push(error_panel(tr, truth, names, &runs.near, errs));
            heights.push(OVERVIEW_ERROR_HEIGHT);
        }
    }
    stack(&dir.join("overview"), title, &panels, &heights)?;
    Ok(())
}
