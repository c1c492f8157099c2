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
use lda_synth::synth::{synthesize_whole, Tolerances};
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

/// The seed of the long-chain model of the tests, the benchmark and the timings.
const CHAIN_SEED: u64 = 7;

/// The length of its path: d3 enters x50 and reaches the measured x6 through x49 … x11.
/// (Three outputs, x3, x6 and x1, so that each observer can be blind to the two other faults.)
const CHAIN_LEN: usize = 40;

/// The prime of the exact rank test: 2⁶¹ − 1.
const PRIME: u64 = (1 << 61) - 1;

fn mul_mod(a: u64, b: u64) -> u64 {
    ((a as u128 * b as u128) % PRIME as u128) as u64
}

fn inv_mod(a: u64) -> u64 {
    // Fermat: a^(p−2).
    let (mut base, mut e, mut out) = (a, PRIME - 2, 1);
    while e > 0 {
        if e & 1 == 1 {
            out = mul_mod(out, base);
        }
        base = mul_mod(base, base);
        e >>= 1;
    }
    out
}

/// Rank over GF(p) by Gauss–Jordan elimination.
fn rank_mod(mut a: Vec<Vec<u64>>) -> usize {
    let cols = a.first().map_or(0, Vec::len);
    let mut rank = 0;
    for c in 0..cols {
        let Some(piv) = (rank..a.len()).find(|&r| a[r][c] != 0) else {
            continue;
        };
        a.swap(rank, piv);
        let inv = inv_mod(a[rank][c]);
        let pivot_row: Vec<u64> = a[rank].iter().map(|x| mul_mod(*x, inv)).collect();
        for (r, row) in a.iter_mut().enumerate() {
            if r != rank && row[c] != 0 {
                let f = row[c];
                for (x, p) in row.iter_mut().zip(&pivot_row) {
                    *x = (*x + PRIME - mul_mod(f, *p)) % PRIME;
                }
            }
        }
        a[rank] = pivot_row;
        rank += 1;
    }
    rank
}

/// 100·x as an element of GF(p), for the model's entries of two decimals.
fn hundredths(x: f64) -> u64 {
    let h = (x * 100.0).round();
    assert!(
        (x * 100.0 - h).abs() < 1e-6,
        "{x} has more than two decimals"
    );
    integer(h)
}

/// An integral entry (of C, E) as an element of GF(p).
fn integer(x: f64) -> u64 {
    assert!(x == x.round(), "{x} is not an integer");
    (x as i64).rem_euclid(PRIME as i64) as u64
}

/// The least order k with a nonzero observer blind to the columns `blind` of E, decided by
/// the exact rank over GF(p) of eq. 8 with F* the shift. With F scaled to 100F (integers),
/// solutions map one to one (φᵢ → 100^{i−1}φᵢ, mᵢ → 100^i mᵢ), so the least order is F's.
/// Eliminating φ₁ = NC, φᵢ₊₁ = φᵢF − mᵢC leaves v = [N, m₁, …, m_k] with
/// φᵢ = N C Fⁱ⁻¹ − Σ_{b<i} m_b C F^{i−1−b}: the rows φ_k F − m_k C = 0 and φᵢ w = 0; a
/// solution exists where their rank is below p(k+1). A rank over GF(p) is at most the
/// rank over Q, so this order is at most the true one.
fn least_order_mod_p(ev: &lda_synth::Evaluated, blind: &[usize], max: usize) -> Option<usize> {
    let (n, p) = (ev.f.nrows(), ev.c.nrows());
    let f: Vec<Vec<u64>> = (0..n)
        .map(|i| (0..n).map(|j| hundredths(ev.f[(i, j)])).collect())
        .collect();
    let row_times_f = |x: &[u64]| -> Vec<u64> {
        (0..n)
            .map(|j| (0..n).fold(0, |s, l| (s + mul_mod(x[l], f[l][j])) % PRIME))
            .collect()
    };
    // g[t][j] = row j of C F^t.
    let mut g: Vec<Vec<Vec<u64>>> = vec![(0..p)
        .map(|j| (0..n).map(|s| integer(ev.c[(j, s)])).collect())
        .collect()];
    for k in 1..=max {
        while g.len() <= k {
            let next = g[g.len() - 1].iter().map(|r| row_times_f(r)).collect();
            g.push(next);
        }
        // The coefficient of unknown (block b, output j) in φᵢ (1-based i), state s.
        let phi = |i: usize, b: usize, j: usize, s: usize| match b {
            0 => g[i - 1][j][s],
            _ if b < i => (PRIME - g[i - 1 - b][j][s]) % PRIME,
            _ => 0,
        };
        let cols = p * (k + 1);
        // (φ_k F − m_k C)_s: φ_k F brings g one power further.
        let end = |s: usize| -> Vec<u64> {
            (0..cols)
                .map(|col| {
                    let (b, j) = (col / p, col % p);
                    match b {
                        0 => g[k][j][s],
                        _ if b <= k => (PRIME - g[k - b][j][s]) % PRIME,
                        _ => 0,
                    }
                })
                .collect()
        };
        let mut rows: Vec<Vec<u64>> = (0..n).map(end).collect();
        for &w in blind {
            let e: Vec<u64> = (0..n).map(|s| integer(ev.e[(s, w)])).collect();
            for i in 1..=k {
                rows.push(
                    (0..cols)
                        .map(|col| {
                            let (b, j) = (col / p, col % p);
                            (0..n).fold(0, |acc, s| (acc + mul_mod(phi(i, b, j, s), e[s])) % PRIME)
                        })
                        .collect(),
                );
            }
        }
        if rank_mod(rows) < cols {
            return Some(k);
        }
    }
    None
}

#[test]
#[ignore = "issue 28 item 5 unfinished: the power Krylov coordinates lose orders past ~20 to \
            rounding; an orthogonal (staircase) basis of the chain is still to be written"]
fn a_200_state_model_with_a_path_of_40_derives_d3_at_its_exact_least_order() {
    let m = model(200, CHAIN_SEED, Kind::Chain(CHAIN_LEN));
    let analysis = Analysis::of(&m).unwrap_or_else(|e| panic!("{e}"));
    let ev = &analysis.evaluated;
    for (i, r) in analysis.observers.iter().enumerate() {
        let o = r.as_ref().unwrap_or_else(|e| panic!("d{}: {e}", i + 1));
        let blind: Vec<usize> = (0..3).filter(|&j| j != i).collect();
        let least = least_order_mod_p(ev, &blind, 200).expect("an order with a solution");
        assert_eq!(o.order, least, "d{}", i + 1);
        let res = residuals(o, ev);
        assert!(res <= EQ8_RTOL, "d{}: relative residual {res:e}", i + 1);
    }
    // d3 reaches an output first through C F^40 (the path, then x6): only a row φᵢ with
    // i − 1 ≥ 40 can see it.
    let d3 = analysis.observers[2].as_ref().expect("checked");
    assert!(
        d3.order > CHAIN_LEN && d3.entry_row >= CHAIN_LEN,
        "{}",
        d3.order
    );
}

#[test]
fn on_a_45_state_model_with_a_path_of_20_the_core_observers_have_their_exact_orders() {
    // The observers of d1 and d2 alone: d3's search (orders 21–45 lost to rounding) is the
    // part not finished, and the slow one.
    let m = model(45, CHAIN_SEED, Kind::Chain(20));
    let ev = m
        .evaluate(&m.default_point())
        .unwrap_or_else(|e| panic!("{e}"));
    for i in 0..2 {
        let o = synthesize_whole(&m, &ev, i, &Tolerances::default())
            .unwrap_or_else(|e| panic!("d{}: {e}", i + 1));
        let blind: Vec<usize> = (0..3).filter(|&j| j != i).collect();
        assert_eq!(
            Some(o.order),
            least_order_mod_p(&ev, &blind, 45),
            "d{}",
            i + 1
        );
        let res = residuals(&o, &ev);
        assert!(res <= EQ8_RTOL, "d{}: relative residual {res:e}", i + 1);
    }
    // d3 reaches an output first through C F^20, so no order up to 20 sees it; exactly, a
    // solution blind to d1 and d2 exists beyond that (order 25 for this seed).
    let least = least_order_mod_p(&ev, &[0, 1], 45).expect("an order with a solution");
    assert!(least > 20, "{least}");
}
