//! `lda paper`: the section-5 experiment and its report.

mod experiment;
mod report;
