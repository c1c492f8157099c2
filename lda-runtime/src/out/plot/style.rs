//! The look shared by every figure: the palette, the fills of shaded intervals and bands,
//! the grid colours, and the font and label-area sizes of each figure type ([`Layout`]).

use plotters::prelude::*;

/// The palette: near-black, then colour-blind-friendly distinct hues (Okabe–Ito).
pub(super) const PALETTE: [RGBColor; 7] = [
    RGBColor(25, 25, 25),    // near-black: true value
    RGBColor(0, 114, 178),   // blue
    RGBColor(213, 94, 0),    // vermillion
    RGBColor(0, 158, 115),   // bluish green
    RGBColor(204, 121, 167), // reddish purple
    RGBColor(230, 159, 0),   // orange
    RGBColor(86, 180, 233),  // sky blue
];

/// Fill of shaded intervals (drawn with transparency).
pub(super) const SHADE: RGBColor = RGBColor(255, 170, 60);
pub(super) const SHADE_ALPHA: f64 = 0.18;
/// Fill of [`Band`](super::Band)s: light grey, light enough for the grid and data to show
/// through.
pub(super) const BAND: RGBColor = RGBColor(150, 150, 150);
pub(super) const BAND_ALPHA: f64 = 0.22;
pub(super) const GRID_BOLD: RGBColor = RGBColor(205, 205, 205);
pub(super) const GRID_LIGHT: RGBColor = RGBColor(236, 236, 236);

/// Font sizes and label-area sizes of one figure type.
pub(super) struct Layout {
    pub(super) title: u32,
    pub(super) tick: u32,
    pub(super) desc: u32,
    pub(super) legend: u32,
    /// Height of the x label area on a panel that shows the x description.
    pub(super) x_label_area: u32,
    /// Height of the x label area on a panel that shows only tick labels.
    pub(super) x_label_area_inner: u32,
}
