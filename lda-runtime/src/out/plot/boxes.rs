//! Box plots of a campaign: per quantity the 5/25/50/75/95 % quantiles over the runs and a
//! marker (the predicted value), on a logarithmic y axis where the values span more than two
//! decades.

use super::figure::{write_both, DrawResult, Figure, PlotError, CHART_HEIGHT, WIDTH};
use super::font::FONT;
use super::legend::LEGEND_MARGIN;
use super::style::{GRID_BOLD, GRID_LIGHT, PALETTE};
use super::ticks::tick;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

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

/// A diamond of half-width `r` pixels around (0, 0).
fn diamond(r: i32) -> Vec<(i32, i32)> {
    vec![(0, -r), (r, 0), (0, r), (-r, 0)]
}
