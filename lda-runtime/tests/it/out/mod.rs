//! The figures of a run and the chart writer.

mod figures;
mod plot;
