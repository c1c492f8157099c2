//! The time-series figures: one panel ([`chart`]), or several stacked vertically that share
//! the time axis ([`overview`], and [`stack`] with a height per panel; the body below the
//! title is split in proportion to the heights).

use super::draw::{draw_panel, second_axis};
use super::figure::{write_both, DrawResult, Figure, PlotError, CHART_HEIGHT, PANEL_HEIGHT, WIDTH};
use super::font::{fitted, FONT};
use super::panel::Panel;
use super::style::Layout;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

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
