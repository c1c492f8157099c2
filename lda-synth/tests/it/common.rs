//! Helpers shared by the integration tests of lda-synth (`paper_observers`, `planted`,
//! `scaling`): the servo model, a deterministic random generator, the section-5 trajectory,
//! small matrix helpers and the tolerance comparisons. Each test file uses only part of them.

#![allow(dead_code)]

use faer::Mat;
use lda_synth::{synthesize_all, Evaluated, Model, Observer, Point, Tolerances};
pub use lda_test_support::rng::Lcg;
use std::path::{Path, PathBuf};

/// The servo model file of the workspace.
pub fn servo_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/servo.json")
}

pub fn servo() -> Model {
    Model::from_file(&servo_path()).expect("servo model loads")
}

/// The parameters that the tests perturb at random points.
pub const PERTURBED: [&str; 9] = ["c", "J", "L", "R", "k_vg", "k_vm", "k_m", "k_w", "k_u"];

/// The section-5 trajectory at time t (q2 follows sin 0.5t, a_m = i_g·a_g, I = 0.5 A) set
/// into `p`: state i (named with `state_suffix`) gets d_i times its value, then `params`.
pub fn set_trajectory(
    p: &mut Point,
    t: f64,
    state_suffix: &str,
    d: &[f64; 5],
    params: &[(&str, f64)],
) {
    let set = |p: &mut Point, name: &str, v: f64| {
        p.set(name, v).unwrap_or_else(|e| panic!("{name}: {e}"))
    };
    set(p, "q1", (0.2 * t).sin());
    set(p, "q1_dot", 0.2 * (0.2 * t).cos());
    set(p, "q3", t.sin());
    set(p, "q3_dot", t.cos());
    set(p, "q3_ddot", -t.sin());
    let x = [
        (0.5 * t).sin(),
        0.5 * (0.5 * t).cos(),
        100.0 * (0.5 * t).sin(),
        50.0 * (0.5 * t).cos(),
        0.5,
    ];
    for (i, name) in ["a_g", "a_g_dot", "a_m", "a_m_dot", "I"].iter().enumerate() {
        set(p, &format!("{name}{state_suffix}"), d[i] * x[i]);
    }
    for (name, v) in params {
        set(p, name, *v);
    }
}

/// The default point of `model` on the section-5 trajectory at time t, in its own states.
pub fn trajectory_point(model: &Model, t: f64) -> Point {
    let mut p = model.default_point();
    set_trajectory(&mut p, t, "", &[1.0; 5], &[]);
    p
}

/// The evaluated point and the observer of every fault (panics if one has none).
pub fn observers_at(model: &Model, point: &Point) -> (Evaluated, Vec<Observer>) {
    let ev = model.evaluate(point).expect("the point evaluates");
    let obs = synthesize_all(model, &ev, &Tolerances::default())
        .into_iter()
        .enumerate()
        .map(|(i, r)| {
            r.unwrap_or_else(|e| panic!("{}: fault d{} has no observer: {e}", model.name, i + 1))
        })
        .collect();
    (ev, obs)
}

pub fn to_rows(m: &Mat<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect())
        .collect()
}

/// The first `ncols` entries of every row as a matrix.
pub fn mat_rows(rows: &[Vec<f64>], ncols: usize) -> Mat<f64> {
    Mat::from_fn(rows.len(), ncols, |i, j| rows[i][j])
}

/// `v` as a 1 × len matrix.
pub fn row_mat(v: &[f64]) -> Mat<f64> {
    Mat::from_fn(1, v.len(), |_, j| v[j])
}

/// The k × k shift F* of eq. 8 (ones on the superdiagonal).
pub fn shift(k: usize) -> Mat<f64> {
    Mat::from_fn(k, k, |i, j| if j == i + 1 { 1.0 } else { 0.0 })
}

/// Entrywise |a|·|b|.
pub fn abs_prod(a: &Mat<f64>, b: &Mat<f64>) -> Mat<f64> {
    Mat::from_fn(a.nrows(), b.ncols(), |i, j| {
        (0..a.ncols()).map(|l| (a[(i, l)] * b[(l, j)]).abs()).sum()
    })
}

/// max_j (max_i |resid_ij|) / (max_i size_ij); a nonzero residual against a zero size is ∞.
pub fn column_relative(resid: &Mat<f64>, size: &Mat<f64>) -> f64 {
    let mut worst = 0.0f64;
    for j in 0..resid.ncols() {
        let r = (0..resid.nrows()).fold(0.0f64, |a, i| a.max(resid[(i, j)].abs()));
        let s = (0..size.nrows()).fold(0.0f64, |a, i| a.max(size[(i, j)]));
        let rel = if r == 0.0 {
            0.0
        } else if s > 0.0 {
            r / s
        } else {
            f64::INFINITY
        };
        worst = worst.max(rel);
    }
    worst
}

/// The eq. 8 dynamics residual ΦF − F*Φ − M*C, relative (column by column) to
/// |Φ||F| + |F*||Φ| + |M*||C|.
pub fn dynamics_residual(
    phi: &Mat<f64>,
    f: &Mat<f64>,
    fstar: &Mat<f64>,
    mstar: &Mat<f64>,
    c: &Mat<f64>,
) -> f64 {
    let r = phi * f - fstar * phi - mstar * c;
    let size = abs_prod(phi, f) + abs_prod(fstar, phi) + abs_prod(mstar, c);
    column_relative(&r, &size)
}

/// How the comparison scale of an all-zero expected column is chosen.
#[derive(Clone, Copy)]
pub enum ZeroColumn {
    /// The column must match exactly.
    Exact,
    /// The largest |want| of the whole matrix.
    MatrixMax,
}

/// Compare entry by entry: |got − want| ≤ max(rtol·|want|, floor·(largest |want| of the
/// column)); an all-zero expected column is scaled as `zero` says.
#[track_caller]
pub fn assert_columns_close(
    what: &str,
    got: &[Vec<f64>],
    want: &[Vec<f64>],
    rtol: f64,
    floor: f64,
    zero: ZeroColumn,
) {
    assert_eq!(got.len(), want.len(), "{what}: number of rows");
    let ncols = want.first().map_or(0, |r| r.len());
    let all_max = want.iter().flatten().fold(0.0f64, |a, v| a.max(v.abs()));
    for (i, row) in got.iter().enumerate() {
        assert_eq!(row.len(), ncols, "{what}: number of columns in row {i}");
    }
    for j in 0..ncols {
        let col_max = want.iter().fold(0.0f64, |a, r| a.max(r[j].abs()));
        let scale = if col_max > 0.0 {
            col_max
        } else {
            match zero {
                ZeroColumn::Exact => 0.0,
                ZeroColumn::MatrixMax => all_max,
            }
        };
        for i in 0..want.len() {
            let (g, w) = (got[i][j], want[i][j]);
            let tol = (rtol * w.abs()).max(floor * scale);
            assert!(
                (g - w).abs() <= tol,
                "{what}[{i}][{j}]: got {g:e}, expected {w:e} (tolerance {tol:e})\n got  {got:?}\n want {want:?}"
            );
        }
    }
}

/// Compare the pairs (got_i, want_i) (up to the shorter of the two; the caller checks the
/// lengths where they matter): |got_i − want_i| ≤ max(rtol·|want_i|, floor·(largest |want|)).
#[track_caller]
pub fn assert_entries_close(what: &str, got: &[f64], want: &[f64], rtol: f64, floor: f64) {
    let scale = want.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        let tol = (rtol * w.abs()).max(floor * scale);
        assert!(
            (g - w).abs() <= tol,
            "{what}: entry {i} got {g:e}, expected {w:e} (tolerance {tol:e})\n got  {got:?}\n want {want:?}"
        );
    }
}

/// A model file of the workspace's `models/` folder, e.g. `model_file("dc-motor.json")`.
pub fn model_file(file: &str) -> Model {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../models")
        .join(file);
    Model::from_file(&path).unwrap_or_else(|e| panic!("{file} loads: {e}"))
}

/// The eq. 8 residuals of `o` computed with the tests' own products: C*Φ − NC, ΦF − F*Φ − M*C
/// and G* − ΦG, each relative (column by column) to the sum of the magnitudes of its terms.
pub fn eq8_by_hand(o: &Observer, ev: &Evaluated) -> [(&'static str, f64); 3] {
    let k = o.order;
    let fstar = shift(k);
    let cstar = Mat::from_fn(1, k, |_, j| if j == 0 { 1.0 } else { 0.0 });
    let nrow = row_mat(&o.n);
    let out = &cstar * &o.phi - &nrow * &ev.c;
    let out_size = abs_prod(&cstar, &o.phi) + abs_prod(&nrow, &ev.c);
    let input = &o.gstar - &o.phi * &ev.g;
    let in_size =
        abs_prod(&o.phi, &ev.g) + Mat::from_fn(k, ev.g.ncols(), |i, j| o.gstar[(i, j)].abs());
    [
        ("C*Φ − NC", column_relative(&out, &out_size)),
        (
            "ΦF − F*Φ − M*C",
            dynamics_residual(&o.phi, &ev.f, &fstar, &o.mstar, &ev.c),
        ),
        ("G* − ΦG", column_relative(&input, &in_size)),
    ]
}
