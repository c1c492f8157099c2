//! Figures: time-series charts written as SVG and PNG.
//!
//! [`chart`] draws one [`Panel`] (1200×700 px); [`overview`] stacks several panels
//! vertically in one figure (1200 × 380·n px) that share the time axis, and [`stack`] does
//! the same with a height per panel (e.g. a tall estimate panel over a short error panel).
//! A panel may have labelled grey [`Band`]s (held samples), a fixed y range (a zoom, lines
//! clipped at its edges) and a second y axis on the right ([`Axis2`], e.g. % of a size).
//! Every figure is written twice, as `<stem>.svg` and `<stem>.png`.
//!
//! Text is rendered with the DejaVu Sans font embedded in the crate, so PNG output
//! does not depend on system fonts or fontconfig.
//!
//! Long traces are reduced with [`decimate`] before drawing: per pixel column the
//! first, minimum, maximum and last samples are kept, so the envelope of the signal
//! (including single-sample spikes) stays visible while a 30 000-point trace is drawn
//! with a few thousand vertices.

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::chart::SeriesAnno;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};

/// Error produced while writing a figure.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// Drawing or writing one of the output files failed.
    #[error("{path}: {message}")]
    Write {
        /// The file that could not be written.
        path: String,
        /// What went wrong.
        message: String,
    },
}

/// Line style of a [`Series`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dash {
    /// A continuous line.
    Solid,
    /// A dashed line.
    Dashed,
}

/// One trace of a [`Panel`].
#[derive(Debug, Clone)]
pub struct Series<'a> {
    /// Legend text; an empty label leaves the series out of the legend.
    pub label: String,
    /// Sample times (x values).
    pub t: &'a [f64],
    /// Sample values (y values); non-finite values break the line.
    pub y: &'a [f64],
    /// Index into a fixed palette of clearly distinct colours (taken modulo its
    /// length); 0 is near-black and meant for the true value.
    pub color: usize,
    /// Line style.
    pub dash: Dash,
    /// Line width in pixels (0 is treated as 1).
    pub width: u32,
}

/// One chart: a set of series over time with optional shaded intervals.
#[derive(Debug, Clone, Default)]
pub struct Panel<'a> {
    /// Chart title.
    pub title: String,
    /// Label of the x axis.
    pub x_label: String,
    /// Label of the y axis.
    pub y_label: String,
    /// The traces.
    pub series: Vec<Series<'a>>,
    /// Time intervals `(start, end)` to shade lightly, e.g. where a fault is active or
    /// the estimate is flagged not excited. May be empty.
    pub shade: Vec<(f64, f64)>,
    /// Labelled light-grey bands under the data, each with a legend entry.
    pub bands: Vec<Band>,
    /// A fixed y range `(low, high)` (a zoom); lines leaving it are cut at its edges.
    /// `None`, or a range that is not finite and increasing: the range of the data.
    pub y_range: Option<(f64, f64)>,
    /// A second y axis on the right that reads the left axis' values times a factor.
    pub y2: Option<Axis2>,
    /// Lines of text at the end of the legend, without a line sample (e.g. how the axis
    /// is zoomed).
    pub notes: Vec<String>,
}

/// Time intervals shaded light grey under a panel's data, with one legend entry.
#[derive(Debug, Clone, Default)]
pub struct Band {
    /// Legend text; empty: no legend entry.
    pub label: String,
    /// The intervals `(start, end)`; each is drawn at least two pixels wide, so that a
    /// single held sample still shows.
    pub spans: Vec<(f64, f64)>,
}

/// A right-hand y axis: the left axis rescaled, so one curve reads in two units.
#[derive(Debug, Clone)]
pub struct Axis2 {
    /// Label of the axis.
    pub label: String,
    /// Right value = left value × `scale`; not finite or not positive: no second axis.
    pub scale: f64,
}

/// The palette: near-black, then colour-blind-friendly distinct hues (Okabe–Ito).
const PALETTE: [RGBColor; 7] = [
    RGBColor(25, 25, 25),    // near-black: true value
    RGBColor(0, 114, 178),   // blue
    RGBColor(213, 94, 0),    // vermillion
    RGBColor(0, 158, 115),   // bluish green
    RGBColor(204, 121, 167), // reddish purple
    RGBColor(230, 159, 0),   // orange
    RGBColor(86, 180, 233),  // sky blue
];

/// Fill of shaded intervals (drawn with transparency).
const SHADE: RGBColor = RGBColor(255, 170, 60);
const SHADE_ALPHA: f64 = 0.18;
/// Fill of [`Band`]s: light grey, light enough for the grid and data to show through.
const BAND: RGBColor = RGBColor(150, 150, 150);
const BAND_ALPHA: f64 = 0.22;
const GRID_BOLD: RGBColor = RGBColor(205, 205, 205);
const GRID_LIGHT: RGBColor = RGBColor(236, 236, 236);

const FONT: &str = "sans-serif";
static FONT_BYTES: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");
static FONT_ONCE: Once = Once::new();

fn ensure_font() {
    FONT_ONCE.call_once(|| {
        // The font is embedded and known to be valid; a failure here would only mean
        // text is missing from PNG output, which the tests would catch.
        let _ = register_font(FONT, FontStyle::Normal, FONT_BYTES);
    });
}

/// Figure width in pixels.
const WIDTH: u32 = 1200;
/// Height of a single-panel chart.
const CHART_HEIGHT: u32 = 700;
/// Height per panel in an overview.
const PANEL_HEIGHT: u32 = 380;

/// Reduces a trace for drawing into `columns` pixel columns spanning `t_range`.
///
/// Returns the finite pieces of the trace (a non-finite `t` or `y` ends a piece), each
/// reduced so that for every column only the first, minimum, maximum and last samples
/// falling into it are kept, in time order. The minimum and maximum of every column
/// therefore survive, so spikes remain visible. Samples outside `t_range` are clamped
/// into the first/last column. Slices of different lengths are truncated to the
/// shorter one.
pub fn decimate(t: &[f64], y: &[f64], t_range: (f64, f64), columns: usize) -> Vec<Vec<(f64, f64)>> {
    let columns = columns.max(1);
    let (t0, t1) = t_range;
    let span = t1 - t0;
    let scale = if span.is_finite() && span > 0.0 {
        columns as f64 / span
    } else {
        0.0
    };
    let column_of = |tv: f64| -> usize {
        let c = ((tv - t0) * scale).floor();
        if c.is_nan() || c < 0.0 {
            0
        } else {
            (c as usize).min(columns - 1)
        }
    };

    struct Bucket {
        col: usize,
        first: usize,
        min: usize,
        max: usize,
        last: usize,
    }
    fn flush(b: &Bucket, t: &[f64], y: &[f64], out: &mut Vec<(f64, f64)>) {
        let mut idx = [b.first, b.min, b.max, b.last];
        idx.sort_unstable();
        let mut prev = usize::MAX;
        for i in idx {
            if i != prev {
                out.push((t[i], y[i]));
                prev = i;
            }
        }
    }

    let n = t.len().min(y.len());
    let mut pieces = Vec::new();
    let mut piece: Vec<(f64, f64)> = Vec::new();
    let mut bucket: Option<Bucket> = None;
    for i in 0..n {
        let (tv, yv) = (t[i], y[i]);
        if !(tv.is_finite() && yv.is_finite()) {
            if let Some(b) = bucket.take() {
                flush(&b, t, y, &mut piece);
            }
            if !piece.is_empty() {
                pieces.push(std::mem::take(&mut piece));
            }
            continue;
        }
        let col = column_of(tv);
        match &mut bucket {
            Some(b) if b.col == col => {
                if yv < y[b.min] {
                    b.min = i;
                }
                if yv > y[b.max] {
                    b.max = i;
                }
                b.last = i;
            }
            _ => {
                if let Some(b) = bucket.take() {
                    flush(&b, t, y, &mut piece);
                }
                bucket = Some(Bucket {
                    col,
                    first: i,
                    min: i,
                    max: i,
                    last: i,
                });
            }
        }
    }
    if let Some(b) = bucket.take() {
        flush(&b, t, y, &mut piece);
    }
    if !piece.is_empty() {
        pieces.push(piece);
    }
    pieces
}

/// Writes `<stem>.svg` and `<stem>.png` (1200×700 px) showing one panel.
///
/// The legend sits in the upper right in a white box; the grid is light grey. Series
/// are drawn in order (later ones on top); shaded intervals lie under everything.
/// NaN/infinite values are skipped and break the line. The y range covers the finite
/// data with an 8% margin (±1 around the value if all values are equal); if the legend
/// would then hide data, the upper limit is raised just enough to clear it.
pub fn chart(stem: &Path, panel: &Panel) -> Result<(), PlotError> {
    write_both(stem, (WIDTH, CHART_HEIGHT), &ChartFigure { panel })
}

/// Writes `<stem>.svg` and `<stem>.png` with several panels stacked vertically
/// (1200 × 380·n px), a figure title on top and the x label (taken from the last
/// panel) shown once at the bottom. All panels share the same time range; each panel
/// is laid out as in [`chart`].
pub fn overview(stem: &Path, title: &str, panels: &[Panel]) -> Result<(), PlotError> {
    stack(stem, title, panels, &[])
}

/// Writes `<stem>.svg` and `<stem>.png` with the panels stacked vertically as in
/// [`overview`], panel i `heights[i]` px tall (380 where `heights` has no entry or a 0), so
/// that e.g. an error panel can be shorter than the estimates above it. The figure is
/// 1200 px wide and as tall as the panels (at least 380 px).
pub fn stack(stem: &Path, title: &str, panels: &[Panel], heights: &[u32]) -> Result<(), PlotError> {
    let heights: Vec<u32> = (0..panels.len())
        .map(|i| match heights.get(i) {
            Some(&h) if h > 0 => h,
            _ => PANEL_HEIGHT,
        })
        .collect();
    let total = heights
        .iter()
        .fold(0u32, |a, &h| a.saturating_add(h))
        .max(PANEL_HEIGHT);
    write_both(
        stem,
        (WIDTH, total),
        &OverviewFigure {
            title,
            panels,
            heights: &heights,
        },
    )
}

type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// Something that can be drawn onto any plotters backend.
trait Figure {
    /// `raster` is true for the PNG output (wide lines are then drawn with `brush`).
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        raster: bool,
    ) -> DrawResult<DB>;
}

struct ChartFigure<'p, 'a> {
    panel: &'p Panel<'a>,
}

impl Figure for ChartFigure<'_, '_> {
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        raster: bool,
    ) -> DrawResult<DB> {
        let x_range = x_range_of(std::slice::from_ref(self.panel));
        let layout = Layout {
            title: 26,
            tick: 17,
            desc: 19,
            legend: 17,
            x_label_area: 58,
            x_label_area_inner: 58,
        };
        draw_panel(
            &root.margin(6, 0, 0, 0),
            self.panel,
            x_range,
            Some(&self.panel.x_label),
            &layout,
            raster,
            second_axis(self.panel).is_some(),
        )
    }
}

struct OverviewFigure<'p, 'a> {
    title: &'p str,
    panels: &'p [Panel<'a>],
    /// Height of every panel, px (one per panel).
    heights: &'p [u32],
}

impl Figure for OverviewFigure<'_, '_> {
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        raster: bool,
    ) -> DrawResult<DB> {
        let x_range = x_range_of(self.panels);
        let layout = Layout {
            title: 20,
            tick: 15,
            desc: 17,
            legend: 15,
            x_label_area: 52,
            x_label_area_inner: 30,
        };
        let body = root.margin(6, 0, 0, 0).titled(
            self.title,
            (FONT, fitted(self.title, 28, root.dim_in_pixel().0))
                .into_font()
                .color(&BLACK),
        )?;
        let body = body.margin(8, 0, 0, 0);
        if self.panels.is_empty() {
            return Ok(());
        }
        // The title takes its share of the figure; the panels share the rest in
        // proportion to their heights.
        let body_h = body.dim_in_pixel().1 as f64;
        let sum: f64 = self.heights.iter().map(|&h| h as f64).sum::<f64>().max(1.0);
        let mut acc = 0.0;
        let breaks: Vec<i32> = self
            .heights
            .iter()
            .take(self.panels.len().saturating_sub(1))
            .map(|&h| {
                acc += h as f64;
                (acc / sum * body_h).round() as i32
            })
            .collect();
        let areas = body.split_by_breakpoints(Vec::<i32>::new(), breaks);
        let last = self.panels.len() - 1;
        let right = self.panels.iter().any(|p| second_axis(p).is_some());
        for (i, (panel, area)) in self.panels.iter().zip(areas.iter()).enumerate() {
            let x_desc = if i == last {
                Some(panel.x_label.as_str())
            } else {
                None
            };
            draw_panel(area, panel, x_range, x_desc, &layout, raster, right)?;
        }
        Ok(())
    }
}

/// Font sizes and label-area sizes of one figure type.
struct Layout {
    title: u32,
    tick: u32,
    desc: u32,
    legend: u32,
    /// Height of the x label area on a panel that shows the x description.
    x_label_area: u32,
    /// Height of the x label area on a panel that shows only tick labels.
    x_label_area_inner: u32,
}

fn path_with_ext(stem: &Path, ext: &str) -> PathBuf {
    let mut s: OsString = stem.as_os_str().to_owned();
    s.push(".");
    s.push(ext);
    PathBuf::from(s)
}

/// Renders the figure with `draw` into both an SVG and a PNG file.
fn write_both<F: Figure>(stem: &Path, size: (u32, u32), fig: &F) -> Result<(), PlotError> {
    ensure_font();
    let svg_path = path_with_ext(stem, "svg");
    let png_path = path_with_ext(stem, "png");
    let err = |path: &Path, message: String| PlotError::Write {
        path: path.display().to_string(),
        message,
    };

    // SVG: render into memory, then write, so that I/O errors are reported precisely.
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE)
            .map_err(|e| err(&svg_path, e.to_string()))?;
        fig.draw(&root, false)
            .map_err(|e| err(&svg_path, e.to_string()))?;
        root.present().map_err(|e| err(&svg_path, e.to_string()))?;
    }
    std::fs::write(&svg_path, svg).map_err(|e| err(&svg_path, e.to_string()))?;

    {
        let root = BitMapBackend::new(&png_path, size).into_drawing_area();
        root.fill(&WHITE)
            .map_err(|e| err(&png_path, e.to_string()))?;
        fig.draw(&root, true)
            .map_err(|e| err(&png_path, e.to_string()))?;
        root.present().map_err(|e| err(&png_path, e.to_string()))?;
    }
    Ok(())
}

/// Time range covered by the finite samples of all series of all panels.
fn x_range_of(panels: &[Panel]) -> (f64, f64) {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for s in panels.iter().flat_map(|p| p.series.iter()) {
        for (&t, &y) in s.t.iter().zip(s.y.iter()) {
            if t.is_finite() && y.is_finite() {
                lo = lo.min(t);
                hi = hi.max(t);
            }
        }
    }
    if !(lo.is_finite() && hi.is_finite()) {
        (0.0, 1.0)
    } else if hi > lo {
        (lo, hi)
    } else {
        (lo - 1.0, hi + 1.0)
    }
}

/// Value range of the finite samples of a panel, with an 8% margin.
fn y_range_of(panel: &Panel) -> (f64, f64) {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for s in &panel.series {
        for (&t, &y) in s.t.iter().zip(s.y.iter()) {
            if t.is_finite() && y.is_finite() {
                lo = lo.min(y);
                hi = hi.max(y);
            }
        }
    }
    if !(lo.is_finite() && hi.is_finite()) {
        (-1.0, 1.0)
    } else if hi > lo {
        let m = 0.08 * (hi - lo);
        (lo - m, hi + m)
    } else {
        (lo - 1.0, hi + 1.0)
    }
}

fn series_style(s: &Series) -> ShapeStyle {
    PALETTE[s.color % PALETTE.len()].stroke_width(s.width.max(1))
}

/// Pixel offsets of a round brush `width` pixels wide (a single pixel for width 1).
fn brush(width: u32) -> Vec<(i32, i32)> {
    if width <= 1 {
        return vec![(0, 0)];
    }
    let w = width as i32;
    let lo = -(w - 1) / 2;
    let hi = lo + w - 1;
    let c = (lo + hi) as f64 / 2.0;
    let r2 = (width as f64 / 2.0).powi(2) + 0.25;
    let mut out = Vec::new();
    for dx in lo..=hi {
        for dy in lo..=hi {
            let (fx, fy) = (dx as f64 - c, dy as f64 - c);
            if width <= 2 || fx * fx + fy * fy <= r2 {
                out.push((dx, dy));
            }
        }
    }
    out
}

/// Splits a pixel polyline into dashes `on` px long separated by `off` px gaps
/// (measured along the line) and calls `f` with each dash.
fn for_each_dash<E>(
    pts: &[(i32, i32)],
    on: f64,
    off: f64,
    mut f: impl FnMut(&[(i32, i32)]) -> Result<(), E>,
) -> Result<(), E> {
    let Some(&first) = pts.first() else {
        return Ok(());
    };
    let to_i = |p: (f64, f64)| (p.0.round() as i32, p.1.round() as i32);
    let mut start = (first.0 as f64, first.1 as f64);
    let mut solid = true;
    let mut dist = 0.0;
    let mut dash: Vec<(i32, i32)> = vec![first];
    for &p in &pts[1..] {
        let end = (p.0 as f64, p.1 as f64);
        while start != end {
            let (dx, dy) = (end.0 - start.0, end.1 - start.1);
            let d = dx.hypot(dy);
            let len = if solid { on } else { off };
            let left = len - dist;
            if left < d {
                let k = left / d;
                start = (start.0 + dx * k, start.1 + dy * k);
                dist = len;
            } else {
                start = end;
                dist += d;
            }
            if solid {
                dash.push(to_i(start));
            }
            if dist >= len {
                if solid {
                    f(&dash)?;
                    dash.clear();
                } else {
                    dash.push(to_i(start));
                }
                dist = 0.0;
                solid = !solid;
            }
        }
    }
    if dash.len() > 1 {
        f(&dash)?;
    }
    Ok(())
}

/// Padding inside the legend box, px.
const LEGEND_MARGIN: u32 = 8;
/// Width reserved for the line sample in the legend, px.
const LEGEND_SAMPLE: u32 = 38;
/// Distance of the legend box from the plot's upper right corner, px (fixed by plotters).
const LEGEND_OFFSET: i32 = 5;

/// If the legend box (upper right) would cover data, returns a raised upper y limit
/// that puts the data under the box instead; `None` if no change is needed or the box
/// is too tall for that to be reasonable.
fn legend_headroom(
    panel: &Panel,
    layout: &Layout,
    x_range: (f64, f64),
    y_range: (f64, f64),
    (plot_w, plot_h): (u32, u32),
) -> Option<f64> {
    let labels: Vec<&str> = panel
        .series
        .iter()
        .map(|s| s.label.as_str())
        .chain(panel.bands.iter().map(|b| b.label.as_str()))
        .chain(panel.notes.iter().map(String::as_str))
        .filter(|l| !l.is_empty())
        .collect();
    if labels.is_empty() || plot_w == 0 || plot_h == 0 {
        return None;
    }
    // Same measurement plotters uses to lay out the legend.
    let font = (FONT, layout.legend).into_font();
    let mut text = MultiLineText::<(i32, i32), &str>::new((0, 0), font);
    for l in &labels {
        text.push_line(*l);
    }
    let (w, h) = text.estimate_dimension().ok()?;
    let box_w = w + LEGEND_SAMPLE as i32 + 2 * LEGEND_MARGIN as i32;
    let box_h = h + 2 * LEGEND_MARGIN as i32;
    // Fraction of the plot covered from the top, with a few px of clearance.
    let f = (LEGEND_OFFSET + box_h + 6) as f64 / plot_h as f64;
    if f >= 0.45 {
        return None;
    }
    let left_px = plot_w as i32 - box_w - LEGEND_OFFSET - 4;
    let t_left = x_range.0 + left_px as f64 / plot_w as f64 * (x_range.1 - x_range.0);
    let (lo, hi) = y_range;
    let mut m = f64::NEG_INFINITY;
    for s in &panel.series {
        for (&t, &y) in s.t.iter().zip(s.y.iter()) {
            // Data above a fixed range is cut at its top edge, so counts as there.
            if t >= t_left && t.is_finite() && y.is_finite() && y >= lo {
                m = m.max(y.min(hi));
            }
        }
    }
    let bottom = hi - f * (hi - lo);
    if m <= bottom {
        return None;
    }
    let top = (m - f * lo) / (1.0 - f);
    (top > hi && top.is_finite()).then_some(top)
}

/// Attaches a legend entry (label and a short line sample) to a drawn series.
fn add_legend<'a, DB: DrawingBackend + 'a>(
    anno: &mut SeriesAnno<'a, DB>,
    label: &str,
    dash: Dash,
    style: ShapeStyle,
) {
    anno.label(label).legend(move |(x, y)| {
        let pts = vec![(x, y), (x + 30, y)];
        match dash {
            Dash::Solid => PathElement::new(pts, style).into_dyn(),
            Dash::Dashed => DashedPathElement::new(pts, 7, 5, style).into_dyn(),
        }
    });
}

/// Draws one panel into `area`. `right` reserves room for a second axis on the right even
/// where this panel has none, so that the time axes of stacked panels line up.
#[allow(clippy::too_many_arguments)]
fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
    x_range: (f64, f64),
    x_desc: Option<&str>,
    layout: &Layout,
    raster: bool,
    right: bool,
) -> DrawResult<DB> {
    let title_size = fitted(&panel.title, layout.title, area.dim_in_pixel().0);
    let area = area.titled(&panel.title, (FONT, title_size).into_font().color(&BLACK))?;
    let x_area = if x_desc.is_some() {
        layout.x_label_area
    } else {
        layout.x_label_area_inner
    };
    let y2 = second_axis(panel);
    // Without an axis of its own the reserved room is margin: a label area would get
    // the first axis' labels repeated in it.
    let margin_right = match (y2.is_some(), right) {
        (true, _) => 10,
        (false, true) => 10 + RIGHT_AXIS,
        (false, false) => 25,
    };
    let build = |y_range: (f64, f64)| {
        ChartBuilder::on(&area)
            .margin_left(10)
            .margin_right(margin_right)
            .margin_top(4)
            .margin_bottom(6)
            .x_label_area_size(x_area)
            .y_label_area_size(90)
            .right_y_label_area_size(if y2.is_some() { RIGHT_AXIS } else { 0 })
            .build_cartesian_2d(x_range.0..x_range.1, y_range.0..y_range.1)
    };
    let mut y_range = match panel.y_range {
        Some((lo, hi)) if lo.is_finite() && hi.is_finite() && lo < hi => (lo, hi),
        _ => y_range_of(panel),
    };
    let mut chart = build(y_range)?;
    // Building a chart without caption draws nothing, so it may be rebuilt with more
    // headroom if the legend would otherwise hide data.
    let plot_dim = chart.plotting_area().dim_in_pixel();
    if let Some(top) = legend_headroom(panel, layout, x_range, y_range, plot_dim) {
        y_range.1 = top;
        chart = build(y_range)?;
    }

    // The second axis must be attached before the mesh is drawn: it takes over the
    // right label area, where the first axis would otherwise repeat its own labels.
    if let Some(a) = y2 {
        let y2_range = (y_range.0 * a.scale, y_range.1 * a.scale);
        let mut dual = chart.set_secondary_coord(x_range.0..x_range.1, y2_range.0..y2_range.1);
        let any_label = draw_body(&mut dual, panel, x_range, y_range, x_desc, layout, raster)?;
        let fmt = tick_format(y2_range);
        dual.configure_secondary_axes()
            .axis_style(RGBColor(90, 90, 90).stroke_width(1))
            .label_style((FONT, layout.tick).into_font().color(&BLACK))
            .axis_desc_style((FONT, layout.desc).into_font().color(&BLACK))
            .y_labels(8)
            .y_label_formatter(&fmt)
            .y_desc(a.label.as_str())
            .draw()?;
        if any_label {
            draw_legend(&mut dual, layout)?;
        }
    } else {
        let any_label = draw_body(&mut chart, panel, x_range, y_range, x_desc, layout, raster)?;
        if any_label {
            draw_legend(&mut chart, layout)?;
        }
    }
    Ok(())
}

/// Width of the label area of a second y axis, px.
const RIGHT_AXIS: u32 = 90;

/// The panel's second axis, if it has a usable one.
fn second_axis<'p>(panel: &'p Panel) -> Option<&'p Axis2> {
    panel
        .y2
        .as_ref()
        .filter(|a| a.scale.is_finite() && a.scale > 0.0)
}

/// The largest font size up to `size` at which `text` fits into `width` px (at least 10),
/// so that a long title (a model's fault description) shrinks rather than being cut off.
fn fitted(text: &str, size: u32, width: u32) -> u32 {
    let room = width.saturating_sub(16);
    let mut s = size;
    while s > 10 {
        match (FONT, s).into_font().box_size(text) {
            Ok((w, _)) if w > room => s -= 1,
            _ => break,
        }
    }
    s
}

/// Tick labels for an axis over `range`: as many decimals as its tick spacing needs
/// (trailing zeros dropped), in exponent form for very small or large values.
fn tick_format(range: (f64, f64)) -> impl Fn(&f64) -> String {
    let step = (range.1 - range.0).abs() / 10.0;
    let m = range.0.abs().max(range.1.abs());
    let step_exp = if step > 0.0 && step.is_finite() {
        step.log10().floor() as i32
    } else {
        0
    };
    let sci = m.is_finite() && m > 0.0 && !(1e-3..1e5).contains(&m);
    move |&v: &f64| {
        if v == 0.0 || v.abs() < step * 1e-6 {
            return "0".into();
        }
        let trim = |s: String| -> String {
            if s.contains('.') {
                s.trim_end_matches('0').trim_end_matches('.').to_string()
            } else {
                s
            }
        };
        if sci {
            let e = v.abs().log10().floor() as i32;
            let p = (e - step_exp + 1).clamp(0, 6) as usize;
            let text = format!("{v:.p$e}");
            match text.split_once('e') {
                Some((mant, exp)) => format!("{}e{exp}", trim(mant.to_string())),
                None => text,
            }
        } else {
            let d = (1 - step_exp).clamp(0, 12) as usize;
            trim(format!("{v:.d$}"))
        }
    }
}

/// Everything of a panel but the legend box and a second axis: shading, grid and axes,
/// the traces and their legend entries. Returns whether there is a legend entry.
fn draw_body<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    panel: &Panel,
    x_range: (f64, f64),
    y_range: (f64, f64),
    x_desc: Option<&str>,
    layout: &Layout,
    raster: bool,
) -> Result<bool, DrawingAreaErrorKind<DB::ErrorType>> {
    // Shaded intervals first, so grid and data are drawn over them.
    let shade_style = SHADE.mix(SHADE_ALPHA).filled();
    chart.draw_series(
        panel
            .shade
            .iter()
            .filter_map(|&(a, b)| {
                let (a, b) = if a <= b { (a, b) } else { (b, a) };
                let a = if a.is_nan() {
                    x_range.0
                } else {
                    a.max(x_range.0)
                };
                let b = if b.is_nan() {
                    x_range.1
                } else {
                    b.min(x_range.1)
                };
                (a < b).then_some((a, b))
            })
            .map(|(a, b)| Rectangle::new([(a, y_range.0), (b, y_range.1)], shade_style)),
    )?;
    draw_bands(chart, panel, x_range)?;

    {
        let tick_font = (FONT, layout.tick).into_font().color(&BLACK);
        let desc_font = (FONT, layout.desc).into_font().color(&BLACK);
        let fmt = tick_format(y_range);
        let mut mesh = chart.configure_mesh();
        mesh.bold_line_style(GRID_BOLD.stroke_width(1))
            .light_line_style(GRID_LIGHT.stroke_width(1))
            .axis_style(RGBColor(90, 90, 90).stroke_width(1))
            .label_style(tick_font)
            .axis_desc_style(desc_font)
            .x_labels(12)
            .y_labels(8)
            .y_label_formatter(&fmt)
            .y_desc(panel.y_label.as_str());
        if let Some(d) = x_desc {
            mesh.x_desc(d);
        }
        mesh.draw()?;
    }

    // Traces are drawn in pixel coordinates of the plotting area, so that dashes and
    // the raster brush (see `brush`) are measured in pixels.
    let pixels = chart.plotting_area().strip_coord_spec();
    let base = chart.plotting_area().get_base_pixel();
    let columns = pixels.dim_in_pixel().0.max(1) as usize;
    let mut any_label = false;
    for s in &panel.series {
        let style = series_style(s);
        let width = style.stroke_width;
        // plotters rasterises lines wider than 1 px as one mitred polygon, which
        // produces long spurious spikes at the sharp reversals typical of noisy (and
        // min/max-decimated) data. For raster output wide lines are therefore stamped
        // with a round brush of 1 px lines; SVG renderers join wide polylines correctly.
        let offsets = brush(if raster { width } else { 1 });
        let line_style = if offsets.len() > 1 {
            ShapeStyle {
                stroke_width: 1,
                ..style
            }
        } else {
            style
        };
        let mut stroke = |path: &[(i32, i32)]| -> DrawResult<DB> {
            if path.len() < 2 {
                return Ok(());
            }
            for &(dx, dy) in &offsets {
                let shifted: Vec<(i32, i32)> = path.iter().map(|p| (p.0 + dx, p.1 + dy)).collect();
                pixels.draw(&PathElement::new(shifted, line_style))?;
            }
            Ok(())
        };
        let pieces = decimate(s.t, s.y, x_range, columns);
        for piece in pieces.iter().flat_map(|p| clip_y(p, y_range.0, y_range.1)) {
            let mut px: Vec<(i32, i32)> = piece
                .iter()
                .map(|p| {
                    let (x, y) = chart.backend_coord(p);
                    (x - base.0, y - base.1)
                })
                .collect();
            px.dedup();
            if px.len() == 1 {
                // An isolated sample: draw it as a dot.
                px.push((px[0].0 + 1, px[0].1));
            }
            match s.dash {
                Dash::Solid => stroke(&px)?,
                Dash::Dashed => {
                    let on = 3.0 * width as f64 + 3.0;
                    let off = 2.0 * width as f64 + 2.0;
                    for_each_dash(&px, on, off, &mut stroke)?;
                }
            }
        }
        if !s.label.is_empty() {
            let anno = chart.draw_series(std::iter::empty::<PathElement<(f64, f64)>>())?;
            add_legend(anno, &s.label, s.dash, style);
            any_label = true;
        }
    }

    // Legend entries of the bands, then the notes (text only), after the traces.
    for b in panel.bands.iter().filter(|b| !b.label.is_empty()) {
        let anno = chart.draw_series(std::iter::empty::<PathElement<(f64, f64)>>())?;
        anno.label(b.label.as_str()).legend(|(x, y)| {
            Rectangle::new(
                [(x, y - 6), (x + 30, y + 6)],
                BAND.mix(BAND_ALPHA * 2.0).filled(),
            )
        });
        any_label = true;
    }
    for note in panel.notes.iter().filter(|n| !n.is_empty()) {
        let anno = chart.draw_series(std::iter::empty::<PathElement<(f64, f64)>>())?;
        anno.label(note.as_str())
            .legend(|(x, y)| EmptyElement::at((x, y)));
        any_label = true;
    }
    Ok(any_label)
}

/// The legend box in the upper right of a chart.
fn draw_legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    layout: &Layout,
) -> DrawResult<DB> {
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .margin(LEGEND_MARGIN)
        .legend_area_size(LEGEND_SAMPLE)
        .background_style(WHITE.mix(0.9))
        .border_style(RGBColor(150, 150, 150))
        .label_font((FONT, layout.legend).into_font().color(&BLACK))
        .draw()
}

/// Shades the panel's [`Band`]s over the full height of the plot. Spans are drawn in
/// pixels, each at least two columns wide, and merged where they touch, so that a trace of
/// many short holds stays light (in SVG size too) and a single held sample stays visible.
fn draw_bands<'a, DB: DrawingBackend + 'a>(
    chart: &ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    panel: &Panel,
    x_range: (f64, f64),
) -> DrawResult<DB> {
    let pixels = chart.plotting_area().strip_coord_spec();
    let (w, h) = pixels.dim_in_pixel();
    let (w, h) = (w as i32, h as i32);
    let base = chart.plotting_area().get_base_pixel().0;
    let y = chart.y_range().start;
    let px = |t: f64| chart.backend_coord(&(t, y)).0 - base;
    let style = BAND.mix(BAND_ALPHA).filled();
    for band in &panel.bands {
        let mut cols: Vec<(i32, i32)> = band
            .spans
            .iter()
            .filter_map(|&(a, b)| {
                let (a, b) = if a <= b { (a, b) } else { (b, a) };
                if !(a.is_finite() && b.is_finite()) || b < x_range.0 || a > x_range.1 {
                    return None;
                }
                let (l, r) = (px(a.max(x_range.0)), px(b.min(x_range.1)));
                let r = r.max(l + 2).min(w);
                let l = l.clamp(0, w.saturating_sub(1).max(0));
                (l < r).then_some((l, r))
            })
            .collect();
        cols.sort_unstable();
        let mut merged: Vec<(i32, i32)> = Vec::new();
        for (l, r) in cols {
            match merged.last_mut() {
                Some(last) if l <= last.1 => last.1 = last.1.max(r),
                _ => merged.push((l, r)),
            }
        }
        for (l, r) in merged {
            pixels.draw(&Rectangle::new([(l, 0), (r, h)], style))?;
        }
    }
    Ok(())
}

/// The parts of a polyline inside `lo ≤ y ≤ hi`, cut where it crosses a bound (a line
/// leaving a zoomed axis ends at its edge rather than being drawn over the labels).
fn clip_y(piece: &[(f64, f64)], lo: f64, hi: f64) -> Vec<Vec<(f64, f64)>> {
    let inside = |p: &(f64, f64)| p.1 >= lo && p.1 <= hi;
    if piece.iter().all(inside) {
        return vec![piece.to_vec()];
    }
    let mut out = Vec::new();
    let mut cur: Vec<(f64, f64)> = Vec::new();
    if let Some(p) = piece.first().filter(|p| inside(p)) {
        cur.push(*p);
    }
    for w in piece.windows(2) {
        let (q, p) = (w[0], w[1]);
        let dy = p.1 - q.1;
        // The part [s0, s1] of the segment q→p (as fractions of it) within the band.
        let (s0, s1) = if dy == 0.0 {
            if inside(&q) {
                (0.0, 1.0)
            } else {
                (1.0, 0.0)
            }
        } else {
            let (a, b) = ((lo - q.1) / dy, (hi - q.1) / dy);
            (a.min(b).max(0.0), a.max(b).min(1.0))
        };
        if s0 > s1 {
            if !cur.is_empty() {
                out.push(std::mem::take(&mut cur));
            }
            continue;
        }
        let at = |s: f64| (q.0 + s * (p.0 - q.0), (q.1 + s * dy).clamp(lo, hi));
        if s0 > 0.0 || cur.is_empty() {
            if !cur.is_empty() {
                out.push(std::mem::take(&mut cur));
            }
            cur.push(at(s0));
        }
        cur.push(at(s1));
        if s1 < 1.0 {
            out.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// One box of a [`box_plot`]: quantiles of one quantity over the runs of a campaign.
#[derive(Debug, Clone, PartialEq)]
pub struct BoxStats {
    /// The label under the box (e.g. the fault).
    pub label: String,
    /// 5 % quantile: the lower whisker.
    pub p05: f64,
    /// 25 % quantile: the bottom of the box.
    pub p25: f64,
    /// The median line.
    pub p50: f64,
    /// 75 % quantile: the top of the box.
    pub p75: f64,
    /// 95 % quantile: the upper whisker.
    pub p95: f64,
    /// A value to mark beside the box (e.g. the predicted one), if any.
    pub marker: Option<f64>,
}

/// Writes `<stem>.svg` and `<stem>.png` (1200×700 px): one box per entry, whiskers from
/// p05 to p95, the box from p25 to p75, a line at the median and a diamond at the marker.
///
/// The y axis is logarithmic (labels are the values) when every value is positive and
/// they span more than two decades, else linear. Non-finite values are left out.
pub fn box_plot(
    stem: &Path,
    title: &str,
    y_label: &str,
    boxes: &[BoxStats],
) -> Result<(), PlotError> {
    write_both(
        stem,
        (WIDTH, CHART_HEIGHT),
        &BoxFigure {
            title,
            y_label,
            boxes,
        },
    )
}

struct BoxFigure<'a> {
    title: &'a str,
    y_label: &'a str,
    boxes: &'a [BoxStats],
}

impl BoxFigure<'_> {
    /// Every finite value drawn.
    fn values(&self) -> Vec<f64> {
        self.boxes
            .iter()
            .flat_map(|b| {
                [b.p05, b.p25, b.p50, b.p75, b.p95]
                    .into_iter()
                    .chain(b.marker)
            })
            .filter(|v| v.is_finite())
            .collect()
    }

    /// Whether the y axis is logarithmic, and its range (in log10 where it is).
    fn y_axis(&self) -> (bool, (f64, f64)) {
        let v = self.values();
        let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let log = lo > 0.0 && hi / lo > 100.0;
        let (lo, hi) = if log {
            (lo.log10(), hi.log10())
        } else {
            (lo, hi)
        };
        let range = if !(lo.is_finite() && hi.is_finite()) {
            (0.0, 1.0)
        } else if hi > lo {
            // Headroom above for the legend.
            let m = hi - lo;
            (lo - 0.08 * m, hi + 0.25 * m)
        } else {
            (lo - 1.0, hi + 1.0)
        };
        (log, range)
    }
}

impl Figure for BoxFigure<'_> {
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        _raster: bool,
    ) -> DrawResult<DB> {
        let (log, y_range) = self.y_axis();
        let y = |v: f64| if log { v.log10() } else { v };
        let n = self.boxes.len().max(1) as f64;
        let area = root
            .margin(6, 0, 0, 0)
            .titled(self.title, (FONT, 26).into_font().color(&BLACK))?;
        let mut chart = ChartBuilder::on(&area)
            .margin_left(10)
            .margin_right(25)
            .margin_top(4)
            .margin_bottom(6)
            .x_label_area_size(50)
            .y_label_area_size(100)
            .build_cartesian_2d(-0.6..n - 0.4, y_range.0..y_range.1)?;
        let label = |v: &f64| tick(if log { 10f64.powf(*v) } else { *v });
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(0)
            .bold_line_style(GRID_BOLD.stroke_width(1))
            .light_line_style(GRID_LIGHT.stroke_width(1))
            .axis_style(RGBColor(90, 90, 90).stroke_width(1))
            .label_style((FONT, 17).into_font().color(&BLACK))
            .axis_desc_style((FONT, 19).into_font().color(&BLACK))
            .y_labels(8)
            .y_label_formatter(&label)
            .y_desc(self.y_label)
            .draw()?;
        let fill = PALETTE[1].mix(0.25).filled();
        let line = PALETTE[1].stroke_width(2);
        let median = PALETTE[0].stroke_width(3);
        let finite = |v: f64| v.is_finite() && (!log || v > 0.0);
        for (i, b) in self.boxes.iter().enumerate() {
            let x = i as f64;
            if [b.p05, b.p25, b.p50, b.p75, b.p95].into_iter().all(finite) {
                let h = |a: f64, w: f64| [(x - w, y(a)), (x + w, y(a))];
                chart.draw_series([
                    PathElement::new(vec![(x, y(b.p05)), (x, y(b.p25))], line),
                    PathElement::new(vec![(x, y(b.p75)), (x, y(b.p95))], line),
                    PathElement::new(h(b.p05, 0.12).to_vec(), line),
                    PathElement::new(h(b.p95, 0.12).to_vec(), line),
                ])?;
                let corners = [(x - 0.3, y(b.p25)), (x + 0.3, y(b.p75))];
                chart.draw_series([Rectangle::new(corners, fill)])?;
                chart.draw_series([Rectangle::new(corners, line)])?;
                chart.draw_series([PathElement::new(h(b.p50, 0.3).to_vec(), median)])?;
            }
            if let Some(m) = b.marker.filter(|&m| finite(m)) {
                let style = PALETTE[2].filled();
                chart.draw_series([
                    EmptyElement::at((x + 0.38, y(m))) + Polygon::new(diamond(9), style)
                ])?;
            }
            let (px, py) = chart.backend_coord(&(x, y_range.0));
            let font =
                (FONT, 19)
                    .into_font()
                    .color(&BLACK)
                    .pos(plotters::style::text_anchor::Pos::new(
                        plotters::style::text_anchor::HPos::Center,
                        plotters::style::text_anchor::VPos::Top,
                    ));
            root.draw(&Text::new(b.label.clone(), (px, py + 10), font))?;
        }
        let measured = chart.draw_series(std::iter::empty::<PathElement<(f64, f64)>>())?;
        measured
            .label("measured: box p25–p75, line p50, whiskers p05–p95")
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 20, y + 6)], fill));
        if self.boxes.iter().any(|b| b.marker.is_some()) {
            let anno = chart.draw_series(std::iter::empty::<PathElement<(f64, f64)>>())?;
            anno.label("predicted (median over the runs)")
                .legend(|(x, y)| {
                    EmptyElement::at((x + 10, y)) + Polygon::new(diamond(7), PALETTE[2].filled())
                });
        }
        {
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .margin(LEGEND_MARGIN)
                .background_style(WHITE.mix(0.9))
                .border_style(RGBColor(150, 150, 150))
                .label_font((FONT, 17).into_font().color(&BLACK))
                .draw()?;
        }
        Ok(())
    }
}

/// A tick label: three significant digits, in exponent form outside 10⁻³ to 10⁴.
fn tick(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 {
        "0".into()
    } else if (1e-3..1e4).contains(&a) {
        let digits = (2 - a.log10().floor() as i32).max(0) as usize;
        format!("{v:.digits$}")
    } else {
        format!("{v:.2e}")
    }
}

/// A diamond of half-width `r` pixels around (0, 0).
fn diamond(r: i32) -> Vec<(i32, i32)> {
    vec![(0, -r), (r, 0), (0, r), (-r, 0)]
}

#[cfg(test)]
mod tests {
    use super::{clip_y, tick_format};

    #[test]
    fn clipping_cuts_lines_at_the_bounds() {
        // Up through the top bound and back: two pieces ending and starting on it.
        let line = [(0.0, 0.0), (1.0, 2.0), (2.0, 0.0)];
        assert_eq!(
            clip_y(&line, -1.0, 1.0),
            vec![vec![(0.0, 0.0), (0.5, 1.0)], vec![(1.5, 1.0), (2.0, 0.0)]]
        );
        // Wholly outside: nothing; wholly inside: unchanged.
        assert!(clip_y(&[(0.0, 5.0), (1.0, 6.0)], -1.0, 1.0).is_empty());
        assert_eq!(clip_y(&line, -1.0, 3.0), vec![line.to_vec()]);
        // A segment crossing the whole band keeps its middle.
        assert_eq!(
            clip_y(&[(0.0, -2.0), (4.0, 2.0)], -1.0, 1.0),
            vec![vec![(1.0, -1.0), (3.0, 1.0)]]
        );
    }

    #[test]
    fn tick_labels_have_the_digits_their_spacing_needs() {
        let f = tick_format((-0.02, 0.02));
        assert_eq!(
            (f(&0.005), f(&-0.01), f(&0.0)),
            ("0.005".into(), "-0.01".into(), "0".into())
        );
        let f = tick_format((-5e-6, 3e-6));
        assert_eq!((f(&2e-6), f(&-1.5e-6)), ("2e-6".into(), "-1.5e-6".into()));
        let f = tick_format((-8000.0, 8000.0));
        assert_eq!(f(&6000.0), "6000");
    }
}
