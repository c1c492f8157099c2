//! Drawing one panel: the y range (the data's with an 8 % margin, a fixed zoom, raised to
//! clear the legend), shading and bands under the grid and axes, the traces decimated and
//! clipped in pixel coordinates (dashed, or stamped with a round brush for raster output),
//! a second y axis and the legend.

use super::decimation::decimate;
use super::figure::DrawResult;
use super::font::{fitted, FONT};
use super::legend::{add_legend, draw_legend, legend_headroom};
use super::lines::{brush, clip_y, for_each_dash};
use super::panel::{Axis2, Dash, Panel, Series};
use super::style::{Layout, BAND, BAND_ALPHA, GRID_BOLD, GRID_LIGHT, PALETTE, SHADE, SHADE_ALPHA};
use super::ticks::tick_format;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;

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

/// Draws one panel into `area`. `right` reserves room for a second axis on the right even
/// where this panel has none, so that the time axes of stacked panels line up.
#[allow(clippy::too_many_arguments)]
pub(super) fn draw_panel<DB: DrawingBackend>(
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
pub(super) fn second_axis<'p>(panel: &'p Panel) -> Option<&'p Axis2> {
    panel
        .y2
        .as_ref()
        .filter(|a| a.scale.is_finite() && a.scale > 0.0)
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

/// Shades the panel's [`Band`](super::Band)s over the full height of the plot. Spans are
/// drawn in pixels, each at least two columns wide, and merged where they touch, so that a
/// trace of many short holds stays light (in SVG size too) and a single held sample stays
/// visible.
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
