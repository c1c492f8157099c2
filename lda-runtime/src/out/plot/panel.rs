//! What a chart shows: a [`Panel`] of [`Series`] over time, with shaded intervals, labelled
//! [`Band`]s, an optional fixed y range and a second y axis ([`Axis2`]).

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
