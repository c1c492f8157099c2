//! Synthesis at scale: random sparse models (`tests/support/src/sparse.rs`) of 20 and 30 states.
//!
//! - The observers of a 30-state model satisfy eq. 8 and their decoupling, checked here by
//!   multiplying the matrices out: each residual relative, column by column, to the size of
//!   its terms, at most 1e-9 (the default `Tolerances::eq8`; a correct observer is at
//!   rounding, ~1e-13 for these orders of 7–8).
//! - With a budget of exact work too small for its closed forms, the same model gets the typed
//!   "budget exceeded" outcome and still its numeric design, frozen at the operating point.
//! - The code generation of `observers!` on a 20-state numeric model either succeeds or stops
//!   with a clear message, its exact work bounded by the budget (so that the test cannot hang).
//!
//! Nothing here measures time: `benches/scale.rs` does.

use lda_test_support::sparse;

use lda_synth::codegen::{generate_model, render, CodegenError, Options as CodegenOptions};
use lda_synth::design::Flag;
use lda_synth::model::FeedbackSpec;
use lda_synth::symbolic::budget::{Budget, Exceeded};
use lda_synth::synth::closed::ClosedFormError;
use lda_synth::{Analysis, Design, Model, Observer, Options};
use sparse::{sparse_model, Kind};

/// Relative tolerance of eq. 8 and of the decoupling.
const EQ8_RTOL: f64 = 1e-9;

fn model(n: usize, seed: u64, kind: Kind) -> Model {
    let text = sparse_model(n, seed, kind);
    Model::from_json_str(&text, &format!("sparse{n}.json")).unwrap_or_else(|e| panic!("{e}"))
}

/// max over columns of max|r_ij| / max size_ij, for matrices as row vectors.
fn column_relative(r: &[Vec<f64>], size: &[Vec<f64>]) -> f64 {
    let cols = r.first().map_or(0, Vec::len);
    (0..cols)
        .map(|j| {
            let rj = r.iter().map(|row| row[j].abs()).fold(0.0, f64::max);
            let sj = size.iter().map(|row| row[j]).fold(0.0, f64::max);
            if rj == 0.0 {
                0.0
            } else {
                rj / sj
            }
        })
        .fold(0.0, f64::max)
}

/// `Σ_l a(i, l)·b(l, j)` and `Σ_l |a(i, l)·b(l, j)|` for dimensions (rows, inner, cols).
fn product(
    dims: (usize, usize, usize),
    a: impl Fn(usize, usize) -> f64,
    b: impl Fn(usize, usize) -> f64,
) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let (rows, inner, cols) = dims;
    let mut p = vec![vec![0.0; cols]; rows];
    let mut s = vec![vec![0.0; cols]; rows];
    for i in 0..rows {
        for j in 0..cols {
            for l in 0..inner {
                let t = a(i, l) * b(l, j);
                p[i][j] += t;
                s[i][j] += t.abs();
            }
        }
    }
    (p, s)
}

/// The relative residuals of C*Φ = NC, ΦF = F*Φ + M*C (F* the shift) and ΦE_j = 0 for the
/// other faults, computed from the observer's matrices and the model's at the point.
fn residuals(o: &Observer, ev: &lda_synth::Evaluated) -> f64 {
    let (k, n, p) = (o.order, ev.f.nrows(), ev.c.nrows());
    let (nc, nc_size) = product((1, p, n), |_, l| o.n[l], |l, j| ev.c[(l, j)]);
    let out: Vec<Vec<f64>> = vec![(0..n).map(|j| o.phi[(0, j)] - nc[0][j]).collect()];
    let out_size: Vec<Vec<f64>> = vec![(0..n)
        .map(|j| o.phi[(0, j)].abs() + nc_size[0][j])
        .collect()];
    let (pf, pf_size) = product((k, n, n), |i, l| o.phi[(i, l)], |l, j| ev.f[(l, j)]);
    let (mc, mc_size) = product((k, p, n), |i, l| o.mstar[(i, l)], |l, j| ev.c[(l, j)]);
    // (F*Φ)_i = Φ_{i+1}, zero in the last row.
    let shifted = |i: usize, j: usize| if i + 1 < k { o.phi[(i + 1, j)] } else { 0.0 };
    let dynamics: Vec<Vec<f64>> = (0..k)
        .map(|i| {
            (0..n)
                .map(|j| pf[i][j] - shifted(i, j) - mc[i][j])
                .collect()
        })
        .collect();
    let dyn_size: Vec<Vec<f64>> = (0..k)
        .map(|i| {
            (0..n)
                .map(|j| pf_size[i][j] + shifted(i, j).abs() + mc_size[i][j])
                .collect()
        })
        .collect();
    let others = (0..ev.e.ncols()).filter(|&j| j != o.fault);
    let decoupling = others
        .map(|f| {
            let (pe, pe_size) = product((k, n, 1), |i, l| o.phi[(i, l)], |l, _| ev.e[(l, f)]);
            column_relative(&pe, &pe_size)
        })
        .fold(0.0, f64::max);
    column_relative(&out, &out_size)
        .max(column_relative(&dynamics, &dyn_size))
        .max(decoupling)
}

#[test]
fn a_30_state_model_derives_observers_that_satisfy_eq8() {
    let m = model(30, 1, Kind::Symbolic);
    let analysis = Analysis::of(&m).unwrap_or_else(|e| panic!("{e}"));
    let mut found = 0;
    for (i, r) in analysis.observers.iter().enumerate() {
        let Ok(o) = r else { continue };
        found += 1;
        let res = residuals(o, &analysis.evaluated);
        assert!(res <= EQ8_RTOL, "d{}: relative residual {res:e}", i + 1);
        // The own fault is seen, first in the entry row.
        let seen: f64 = (0..30)
            .map(|l| o.phi[(o.entry_row, l)] * analysis.evaluated.e[(l, i)])
            .sum();
        assert!(seen != 0.0 && (seen - o.fv).abs() <= 1e-9 * seen.abs());
    }
    assert_eq!(found, 2, "both faults of seed 1 have an observer");
    Design::new(&analysis).unwrap_or_else(|e| panic!("{e}"));
}

#[test]
fn past_the_budget_the_closed_form_is_refused_and_the_design_is_numeric() {
    let m = model(30, 1, Kind::Symbolic);
    let options = Options {
        exact: Budget { work: 1_000_000 },
        ..Default::default()
    };
    let analysis = Analysis::new(&m, m.default_point(), options).unwrap_or_else(|e| panic!("{e}"));
    let symbolic = analysis.symbolic().expect("no entry divides by zero");
    for i in 0..2 {
        match symbolic.why_not(i) {
            Some(ClosedFormError::Budget(Exceeded { spent, limit, .. })) => {
                assert!(*spent > *limit && *limit == 1_000_000, "{spent} of {limit}");
            }
            other => panic!(
                "d{}: expected the budget to be exceeded, got {other:?}",
                i + 1
            ),
        }
    }
    let design = Design::new(&analysis).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(design.observers.len(), 2);
    for (od, obs) in design.observers.iter().zip(&analysis.observers) {
        let obs = obs.as_ref().expect("an observer");
        assert!(!od.closed_form, "{}", od.fault);
        // The frozen numbers are the numeric observer's.
        for i in 0..obs.order {
            for j in 0..30 {
                assert_eq!(od.phi[i][j].eval(&|_| None).ok(), Some(obs.phi[(i, j)]));
            }
        }
        // F holds the signal ρ (in x5's decay), so Φ may move along trajectories: frozen.
        let note = od.flags.iter().find_map(|f| match f {
            Flag::NoClosedForm { reason, frozen } => Some((reason.clone(), *frozen)),
            _ => None,
        });
        let (reason, frozen) = note.unwrap_or_else(|| panic!("{}: no note", od.fault));
        assert!(reason.starts_with("budget exceeded ("), "{reason}");
        assert!(frozen, "{}: the model has a signal in F", od.fault);
        let text = od
            .flags
            .iter()
            .map(ToString::to_string)
            .collect::<Vec<_>>()
            .join("; ");
        assert!(text.contains("no closed form (budget exceeded"), "{text}");
    }
}

/// Poles for each observer of `m`: v + 1 of them at −2, −3, … (v the entry row, 1-based).
fn poles(m: &Model) -> Vec<(String, FeedbackSpec)> {
    let analysis = Analysis::of(m).unwrap_or_else(|e| panic!("{e}"));
    analysis
        .observers
        .iter()
        .enumerate()
        .filter_map(|(i, r)| {
            let o = r.as_ref().ok()?;
            let list: Vec<String> = (0..o.entry_row + 2)
                .map(|j| format!("{}", -2.0 - j as f64))
                .collect();
            let spec = lda_synth::model::feedback::parse_poles(&list.join(",")).ok()?;
            Some((m.faults[i].name.clone(), FeedbackSpec::Poles(spec)))
        })
        .collect()
}

#[test]
fn code_generation_of_a_20_state_numeric_model_succeeds_or_says_why() {
    let m = model(20, 1, Kind::Numeric);
    let options = CodegenOptions {
        feedback: poles(&m),
        ..Default::default()
    };
    match generate_model(&m, &options) {
        Ok(tokens) => {
            let code = render(&tokens).unwrap_or_else(|e| panic!("{e}"));
            assert!(
                code.contains("pub mod sparse20"),
                "{}",
                &code[..code.len().min(400)]
            );
        }
        Err(e) => {
            let text = e.to_string();
            assert!(text.starts_with("sparse20.json: "), "{text}");
            assert!(
                text.contains("budget exceeded") || text.contains("no observer"),
                "{text}"
            );
        }
    }
}

#[test]
fn code_generation_refuses_frozen_numbers_where_phi_moves() {
    // The symbolic 20-state model: with a budget too small for any closed form, the observers
    // whose Φ holds the signal cannot be emitted, and the error says why.
    let m = model(20, 1, Kind::Symbolic);
    let options = CodegenOptions {
        feedback: poles(&m),
        exact: Budget { work: 1_000 },
        ..Default::default()
    };
    let err = generate_model(&m, &options).expect_err("no code without closed forms");
    match &err {
        CodegenError::NoClosedForm { reason, .. } => {
            assert!(reason.starts_with("budget exceeded"), "{reason}")
        }
        other => panic!("{other}"),
    }
    assert!(err.to_string().contains("moves with the signals"), "{err}");
}
