//! The observers of the model library (`models/servo-encoder.json`, `dc-motor.json`,
//! `two-mass.json`, `electro-hydraulic.json`) against closed forms derived by hand from eq. 8,
//! evaluated at each model's operating point and at random parameter (and state) points.
//!
//! Method, for every fault: write Φ row by row, φ₁ = NC, φ_{i+1} = φ_iF − m_iC, with the
//! chain end φ_kF = m_kC and the decoupling Φ_{:,j} = 0 for the rows j that the other faults
//! enter; the least k with a nonzero solution is the order. Scaling convention: N is scaled so
//! that its first nonzero entry is 1 (the library's, `Observer::n`); every solution below is
//! unique up to that scaling, so Φ, M*, G* and f_v are then fixed. F* is the k × k shift,
//! G* = ΦG, f_v = ΦE of the entry row (the fault's column is a unit vector in every model).
//!
//! **servo-encoder** (states a_g, a_g_dot, a_m, a_m_dot, I; y = a_g, a_m, I, i.e. C picks
//! 0, 2, 4). F rows: [0,1,0,0,0], [−a,−b,e,0,0], [0,0,0,1,0], [α,0,−β,−γ,κ],
//! [0,0,0,−k_w/L,−R/L] with a = c i_g²/H, b = (k_vg+h)/H, e = c i_g/H, α = c i_g/J, β = c/J,
//! γ = k_vm/J, κ = k_m/J; G = k_u/L in row 4.
//!   O1 (columns 3, 4 zero): φ₁ = [n1,0,n2,0,n3], column 4 ⇒ n3 = 0; φ₁F = [0,n1,0,n2,0],
//!   φ₂ = φ₁F − m₁C, column 3 ⇒ n2 = 0, so n1 = 1; column 4 ⇒ m13 = 0. k = 1 fails (φ₁F has
//!   column 1 = n1). φ₂ = [−m11,1,−m12,0,0], φ₂F = [−a, −m11−b, e, −m12, 0] must lie in the span
//!   of C: m11 = −b, m12 = 0, m₂ = [−a, e, 0]. Φ = [[1,0,0,0,0],[b,1,0,0,0]],
//!   M* = [[−b,0,0],[−a,e,0]], G* = 0, k = 2, entry row 1, f_v = 1.
//!   O2 (columns 1, 4 zero): column 1 of φ₂ forces n1 = 0, so n2 = 1; φ₂ = [0,0,γ,1,0] with
//!   m₁ = [0,−γ,0]; φ₂F = [α,0,−β,0,κ] ⇒ m₂ = [α,−β,κ]. k = 2, entry row 1, f_v = 1.
//!   O3 (columns 1, 3 zero): φ₁F = [0, n1, 0, n2 − n3 k_w/L, −n3 R/L] in the span of C ⇒ n1 = 0,
//!   n2 = n3 k_w/L: N = [0, 1, ℓ], ℓ = L/k_w, Φ = [0,0,1,0,ℓ], M* = [0,0,−R/k_w],
//!   G* = ℓ k_u/L = k_u/k_w, f_v = ℓ, k = 1.
//!
//! **dc-motor** (th, w, I; y = th, I). F = [[0,1,0],[0,−p,κ],[0,−ε,−R/L]], G = [0,0,1/L] with
//! p = b/J, κ = i_g k_m/J, ε = i_g k_w/L, J = J_l + i_g² J_m.
//!   O1 (column 2 zero): n2 = 0, n1 = 1, φ₂ = [0,1,0] − m₁C, column 2 ⇒ m12 = 0; φ₂F =
//!   [0, −m11 − p, κ] ⇒ m11 = −p, m₂ = [0, κ]. Φ = [[1,0,0],[p,1,0]], k = 2, f_v = 1.
//!   O2 (column 1 zero): φ₁F = [0, n1 − n2 ε, −n2 R/L] ⇒ n1 = n2 ε: N = [1, ℓ], ℓ = L/(i_g k_w),
//!   Φ = [1,0,ℓ], M* = [0, −R/(i_g k_w)], G* = 1/(i_g k_w), f_v = ℓ, k = 1.
//!
//! **two-mass** (th_m, w_m, th_l, w_l, I; y = th_m, th_l, I). F rows [0,1,0,0,0],
//! [0,−a_m,0,σ_m,κ], [0,0,0,1,0], [0,σ_l,0,−a_l,0], [0,−k_w/L,0,0,−R/L] with
//! a_m = (b_m+c_s)/J_m, σ_m = c_s/J_m, κ = k_m/J_m, a_l = (b_l+c_s)/J_l, σ_l = c_s/J_l.
//!   O1 (columns 3, 4 zero): as the servo's, n1 = 1; m₁ = [−a_m, σ_m, 0] clears columns 1 and 3
//!   of φ₂F: Φ = [[1,0,0,0,0],[a_m,1,−σ_m,0,0]], m₂ = [0,0,κ], k = 2, f_v = 1.
//!   O2 (columns 1, 4 zero): N = [0,1,0], m₁ = [σ_l, −a_l, 0], Φ = [[0,0,1,0,0],[−σ_l,0,a_l,1,0]],
//!   φ₂F = 0 ⇒ m₂ = 0, k = 2, f_v = 1.
//!   O3 (columns 1, 3 zero): N = [1, 0, ℓ], ℓ = L/k_w, Φ = [1,0,0,0,ℓ], M* = [0,0,−R/k_w],
//!   G* = 1/k_w, f_v = ℓ, k = 1.
//!
//! **electro-hydraulic** (x, v, p, s; y = x, p, s). F rows [0,1,0,0], [0,−a,e,0], [0,−γ,−λ,0],
//! [0,0,0,−1/τ_v], G = K_v/τ_v in row 3, with a = b_v/m, e = A/m, γ = 4βA/V_t, λ = 4βC_tl/V_t.
//!   O1 (columns 2, 3 zero): n1 = 1, m₁ = [−a,0,0], m₂ = [0,e,0], Φ = [[1,0,0,0],[a,1,0,0]], k = 2.
//!   O2 (columns 1, 3 zero): φ₁F = [0, n1 − n2γ, −n2λ, 0] ⇒ n1 = n2γ: N = [1, ℓ, 0], ℓ = 1/γ,
//!   Φ = [1,0,ℓ,0], M* = [0, −λℓ, 0] = [0, −C_tl/A, 0], G* = 0, f_v = ℓ, k = 1.
//!   O3 (columns 1, 2 zero): N = [0,0,1], Φ = [0,0,0,1], M* = [0,0,−1/τ_v], G* = K_v/τ_v.
//!
//! Nonlinear terms: a row r of B is annihilated where Φ_{:,r} = 0 (read off the Φ above),
//! admissible otherwise (every state it needs is measured or reconstructed). The states an
//! observer reconstructs are those of its admissible terms, of its regressor and of its
//! excitation; the convention checked is that a measured state is read from y and an unmeasured
//! one from the x* row it appears in, x_s = x*_i − (the other terms of that Φ row)·y.
//!
//! Tolerances: every entry within max(RTOL·|expected|, COL_FLOOR·(largest expected entry of its
//! column)), so entries of different units (the hydraulic model mixes 1 and 1e-10 in Φ) are
//! each compared at their own scale; eq. 8 residuals relative to the size of their terms.

use crate::common::{
    assert_columns_close, assert_entries_close, eq8_by_hand, model_file, observers_at,
    set_trajectory, shift, to_rows, Lcg, ZeroColumn, PERTURBED,
};
use lda_synth::synth::TermStatus::{self, Admissible, Annihilated};
use lda_synth::{Evaluated, Model, Point};

/// Relative tolerance of every closed-form comparison.
const RTOL: f64 = 1e-10;
/// Absolute floor, relative to the largest expected entry of the same column.
const COL_FLOOR: f64 = 1e-12;
/// Tolerance of the eq. 8 residuals, relative (column by column) to the size of the terms.
const EQ8_TOL: f64 = 1e-12;
/// Random parameter points per model.
const RANDOM_POINTS: usize = 6;

/// The closed-form observer of one fault.
struct Expected {
    phi: Vec<Vec<f64>>,
    n: Vec<f64>,
    mstar: Vec<Vec<f64>>,
    gstar: Vec<Vec<f64>>,
    entry_row: usize,
    fv: f64,
    /// (row of B, its status, the states it depends on), every nonlinear row.
    terms: Vec<(usize, TermStatus, Vec<usize>)>,
    /// (state, coefficients of x*, coefficients of y).
    recon: Vec<(usize, Vec<f64>, Vec<f64>)>,
}

/// A parameter's value at the evaluated point.
fn val(ev: &Evaluated, name: &str) -> f64 {
    *ev.values
        .get(name)
        .unwrap_or_else(|| panic!("no value for {name}"))
}

/// One library model: its file, how to pick its test points, and its hand derivation.
struct Case {
    file: &'static str,
    orders: &'static [usize],
    /// The state (and signal) values set at random points: (name, range); parameters are all
    /// scaled by factors in [0.5, 2] (log-uniform).
    states: &'static [(&'static str, f64)],
    expected: fn(&Evaluated) -> Vec<Expected>,
}

const CASES: [Case; 4] = [
    Case {
        file: "servo-encoder.json",
        orders: &[2, 2, 1],
        states: &[],
        expected: servo_encoder,
    },
    Case {
        file: "dc-motor.json",
        orders: &[2, 1],
        states: &[("th", 3.0), ("w", 2.0), ("I", 5.0)],
        expected: dc_motor,
    },
    Case {
        file: "two-mass.json",
        orders: &[2, 2, 1],
        states: &[
            ("th_m", 3.0),
            ("w_m", 20.0),
            ("th_l", 3.0),
            ("w_l", 20.0),
            ("I", 5.0),
        ],
        expected: two_mass,
    },
    Case {
        file: "electro-hydraulic.json",
        orders: &[2, 1, 1],
        states: &[("x", 0.1), ("v", 0.3), ("p", 5.0e6), ("s", 1.0)],
        expected: electro_hydraulic,
    },
];

fn servo_encoder(ev: &Evaluated) -> Vec<Expected> {
    let v = |n: &str| val(ev, n);
    // H and h are the model's named expressions of eq. 26 (paper_observers checks them
    // against eq. 26 written out); everything else is a parameter.
    let (hh, h) = (v("H"), v("h"));
    let (c, i_g, j, l) = (v("c"), v("i_g"), v("J"), v("L"));
    let a = c * i_g * i_g / hh;
    let b = (v("k_vg") + h) / hh;
    let e = c * i_g / hh;
    let (alpha, beta, gamma, kappa) = (c * i_g / j, c / j, v("k_vm") / j, v("k_m") / j);
    let ell = l / v("k_w");
    let terms = |s1, s3| vec![(1, s1, vec![0, 1]), (3, s3, vec![3])];
    vec![
        Expected {
            phi: vec![vec![1.0, 0.0, 0.0, 0.0, 0.0], vec![b, 1.0, 0.0, 0.0, 0.0]],
            n: vec![1.0, 0.0, 0.0],
            mstar: vec![vec![-b, 0.0, 0.0], vec![-a, e, 0.0]],
            gstar: vec![vec![0.0], vec![0.0]],
            entry_row: 1,
            fv: 1.0,
            terms: terms(Admissible, Annihilated),
            recon: vec![
                (0, vec![0.0, 0.0], vec![1.0, 0.0, 0.0]),
                (1, vec![0.0, 1.0], vec![-b, 0.0, 0.0]),
            ],
        },
        Expected {
            phi: vec![
                vec![0.0, 0.0, 1.0, 0.0, 0.0],
                vec![0.0, 0.0, gamma, 1.0, 0.0],
            ],
            n: vec![0.0, 1.0, 0.0],
            mstar: vec![vec![0.0, -gamma, 0.0], vec![alpha, -beta, kappa]],
            gstar: vec![vec![0.0], vec![0.0]],
            entry_row: 1,
            fv: 1.0,
            terms: terms(Annihilated, Admissible),
            recon: vec![(3, vec![0.0, 1.0], vec![0.0, -gamma, 0.0])],
        },
        Expected {
            phi: vec![vec![0.0, 0.0, 1.0, 0.0, ell]],
            n: vec![0.0, 1.0, ell],
            mstar: vec![vec![0.0, 0.0, -v("R") / v("k_w")]],
            gstar: vec![vec![v("k_u") / v("k_w")]],
            entry_row: 0,
            fv: ell,
            terms: terms(Annihilated, Annihilated),
            recon: vec![(4, vec![0.0], vec![0.0, 0.0, 1.0])],
        },
    ]
}

fn dc_motor(ev: &Evaluated) -> Vec<Expected> {
    let v = |n: &str| val(ev, n);
    let i_g = v("i_g");
    let j = v("J_l") + i_g * i_g * v("J_m");
    let p = v("b") / j;
    let kappa = i_g * v("k_m") / j;
    let ikw = i_g * v("k_w");
    let ell = v("L") / ikw;
    vec![
        Expected {
            phi: vec![vec![1.0, 0.0, 0.0], vec![p, 1.0, 0.0]],
            n: vec![1.0, 0.0],
            mstar: vec![vec![-p, 0.0], vec![0.0, kappa]],
            gstar: vec![vec![0.0], vec![0.0]],
            entry_row: 1,
            fv: 1.0,
            terms: vec![(1, Admissible, vec![0, 1])],
            recon: vec![
                (0, vec![0.0, 0.0], vec![1.0, 0.0]),
                (1, vec![0.0, 1.0], vec![-p, 0.0]),
            ],
        },
        Expected {
            phi: vec![vec![1.0, 0.0, ell]],
            n: vec![1.0, ell],
            mstar: vec![vec![0.0, -v("R") / ikw]],
            gstar: vec![vec![1.0 / ikw]],
            entry_row: 0,
            fv: ell,
            terms: vec![(1, Annihilated, vec![0, 1])],
            recon: vec![(2, vec![0.0], vec![0.0, 1.0])],
        },
    ]
}

fn two_mass(ev: &Evaluated) -> Vec<Expected> {
    let v = |n: &str| val(ev, n);
    let (j_m, j_l, c_s) = (v("J_m"), v("J_l"), v("c_s"));
    let a_m = (v("b_m") + c_s) / j_m;
    let s_m = c_s / j_m;
    let kappa = v("k_m") / j_m;
    let a_l = (v("b_l") + c_s) / j_l;
    let s_l = c_s / j_l;
    let ell = v("L") / v("k_w");
    // Row w_m of B: −T_s(th_m − th_l) − M_cm sign(w_m); row w_l: T_s − M_cl sign(w_l).
    let terms = |s1, s3| vec![(1, s1, vec![0, 1, 2]), (3, s3, vec![0, 2, 3])];
    let measured = |state: usize, yi: usize, k: usize| {
        let mut y = vec![0.0; 3];
        y[yi] = 1.0;
        (state, vec![0.0; k], y)
    };
    vec![
        Expected {
            phi: vec![
                vec![1.0, 0.0, 0.0, 0.0, 0.0],
                vec![a_m, 1.0, -s_m, 0.0, 0.0],
            ],
            n: vec![1.0, 0.0, 0.0],
            mstar: vec![vec![-a_m, s_m, 0.0], vec![0.0, 0.0, kappa]],
            gstar: vec![vec![0.0], vec![0.0]],
            entry_row: 1,
            fv: 1.0,
            terms: terms(Admissible, Annihilated),
            recon: vec![
                measured(0, 0, 2),
                (1, vec![0.0, 1.0], vec![-a_m, s_m, 0.0]),
                measured(2, 1, 2),
            ],
        },
        Expected {
            phi: vec![
                vec![0.0, 0.0, 1.0, 0.0, 0.0],
                vec![-s_l, 0.0, a_l, 1.0, 0.0],
            ],
            n: vec![0.0, 1.0, 0.0],
            mstar: vec![vec![s_l, -a_l, 0.0], vec![0.0, 0.0, 0.0]],
            gstar: vec![vec![0.0], vec![0.0]],
            entry_row: 1,
            fv: 1.0,
            terms: terms(Annihilated, Admissible),
            recon: vec![
                measured(0, 0, 2),
                measured(2, 1, 2),
                (3, vec![0.0, 1.0], vec![s_l, -a_l, 0.0]),
            ],
        },
        Expected {
            phi: vec![vec![1.0, 0.0, 0.0, 0.0, ell]],
            n: vec![1.0, 0.0, ell],
            mstar: vec![vec![0.0, 0.0, -v("R") / v("k_w")]],
            gstar: vec![vec![1.0 / v("k_w")]],
            entry_row: 0,
            fv: ell,
            terms: terms(Annihilated, Annihilated),
            recon: vec![measured(4, 2, 1)],
        },
    ]
}

fn electro_hydraulic(ev: &Evaluated) -> Vec<Expected> {
    let v = |n: &str| val(ev, n);
    let m = v("m");
    let a = v("b_v") / m;
    let e = v("A") / m;
    let gamma = 4.0 * v("beta") * v("A") / v("V_t");
    let lambda = 4.0 * v("beta") * v("C_tl") / v("V_t");
    let ell = 1.0 / gamma;
    let tau = v("tau_v");
    // Row v of B: −F_c sign(v)/m − g; row p: the valve flow Q(s, p).
    let terms = |s1, s2| vec![(1, s1, vec![1]), (2, s2, vec![2, 3])];
    vec![
        Expected {
            phi: vec![vec![1.0, 0.0, 0.0, 0.0], vec![a, 1.0, 0.0, 0.0]],
            n: vec![1.0, 0.0, 0.0],
            mstar: vec![vec![-a, 0.0, 0.0], vec![0.0, e, 0.0]],
            gstar: vec![vec![0.0], vec![0.0]],
            entry_row: 1,
            fv: 1.0,
            terms: terms(Admissible, Annihilated),
            recon: vec![(1, vec![0.0, 1.0], vec![-a, 0.0, 0.0])],
        },
        Expected {
            phi: vec![vec![1.0, 0.0, ell, 0.0]],
            n: vec![1.0, ell, 0.0],
            mstar: vec![vec![0.0, -lambda * ell, 0.0]],
            gstar: vec![vec![0.0]],
            entry_row: 0,
            fv: ell,
            terms: terms(Annihilated, Admissible),
            recon: vec![
                (2, vec![0.0], vec![0.0, 1.0, 0.0]),
                (3, vec![0.0], vec![0.0, 0.0, 1.0]),
            ],
        },
        Expected {
            phi: vec![vec![0.0, 0.0, 0.0, 1.0]],
            n: vec![0.0, 0.0, 1.0],
            mstar: vec![vec![0.0, 0.0, -1.0 / tau]],
            gstar: vec![vec![v("K_v") / tau]],
            entry_row: 0,
            fv: 1.0,
            terms: terms(Annihilated, Annihilated),
            recon: vec![],
        },
    ]
}

/// The operating point, then random points: every parameter times a factor in [0.5, 2] and
/// the listed states uniform in ±range. The servo's points lie on the section-5 trajectory at
/// random times with its usual perturbed parameters (`crate::common::PERTURBED`).
fn points(case: &Case, model: &Model) -> Vec<(String, Point)> {
    let mut out = vec![("operating point".to_string(), model.default_point())];
    let mut rng = Lcg(0x11b_2a4f_0000_0013);
    for i in 0..RANDOM_POINTS {
        let mut p = model.default_point();
        let mut desc = format!("random point {i} (");
        if case.file.starts_with("servo") {
            let t = 20.0 * rng.next_f64();
            set_trajectory(&mut p, t, "", &[1.0; 5], &[]);
            desc += &format!("t = {t:.3}");
            for name in PERTURBED {
                let v = p.get(name).expect(name) * rng.factor();
                p.set(name, v).expect(name);
                desc += &format!(", {name} = {v:.6e}");
            }
        } else {
            for q in &model.parameters {
                let v = q.value * rng.factor();
                p.set(&q.name, v).expect(&q.name);
                desc += &format!("{} = {v:.6e}, ", q.name);
            }
            for (name, range) in case.states {
                let v = range * rng.sym();
                p.set(name, v).expect(name);
                desc += &format!("{name} = {v:.6e}, ");
            }
        }
        desc += ")";
        out.push((desc, p));
    }
    out
}

fn assert_matrix(what: &str, got: &[Vec<f64>], want: &[Vec<f64>]) {
    assert_columns_close(what, got, want, RTOL, COL_FLOOR, ZeroColumn::MatrixMax);
}

/// Runs `check` on every observer of every point of every model, with its closed form.
fn for_each_observer(check: impl Fn(&str, &Evaluated, &lda_synth::Observer, &Expected)) {
    for case in &CASES {
        let model = model_file(case.file);
        for (desc, p) in points(case, &model) {
            let (ev, obs) = observers_at(&model, &p);
            let want = (case.expected)(&ev);
            assert_eq!(obs.len(), want.len(), "{}: {desc}: faults", case.file);
            for (i, (o, w)) in obs.iter().zip(&want).enumerate() {
                let what = format!("{}, {desc}, O{}", case.file, i + 1);
                assert_eq!(o.fault, i, "{what}: fault index");
                check(&what, &ev, o, w);
            }
        }
    }
}

#[test]
fn orders_match_the_hand_derivation() {
    for case in &CASES {
        let model = model_file(case.file);
        for (desc, p) in points(case, &model) {
            let (_, obs) = observers_at(&model, &p);
            let orders: Vec<usize> = obs.iter().map(|o| o.order).collect();
            assert_eq!(orders, case.orders, "{}: {desc}", case.file);
            // The stated orders are also those of the closed forms below.
            let ev = model.evaluate(&p).expect("the point evaluates");
            let hand: Vec<usize> = (case.expected)(&ev).iter().map(|e| e.phi.len()).collect();
            assert_eq!(hand, case.orders, "{}: closed forms", case.file);
        }
    }
}

#[test]
fn matrices_match_the_closed_forms() {
    for_each_observer(|what, _, o, w| {
        let k = w.phi.len();
        assert_eq!(o.order, k, "{what}: order");
        assert_matrix(&format!("{what}: Φ"), &to_rows(&o.phi), &w.phi);
        assert_matrix(
            &format!("{what}: F*"),
            &to_rows(&o.fstar),
            &to_rows(&shift(k)),
        );
        assert_matrix(
            &format!("{what}: N"),
            std::slice::from_ref(&o.n),
            std::slice::from_ref(&w.n),
        );
        assert_matrix(&format!("{what}: M*"), &to_rows(&o.mstar), &w.mstar);
        assert_matrix(&format!("{what}: G*"), &to_rows(&o.gstar), &w.gstar);
        // Unique up to the scaling of N, as the derivation shows.
        assert_eq!(o.feasible_dim, 1, "{what}: feasible_dim");
    });
}

#[test]
fn fault_entry_row_fv_and_image() {
    for_each_observer(|what, ev, o, w| {
        assert_eq!(o.entry_row, w.entry_row, "{what}: entry_row");
        assert_entries_close(&format!("{what}: f_v"), &[o.fv], &[w.fv], RTOL, 0.0);
        // ΦE with E the unit column of the fault's row: that column of the expected Φ.
        let row = (0..ev.e.nrows())
            .find(|&r| ev.e[(r, o.fault)] != 0.0)
            .expect("fault column");
        let img: Vec<Vec<f64>> = w.phi.iter().map(|r| vec![r[row]]).collect();
        let got: Vec<Vec<f64>> = o.fault_image.iter().map(|x| vec![*x]).collect();
        assert_matrix(&format!("{what}: ΦE"), &got, &img);
        // Every fault enters the last chain row: no row integrates open loop.
        assert_eq!(w.entry_row + 1, w.phi.len(), "{what}: hand derivation");
    });
}

#[test]
fn nonlinear_term_statuses() {
    for_each_observer(|what, _, o, w| {
        let got: Vec<(usize, TermStatus, Vec<usize>)> = o
            .nonlinear
            .iter()
            .map(|t| (t.row, t.status, t.depends_on.clone()))
            .collect();
        assert_eq!(
            got, w.terms,
            "{what}: nonlinear terms (row, status, depends on)"
        );
        for t in &o.nonlinear {
            assert!(
                t.missing.is_empty(),
                "{what}: row {} missing {:?}",
                t.row,
                t.missing
            );
        }
    });
}

#[test]
fn reconstructions_match_the_closed_forms() {
    for_each_observer(|what, ev, o, w| {
        let states: Vec<usize> = o.reconstruction.iter().map(|r| r.state).collect();
        let want_states: Vec<usize> = w.recon.iter().map(|r| r.0).collect();
        assert_eq!(states, want_states, "{what}: reconstructed states");
        for (r, (state, alpha, beta)) in o.reconstruction.iter().zip(&w.recon) {
            let got: Vec<f64> = r.xstar.iter().chain(&r.y).copied().collect();
            let want: Vec<f64> = alpha.iter().chain(beta).copied().collect();
            assert_eq!(got.len(), want.len(), "{what}: state {state}: lengths");
            assert_entries_close(
                &format!("{what}: reconstruction of state {state}"),
                &got,
                &want,
                RTOL,
                COL_FLOOR,
            );
            // And the defining property α Φ + β C = e_s, from the expected coefficients.
            for col in 0..ev.c.ncols() {
                let mut sum = 0.0;
                let mut size = 0.0f64;
                for (i, a) in alpha.iter().enumerate() {
                    sum += a * w.phi[i][col];
                    size += (a * w.phi[i][col]).abs();
                }
                for (i, b) in beta.iter().enumerate() {
                    sum += b * ev.c[(i, col)];
                    size += (b * ev.c[(i, col)]).abs();
                }
                let unit = if col == *state { 1.0 } else { 0.0 };
                assert!(
                    (sum - unit).abs() <= 1e-12 * size.max(1.0),
                    "{what}: hand reconstruction of state {state}, column {col}: {sum}"
                );
            }
        }
    });
}

#[test]
fn eq8_holds_by_the_library_and_by_hand() {
    for_each_observer(|what, ev, o, _| {
        assert!(o.eq8.max() <= EQ8_TOL, "{what}: library eq. 8 {:?}", o.eq8);
        for (name, r) in eq8_by_hand(o, ev) {
            assert!(r <= EQ8_TOL, "{what}: eq. 8 {name} relative residual {r:e}");
        }
    });
}
