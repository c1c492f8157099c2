//! Random linear systems with a planted least-order diagnostic observer.
//!
//! Construction, in observer coordinates z = T x (T random, invertible):
//!   ż_i = z_{i+1} + m_i·y (i < k),  ż_k = m_k·y,        — the planted chain, rows 1…k
//!   ż_j = random row coupled to every z (j > k),         — the rest of the dynamics
//!   y_1 = z_1,  y_2 = random combination of z_{k+1…n},
//!   fault 0 enters the chain first at row v (and anywhere after it), fault 1 only z_{k+1…n}.
//! Then x = T⁻¹z: F = T⁻¹AT, C = C_z T, E = T⁻¹E_z, and Φ = [I_k 0]·T, N = [1 0],
//! M* = [m_1; …; m_k] satisfy eq. 8 (ΦF = [I_k 0]AT = (F*[I_k 0] + M*C_z)T = F*Φ + M*C), with
//! ΦE_1 = (chain rows of E_z column 1) = 0 and ΦE_0 first nonzero in row v.
//!
//! Why no lower order exists generically: an observer of order k' is a nonzero solution
//! v = [N, m_1, …, m_k'] ∈ R^{p(k'+1)} of the n chain-end equations φ_k'F = m_k'C plus the k'
//! decoupling equations φ_i E_1 = 0. With p = 2 there are 2(k'+1) unknowns against n + k'
//! equations; for k' < k ≤ 3 and n ≥ 5 that is 2k' + 2 ≤ n + k' − 1 (k' ≤ n − 3), so the
//! system is overdetermined and random data give only v = 0. The planted structure supplies
//! a solution only at order k (the chain closes only at z_k: z_{k'+1} for k' < k is not in the
//! span of y and of the chain rows, since y_2 mixes the random rest of the state). At order
//! k itself 2(k+1) ≤ n + k for n ≥ k + 2, so the planted solution is generically the only
//! one up to scale: the null space has dimension 1 and N = [1 0] after normalisation.

use crate::common::{abs_prod, column_relative, dynamics_residual, shift, to_rows, Lcg};
use faer::Mat;
use lda_synth::synth::TermStatus;
use lda_synth::{synthesize, Model, Tolerances};
use serde_json::{json, Value};

/// Relative tolerance for eq. 8, the decoupling and the planted matrices.
const TOL: f64 = 1e-9;

/// Inverse by Gauss–Jordan elimination with partial pivoting (panics if singular).
fn inverse(a: &Mat<f64>) -> Mat<f64> {
    let n = a.nrows();
    let mut m = a.clone();
    let mut inv = Mat::<f64>::identity(n, n);
    for col in 0..n {
        let piv = (col..n)
            .max_by(|&i, &j| m[(i, col)].abs().total_cmp(&m[(j, col)].abs()))
            .unwrap();
        assert!(m[(piv, col)].abs() > 1e-12, "singular T");
        for j in 0..n {
            let (x, y) = (m[(col, j)], m[(piv, j)]);
            m[(col, j)] = y;
            m[(piv, j)] = x;
            let (x, y) = (inv[(col, j)], inv[(piv, j)]);
            inv[(col, j)] = y;
            inv[(piv, j)] = x;
        }
        let p = m[(col, col)];
        for j in 0..n {
            m[(col, j)] /= p;
            inv[(col, j)] /= p;
        }
        for i in 0..n {
            if i != col {
                let f = m[(i, col)];
                if f != 0.0 {
                    for j in 0..n {
                        m[(i, j)] -= f * m[(col, j)];
                        inv[(i, j)] -= f * inv[(col, j)];
                    }
                }
            }
        }
    }
    inv
}

/// One planted system.
struct Planted {
    n: usize,
    k: usize,
    /// 1-based chain row where fault 0 enters first.
    v: usize,
    f: Mat<f64>,
    c: Mat<f64>,
    e: Mat<f64>,
    /// Φ = [I_k 0]·T.
    phi: Mat<f64>,
    /// [m_1; …; m_k].
    mstar: Mat<f64>,
    /// f_v of the planted observer (coefficient of fault 0 in chain row v).
    fv: f64,
    /// A nonlinear term in state row r that the planted Φ annihilates (Φ e_r = 0).
    b_row: Option<usize>,
}

fn planted(rng: &mut Lcg, n: usize, k: usize, with_b: bool) -> Planted {
    let v = 1 + rng.index(k);
    let b_row = if with_b {
        Some(k + rng.index(n - k))
    } else {
        None
    };
    // T: random, diagonally weighted so that it is comfortably invertible; column b_row has
    // zeros in the chain rows so that Φ = [I_k 0]T annihilates that state row.
    let mut t = Mat::from_fn(n, n, |i, j| rng.sym() + if i == j { 2.5 } else { 0.0 });
    if let Some(r) = b_row {
        for i in 0..k {
            t[(i, r)] = 0.0;
        }
    }
    let m: Vec<[f64; 2]> = (0..k).map(|_| [rng.sym(), rng.sym()]).collect();
    let mut cz = Mat::<f64>::zeros(2, n);
    cz[(0, 0)] = 1.0;
    for j in k..n {
        cz[(1, j)] = rng.nonzero();
    }
    let mut a = Mat::<f64>::zeros(n, n);
    for i in 0..k {
        if i + 1 < k {
            a[(i, i + 1)] = 1.0;
        }
        for j in 0..n {
            a[(i, j)] += m[i][0] * cz[(0, j)] + m[i][1] * cz[(1, j)];
        }
    }
    for i in k..n {
        for j in 0..n {
            a[(i, j)] = rng.sym();
        }
    }
    let mut ez = Mat::<f64>::zeros(n, 2);
    let fv = rng.nonzero();
    for i in 0..n {
        ez[(i, 0)] = if i + 1 < v {
            0.0
        } else if i + 1 == v {
            fv
        } else {
            rng.sym()
        };
        ez[(i, 1)] = if i < k { 0.0 } else { rng.nonzero() };
    }
    let tinv = inverse(&t);
    let phi = Mat::from_fn(k, n, |i, j| t[(i, j)]);
    Planted {
        n,
        k,
        v,
        f: &(&tinv * &a) * &t,
        c: &cz * &t,
        e: &tinv * &ez,
        phi,
        mstar: Mat::from_fn(k, 2, |i, j| m[i][j]),
        fv,
        b_row,
    }
}

/// Column `j` of E as an n × 1 matrix.
fn e_column(p: &Planted, j: usize) -> Mat<f64> {
    Mat::from_fn(p.n, 1, |i, _| p.e[(i, j)])
}

/// The model file of a planted system; `same_row` makes both faults enter state x2 instead.
fn model_json(p: &Planted, same_row: bool) -> String {
    let states: Vec<Value> = (0..p.n)
        .map(|i| json!({ "name": format!("x{}", i + 1) }))
        .collect();
    let col = |j: usize| -> Vec<f64> { (0..p.n).map(|i| p.e[(i, j)]).collect() };
    let faults = if same_row {
        json!([
            { "name": "d0", "enters": "x2", "size": "s0", "regressor": 1 },
            { "name": "d1", "enters": "x2", "size": "s1", "regressor": 1 }
        ])
    } else {
        json!([
            { "name": "d0", "column": col(0), "size": "s0", "regressor": 1 },
            { "name": "d1", "column": col(1), "size": "s1", "regressor": 1 }
        ])
    };
    let mut model = json!({
        "name": "planted",
        "states": states,
        "outputs": ["y1", "y2"],
        "C": to_rows(&p.c),
        "F": to_rows(&p.f),
        "faults": faults,
    });
    if let Some(r) = p.b_row {
        let b: Vec<Value> = (0..p.n)
            .map(|i| {
                if i == r {
                    json!(format!("0.3*sign(x{})", r + 1))
                } else {
                    json!(0)
                }
            })
            .collect();
        model["B"] = Value::Array(b);
    }
    serde_json::to_string(&model).unwrap()
}

/// Singular values of `m` with each row scaled to unit norm, nonincreasing.
fn normalized_singular_values(m: &Mat<f64>) -> Vec<f64> {
    let scaled = Mat::from_fn(m.nrows(), m.ncols(), |i, j| {
        let norm = (0..m.ncols())
            .map(|l| m[(i, l)].powi(2))
            .sum::<f64>()
            .sqrt();
        m[(i, j)] / norm
    });
    let svd = scaled.svd().expect("svd converges");
    let s = svd.S().column_vector();
    (0..s.nrows()).map(|i| s[i]).collect()
}

fn systems() -> Vec<Planted> {
    let mut rng = Lcg(0x91a7_7ed0_0b5e_4e47);
    (0..24)
        .map(|i| {
            let n = 5 + i % 3;
            let k = 2 + (i / 3) % 2;
            planted(&mut rng, n, k, i % 2 == 1)
        })
        .collect()
}

#[test]
fn the_construction_satisfies_eq8() {
    // Guard of the construction itself, before any synthesis.
    for (idx, p) in systems().iter().enumerate() {
        let fstar = shift(p.k);
        assert!(
            dynamics_residual(&p.phi, &p.f, &fstar, &p.mstar, &p.c) <= 1e-12,
            "system {idx}: planted eq. 8"
        );
        for j in 0..p.n {
            assert!((p.phi[(0, j)] - p.c[(0, j)]).abs() <= 1e-15 * p.c[(0, j)].abs().max(1.0));
        }
        let e1 = e_column(p, 1);
        let img = &p.phi * &e1;
        let img_size = abs_prod(&p.phi, &e1);
        assert!(
            column_relative(&img, &img_size) <= 1e-12,
            "system {idx}: planted ΦE_1"
        );
    }
}

#[test]
fn synthesis_finds_the_planted_observer() {
    let all = systems();
    let with_b = all.iter().filter(|p| p.b_row.is_some()).count();
    assert!(all.len() >= 20 && with_b >= 10);
    // Every (order, entry row) combination occurs: k = 2 with v = 1, 2 and k = 3 with v = 1, 2, 3.
    let combos: std::collections::BTreeSet<(usize, usize)> =
        all.iter().map(|p| (p.k, p.v)).collect();
    assert_eq!(combos.len(), 5, "combinations {combos:?}");
    for (idx, p) in all.iter().enumerate() {
        let tag = format!(
            "system {idx} (n = {}, k = {}, v = {}, B row {:?})",
            p.n, p.k, p.v, p.b_row
        );
        let model =
            Model::from_json_str(&model_json(p, false), "planted.json").expect("valid model");
        let ev = model.evaluate(&model.default_point()).expect("evaluates");
        let o = synthesize(&model, &ev, 0, &Tolerances::default())
            .unwrap_or_else(|e| panic!("{tag}: no observer: {e}"));
        assert_eq!(o.order, p.k, "{tag}: order");
        assert_eq!(o.entry_row, p.v - 1, "{tag}: entry row");
        assert!(
            o.eq8.max() <= TOL,
            "{tag}: library eq. 8 residual {:?}",
            o.eq8
        );

        // eq. 8 by this file's products.
        let k = o.order;
        let fstar = shift(k);
        let nrow = Mat::from_fn(1, 2, |_, j| o.n[j]);
        let phi1 = Mat::from_fn(1, p.n, |_, j| o.phi[(0, j)]);
        let out = &phi1 - &nrow * &p.c;
        let out_size = Mat::from_fn(1, p.n, |_, j| phi1[(0, j)].abs()) + abs_prod(&nrow, &p.c);
        assert!(column_relative(&out, &out_size) <= TOL, "{tag}: C*Φ = NC");
        assert!(
            dynamics_residual(&o.phi, &p.f, &fstar, &o.mstar, &p.c) <= TOL,
            "{tag}: ΦF = F*Φ + M*C"
        );

        // Decoupled from fault 1, and sees fault 0 first at row v.
        let e1 = e_column(p, 1);
        let img1 = &o.phi * &e1;
        assert!(
            column_relative(&img1, &abs_prod(&o.phi, &e1)) <= TOL,
            "{tag}: ΦE_1 = {:?}",
            to_rows(&img1)
        );

        // Row space of the found Φ equals that of the planted [I_k 0]T.
        let stacked = Mat::from_fn(2 * k, p.n, |i, j| {
            if i < k {
                o.phi[(i, j)]
            } else {
                p.phi[(i - k, j)]
            }
        });
        let s = normalized_singular_values(&stacked);
        let found = normalized_singular_values(&o.phi);
        assert!(
            found[k - 1] / found[0] > 1e-6,
            "{tag}: found Φ has rank < k: {found:?}"
        );
        assert!(s[k - 1] / s[0] > 1e-6, "{tag}: stacked rank < k: {s:?}");
        assert!(
            s[k] / s[0] <= TOL,
            "{tag}: row spaces differ: singular values {s:?}"
        );

        // The null space is generically one-dimensional (see the top of the file), so with
        // N normalised to first entry 1 the observer is the planted one itself.
        assert_eq!(o.feasible_dim, 1, "{tag}: feasible_dim");
        assert!(
            (o.n[0] - 1.0).abs() <= TOL && o.n[1].abs() <= TOL,
            "{tag}: N = {:?}",
            o.n
        );
        for i in 0..k {
            let scale = (0..p.n).fold(0.0f64, |a, j| a.max(p.phi[(i, j)].abs()));
            for j in 0..p.n {
                assert!(
                    (o.phi[(i, j)] - p.phi[(i, j)]).abs() <= TOL * scale,
                    "{tag}: Φ[{i}][{j}] {} vs planted {}",
                    o.phi[(i, j)],
                    p.phi[(i, j)]
                );
            }
            for j in 0..2 {
                let w = p.mstar[(i, j)];
                assert!(
                    (o.mstar[(i, j)] - w).abs() <= TOL * w.abs().max(1.0),
                    "{tag}: M*[{i}][{j}]"
                );
            }
        }
        assert!(
            (o.fv - p.fv).abs() <= TOL * p.fv.abs(),
            "{tag}: fv {} vs planted {}",
            o.fv,
            p.fv
        );

        // The nonlinear term, where there is one, is annihilated.
        match p.b_row {
            Some(r) => {
                assert_eq!(o.nonlinear.len(), 1, "{tag}: nonlinear terms");
                assert_eq!(o.nonlinear[0].row, r, "{tag}: term row");
                assert_eq!(
                    o.nonlinear[0].status,
                    TermStatus::Annihilated,
                    "{tag}: term status"
                );
                assert!(
                    (0..k).all(|i| o.phi[(i, r)] == 0.0),
                    "{tag}: Φ column {r} not exactly zero"
                );
            }
            None => assert!(o.nonlinear.is_empty(), "{tag}: nonlinear terms"),
        }
    }
}

#[test]
fn no_observer_when_both_faults_enter_the_same_row() {
    // With E_0 = E_1 the decoupling ΦE_1 = 0 forces ΦE_0 = 0: no order can see fault 0.
    let mut rng = Lcg(0x0000_dead_beef_0042);
    for (n, k) in [(5, 2), (6, 3), (7, 2)] {
        let p = planted(&mut rng, n, k, false);
        let model =
            Model::from_json_str(&model_json(&p, true), "same-row.json").expect("valid model");
        let ev = model.evaluate(&model.default_point()).expect("evaluates");
        for fault in 0..2 {
            let err = match synthesize(&model, &ev, fault, &Tolerances::default()) {
                Ok(o) => panic!(
                    "n = {n}: fault {fault} got an observer of order {} with ΦE = {:?}",
                    o.order, o.fault_image
                ),
                Err(e) => e,
            };
            assert_eq!(err.fault, fault);
            assert_eq!(
                err.attempts.len(),
                n,
                "n = {n}: attempts {:?}",
                err.attempts
            );
            for (i, attempt) in err.attempts.iter().enumerate() {
                assert!(
                    attempt.order == i + 1 && !attempt.reasons.is_empty(),
                    "n = {n}: attempt {i}: {attempt}"
                );
            }
        }
    }
}
