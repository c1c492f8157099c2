//! The legend box in a chart's upper right: its entries, the box itself, and the headroom
//! that keeps it off the data (the upper y limit raised so the data lie under the box).

use super::figure::DrawResult;
use super::font::FONT;
use super::panel::{Dash, Panel};
use super::style::Layout;
use plotters::chart::SeriesAnno;
use plotters::coord::types::RangedCoordf64;
use plotters::element::DashedPathElement;
use plotters::prelude::*;

/// Padding inside the legend box, px.
pub(super) const LEGEND_MARGIN: u32 = 8;
/// Width reserved for the line sample in the legend, px.
const LEGEND_SAMPLE: u32 = 38;
/// Distance of the legend box from the plot's upper right corner, px (fixed by plotters).
const LEGEND_OFFSET: i32 = 5;

/// If the legend box (upper right) would cover data, returns a raised upper y limit
/// that puts the data under the box instead; `None` if no change is needed or the box
/// is too tall for that to be reasonable.
pub(super) fn legend_headroom(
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
pub(super) fn add_legend<'a, DB: DrawingBackend + 'a>(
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

/// The legend box in the upper right of a chart.
pub(super) fn draw_legend<'a, DB: DrawingBackend + 'a>(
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
