//! Labelled matrices of right-aligned cells, as `lda derive` lays out its matrices.

use lda_runtime::out::format::six_digits;
use lda_synth::lang::expr::Expr;
use std::fmt::Write;

/// A labelled matrix of numbers ([`six_digits`]), indented by two spaces.
pub fn number_matrix(out: &mut String, name: &str, rows: &[Vec<f64>]) {
    let cells: Vec<Vec<String>> = rows
        .iter()
        .map(|r| r.iter().map(|x| six_digits(*x)).collect())
        .collect();
    matrix(out, "  ", name, &cells);
}

/// Expressions as the cells of a matrix.
pub fn expressions(rows: &[Vec<Expr>]) -> Vec<Vec<String>> {
    rows.iter()
        .map(|r| r.iter().map(Expr::to_string).collect())
        .collect()
}

/// A labelled matrix of right-aligned cells, indented by `indent`.
pub fn matrix(out: &mut String, indent: &str, name: &str, rows: &[Vec<String>]) {
    let width = rows
        .iter()
        .flatten()
        .map(|c| c.chars().count())
        .max()
        .unwrap_or(1);
    for (i, row) in rows.iter().enumerate() {
        let label = if i == 0 {
            format!("{name} =")
        } else {
            String::new()
        };
        let body: Vec<String> = row.iter().map(|c| format!("{c:>width$}")).collect();
        let _ = writeln!(out, "{indent}{label:<9}[ {} ]", body.join("  "));
    }
}
