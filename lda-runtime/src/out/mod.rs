//! The files of a run: the trace, metrics and figures ([`output`]), the charts themselves
//! (`plot`, feature `plot`), and output folders replaced whole or not at all ([`staging`]).

pub mod format;
pub mod output;
#[cfg(feature = "plot")]
pub mod plot;
pub mod staging;
