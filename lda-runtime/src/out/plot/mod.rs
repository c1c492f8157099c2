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

mod boxes;
mod charts;
mod decimation;
mod draw;
mod figure;
mod font;
mod legend;
mod lines;
mod panel;
mod style;
mod ticks;

pub use boxes::{box_plot, BoxStats};
pub use charts::{chart, overview, stack};
pub use decimation::decimate;
pub use figure::PlotError;
pub use panel::{Axis2, Band, Dash, Panel, Series};
