//! The servo's three least-order observers against the closed forms of section 3 (eq. 9–11),
//! written out here from the parameter values of each point, at points along the section-5
//! trajectory and at random parameter points.
//!
//! Notation: with a = c·i_g²/H, b = (k_vg + h)/H, e = c·i_g/H the link row of F (eq. 5) is
//! [−a, −b, e, 0, 0]; C picks the states a_g, a_m_dot and I (0-based 0, 3, 4).
//!
//! Hand derivation of O1 from eq. 8 (F* the 3 × 3 shift, C* = [1 0 0]); decoupling from d2
//! and d3 asks Φ columns 3 and 4 to vanish:
//!   φ1 = NC = [n1, 0, 0, n2, n3]; columns 3, 4 zero ⇒ n2 = n3 = 0, n1 = 1 (scaling).
//!   φ2 = φ1F − m1C = [0,1,0,0,0] − [m11,0,0,m12,m13]; columns 3, 4 ⇒ m12 = m13 = 0.
//!   φ3 = φ2F − m2C = −m11·[0,1,0,0,0] + [−a,−b,e,0,0] − m2C = [−a−m21, −m11−b, e, −m22, −m23];
//!        columns 3, 4 ⇒ m22 = m23 = 0.
//!   φ3F = m3C: φ3F = (−a−m21)·[0,1,0,0,0] + (−m11−b)·[−a,−b,e,0,0] + e·[0,0,0,1,0], and its
//!        columns 1 and 2 (not seen by C) must vanish: column 2 gives (−m11−b)·e = 0 ⇒
//!        m11 = −b; column 1 then gives −a − m21 = 0 ⇒ m21 = −a; what is left is e·[0,0,0,1,0],
//!        so m3 = [0, e, 0].
//! Hence Φ = [[1,0,0,0,0],[b,1,0,0,0],[0,0,e,0,0]] as printed, but M*11 = −(k_vg+h)/H (the
//! paper prints +) and M*21 = −c·i_g²/H (the paper prints −c·i_g/H): two misprints. The
//! derivation also shows that the solution is unique up to the scaling of N.
//!
//! O2 likewise (decoupled from d1, d3: Φ columns 1 and 4 zero): φ1 = [n1,0,0,n2,n3], column 4
//! ⇒ n3 = 0; φ2 = n1·[0,1,0,0,0] + n2·F_4 − m1C with F_4 = [c i_g/J, 0, −c/J, −k_vm/J, k_m/J],
//! column 1 ⇒ n1 = 0, so n2 = 1; column 4 ⇒ m13 = k_m/J; φ2F has to lie in the span of C, its
//! column 1 gives m11 = c i_g/J and its column 2 gives m12 = −k_vm/J; then φ2 = [0,0,−c/J,0,0],
//! φ2F = −c/J·[0,0,0,1,0] ⇒ m2 = [0, −c/J, 0] (as printed, unique).
//! O3 (decoupled from d1, d2: Φ columns 1 and 3 zero): φ1 = [n1,0,0,n2,n3], column 3 ⇒ n2 = 0;
//! φ1F = n1·[0,1,0,0,0] + n3·[0,0,0,−k_w/L,−R/L] in the span of C ⇒ n1 = 0, n3 = 1,
//! M* = [0, −k_w/L, −R/L], G* = ΦG = k_u/L (as printed, unique).

use crate::common::{
    abs_prod, assert_columns_close, assert_entries_close, column_relative, dynamics_residual,
    mat_rows, observers_at, row_mat, servo, shift, to_rows, trajectory_point, Lcg, ZeroColumn,
    PERTURBED,
};
use faer::Mat;
use lda_synth::synth::TermStatus;
use lda_synth::{Evaluated, Model, Observer, Point};

/// Relative tolerance of every closed-form comparison.
const RTOL: f64 = 1e-10;
/// Absolute floor, relative to the largest expected entry of the same column.
const COL_FLOOR: f64 = 1e-12;
/// Tolerance of the eq. 8 residuals, relative (column by column) to the size of the terms.
const EQ8_TOL: f64 = 1e-12;

/// Every point tested: 4 trajectory times, then 5 random parameter points at random times.
fn points(model: &Model) -> Vec<(String, Point)> {
    let mut out: Vec<(String, Point)> = [0.7, 3.3, 8.1, 13.9]
        .iter()
        .map(|&t| (format!("trajectory t = {t}"), trajectory_point(model, t)))
        .collect();
    let mut rng = Lcg(0x5eed_1234_abcd_0001);
    for i in 0..5 {
        let t = 20.0 * rng.next_f64();
        let mut p = trajectory_point(model, t);
        let mut desc = format!("random point {i} (t = {t:.3}");
        for name in PERTURBED {
            let v = p.get(name).expect(name) * rng.factor();
            p.set(name, v).expect(name);
            desc += &format!(", {name} = {v:.6}");
        }
        desc += ")";
        out.push((desc, p));
    }
    out
}

/// The paper's symbols, read from the evaluated point, with H and h written out from eq. 26.
struct Sym {
    c: f64,
    i_g: f64,
    j: f64,
    l: f64,
    r: f64,
    k_w: f64,
    k_m: f64,
    k_u: f64,
    k_vg: f64,
    k_vm: f64,
    big_h: f64,
    h: f64,
}

impl Sym {
    fn new(ev: &Evaluated) -> Sym {
        let v = |name: &str| {
            *ev.values
                .get(name)
                .unwrap_or_else(|| panic!("no value for {name}"))
        };
        let (q3, q3_dot) = (v("q3"), v("q3_dot"));
        let (l2, l3, l2s, l3s) = (v("l2"), v("l3"), v("l2s"), v("l3s"));
        let (m2, m3, m_g) = (v("m2"), v("m3"), v("m_g"));
        let big_h = v("J_n2")
            + v("J_n3")
            + m2 * l2s * l2s
            + m3 * l3s * l3s
            + (m3 + m_g) * l2 * l2
            + m_g * l3 * l3
            + 2.0 * l2 * (m3 * l3s + m_g * l3) * q3.cos();
        let h = -2.0 * l2 * (m3 * l3s + m_g * l3) * q3_dot * q3.sin();
        Sym {
            c: v("c"),
            i_g: v("i_g"),
            j: v("J"),
            l: v("L"),
            r: v("R"),
            k_w: v("k_w"),
            k_m: v("k_m"),
            k_u: v("k_u"),
            k_vg: v("k_vg"),
            k_vm: v("k_vm"),
            big_h,
            h,
        }
    }
    /// (k_vg + h)/H.
    fn b(&self) -> f64 {
        (self.k_vg + self.h) / self.big_h
    }
    /// c·i_g/H.
    fn e(&self) -> f64 {
        self.c * self.i_g / self.big_h
    }
    /// c·i_g²/H.
    fn a(&self) -> f64 {
        self.c * self.i_g * self.i_g / self.big_h
    }
}

/// The closed-form observer of one fault.
struct Expected {
    order: usize,
    phi: Vec<Vec<f64>>,
    n: Vec<f64>,
    mstar: Vec<Vec<f64>>,
    gstar: Vec<Vec<f64>>,
    entry_row: usize,
    fv: f64,
    /// Status of B rows 1 and 3 (0-based).
    status: [(usize, TermStatus); 2],
}

fn expected(s: &Sym, fault: usize) -> Expected {
    use TermStatus::{Admissible, Annihilated};
    match fault {
        0 => Expected {
            order: 3,
            phi: vec![
                vec![1.0, 0.0, 0.0, 0.0, 0.0],
                vec![s.b(), 1.0, 0.0, 0.0, 0.0],
                vec![0.0, 0.0, s.e(), 0.0, 0.0],
            ],
            n: vec![1.0, 0.0, 0.0],
            // Corrected M* (see the derivation at the top): −b and −c i_g²/H in column 1.
            mstar: vec![
                vec![-s.b(), 0.0, 0.0],
                vec![-s.a(), 0.0, 0.0],
                vec![0.0, s.e(), 0.0],
            ],
            gstar: vec![vec![0.0], vec![0.0], vec![0.0]],
            entry_row: 1,
            fv: 1.0,
            status: [(1, Admissible), (3, Annihilated)],
        },
        1 => Expected {
            order: 2,
            phi: vec![
                vec![0.0, 0.0, 0.0, 1.0, 0.0],
                vec![0.0, 0.0, -s.c / s.j, 0.0, 0.0],
            ],
            n: vec![0.0, 1.0, 0.0],
            mstar: vec![
                vec![s.c * s.i_g / s.j, -s.k_vm / s.j, s.k_m / s.j],
                vec![0.0, -s.c / s.j, 0.0],
            ],
            gstar: vec![vec![0.0], vec![0.0]],
            entry_row: 0,
            fv: 1.0,
            status: [(1, Annihilated), (3, Admissible)],
        },
        2 => Expected {
            order: 1,
            phi: vec![vec![0.0, 0.0, 0.0, 0.0, 1.0]],
            n: vec![0.0, 0.0, 1.0],
            mstar: vec![vec![0.0, -s.k_w / s.l, -s.r / s.l]],
            gstar: vec![vec![s.k_u / s.l]],
            entry_row: 0,
            fv: 1.0,
            status: [(1, Annihilated), (3, Annihilated)],
        },
        _ => unreachable!(),
    }
}

/// Compare entry by entry: |got − want| ≤ max(RTOL·|want|, COL_FLOOR·(largest |want| of the
/// column)); for an all-zero expected column the floor is taken from the whole matrix.
fn assert_matrix(what: &str, got: &[Vec<f64>], want: &[Vec<f64>]) {
    assert_columns_close(what, got, want, RTOL, COL_FLOOR, ZeroColumn::MatrixMax);
}

/// Compare a reconstruction x_s = α x* + β y with expected (α, β): each coefficient within
/// max(RTOL·|expected|, COL_FLOOR·(largest expected coefficient)).
fn assert_coefficients(
    what: &str,
    r: &lda_synth::synth::Reconstruction,
    alpha: &[f64],
    beta: &[f64],
) {
    assert_eq!(
        (r.xstar.len(), r.y.len()),
        (alpha.len(), beta.len()),
        "{what}: lengths"
    );
    let want: Vec<f64> = alpha.iter().chain(beta).copied().collect();
    let got: Vec<f64> = r.xstar.iter().chain(&r.y).copied().collect();
    assert_entries_close(what, &got, &want, RTOL, COL_FLOOR);
}

/// eq. 8 checked with this file's own products: C*Φ − NC, ΦF − F*Φ − M*C and G* − ΦG, each
/// relative, column by column, to the sum of the magnitudes of its terms.
fn assert_eq8(what: &str, o: &Observer, ev: &Evaluated) {
    let k = o.order;
    let n = ev.f.nrows();
    let fstar = shift(k);
    let cstar = Mat::from_fn(1, k, |_, j| if j == 0 { 1.0 } else { 0.0 });
    let nrow = row_mat(&o.n);
    let out = &cstar * &o.phi - &nrow * &ev.c;
    let out_size = abs_prod(&cstar, &o.phi) + abs_prod(&nrow, &ev.c);
    let dynamics = dynamics_residual(&o.phi, &ev.f, &fstar, &o.mstar, &ev.c);
    let input = &o.gstar - &o.phi * &ev.g;
    let in_size =
        abs_prod(&o.phi, &ev.g) + Mat::from_fn(k, ev.g.ncols(), |i, j| o.gstar[(i, j)].abs());
    assert_eq!((o.phi.nrows(), o.phi.ncols()), (k, n), "{what}: shape of Φ");
    for (name, r) in [
        ("C*Φ − NC", column_relative(&out, &out_size)),
        ("ΦF − F*Φ − M*C", dynamics),
        ("G* − ΦG", column_relative(&input, &in_size)),
    ] {
        assert!(
            r <= EQ8_TOL,
            "{what}: eq. 8 {name} relative residual {r:e} > {EQ8_TOL:e}"
        );
    }
}

/// Every point of `points` with its evaluation and the observers of the three faults.
fn synthesized_points() -> Vec<(String, Evaluated, Vec<Observer>)> {
    let model = servo();
    points(&model)
        .into_iter()
        .map(|(desc, p)| {
            let (ev, obs) = observers_at(&model, &p);
            (desc, ev, obs)
        })
        .collect()
}

/// Every observer of every point with its closed form: (point, fault index, observer, closed
/// form).
fn observers_with_closed_forms() -> Vec<(String, usize, Observer, Expected)> {
    let mut out = Vec::new();
    for (desc, ev, obs) in synthesized_points() {
        let s = Sym::new(&ev);
        for (i, o) in obs.into_iter().enumerate() {
            out.push((desc.clone(), i, o, expected(&s, i)));
        }
    }
    out
}

#[test]
fn orders_are_3_2_1_at_every_point() {
    for (desc, _, obs) in synthesized_points() {
        let orders: Vec<usize> = obs.iter().map(|o| o.order).collect();
        assert_eq!(orders, vec![3, 2, 1], "{desc}");
        for (i, o) in obs.iter().enumerate() {
            assert_eq!(o.fault, i, "{desc}: fault index");
        }
    }
}

#[test]
fn sanity_h_and_h_dot_agree_with_the_model_expressions() {
    // The test's own eq. 26 against the model file's named expressions H and h: a guard that
    // the closed forms below are compared at the same coefficients.
    let model = servo();
    for (desc, p) in points(&model) {
        let ev = model.evaluate(&p).unwrap();
        let s = Sym::new(&ev);
        let (mh, mh_small) = (ev.values["H"], ev.values["h"]);
        assert!(
            (mh - s.big_h).abs() <= 1e-13 * s.big_h.abs(),
            "{desc}: H {mh} vs {}",
            s.big_h
        );
        assert!(
            (mh_small - s.h).abs() <= 1e-13 * s.big_h.abs(),
            "{desc}: h {mh_small} vs {}",
            s.h
        );
    }
}

#[test]
fn matrices_match_the_closed_forms() {
    for (desc, i, o, want) in observers_with_closed_forms() {
        let what = |m: &str| format!("{desc}, O{}: {m}", i + 1);
        assert_eq!(o.order, want.order, "{}", what("order"));
        assert_matrix(&what("Φ"), &to_rows(&o.phi), &want.phi);
        assert_matrix(
            &what("F*"),
            &to_rows(&o.fstar),
            &to_rows(&shift(want.order)),
        );
        assert_matrix(
            &what("N"),
            std::slice::from_ref(&o.n),
            std::slice::from_ref(&want.n),
        );
        assert_matrix(&what("M*"), &to_rows(&o.mstar), &want.mstar);
        assert_matrix(&what("G*"), &to_rows(&o.gstar), &want.gstar);
        // Unique up to the scaling of N (shown by hand at the top of the file).
        assert_eq!(o.feasible_dim, 1, "{}", what("feasible_dim"));
    }
}

#[test]
fn fault_entry_row_and_fv() {
    for (desc, i, o, want) in observers_with_closed_forms() {
        assert_eq!(o.entry_row, want.entry_row, "{desc}, O{}: entry_row", i + 1);
        assert!(
            (o.fv - want.fv).abs() <= RTOL * want.fv.abs(),
            "{desc}, O{}: fv = {}",
            i + 1,
            o.fv
        );
        // ΦE_i is column (fault row) of the expected Φ: d1 → a_g_dot (1), d2 → a_m_dot (3),
        // d3 → I (4).
        let row = [1usize, 3, 4][i];
        let img: Vec<Vec<f64>> = want.phi.iter().map(|r| vec![r[row]]).collect();
        let got: Vec<Vec<f64>> = o.fault_image.iter().map(|x| vec![*x]).collect();
        assert_matrix(&format!("{desc}, O{}: ΦE", i + 1), &got, &img);
    }
}

#[test]
fn nonlinear_term_statuses() {
    for (desc, i, o, want) in observers_with_closed_forms() {
        // B has two nonzero rows: row 1 (a_g_dot equation) depends on a_g (M_E through
        // q2 = a_g) and a_g_dot (sign); row 3 (a_m_dot equation) on a_m_dot.
        let rows: Vec<usize> = o.nonlinear.iter().map(|t| t.row).collect();
        assert_eq!(rows, vec![1, 3], "{desc}, O{}: nonlinear rows", i + 1);
        for (row, status) in want.status {
            let t = o.nonlinear.iter().find(|t| t.row == row).unwrap();
            assert_eq!(
                t.status,
                status,
                "{desc}, O{}: status of B row {row}",
                i + 1
            );
            let deps: Vec<usize> = if row == 1 { vec![0, 1] } else { vec![3] };
            assert_eq!(
                t.depends_on,
                deps,
                "{desc}, O{}: B row {row} depends on",
                i + 1
            );
            assert!(
                t.missing.is_empty(),
                "{desc}, O{}: B row {row} missing {:?}",
                i + 1,
                t.missing
            );
        }
    }
}

#[test]
fn reconstruction_of_the_gear_speed_in_o1() {
    for (desc, ev, obs) in synthesized_points() {
        let s = Sym::new(&ev);
        // x*_2 = b·a_g + a_g_dot and y1 = a_g, so a_g_dot = x*_2 − b·y1.
        let o1 = &obs[0];
        let r = o1
            .reconstruction
            .iter()
            .find(|r| r.state == 1)
            .unwrap_or_else(|| panic!("{desc}: O1 does not reconstruct a_g_dot"));
        assert_coefficients(
            &format!("{desc}: O1 a_g_dot"),
            r,
            &[0.0, 1.0, 0.0],
            &[-s.b(), 0.0, 0.0],
        );
        // a_g (needed by M_E) is measured: a_g = y1.
        let r0 = o1
            .reconstruction
            .iter()
            .find(|r| r.state == 0)
            .expect("O1 reconstructs a_g");
        assert_coefficients(
            &format!("{desc}: O1 a_g"),
            r0,
            &[0.0, 0.0, 0.0],
            &[1.0, 0.0, 0.0],
        );
        // Whatever is reported, every reconstruction must satisfy α Φ + β C = e_s.
        for (i, o) in obs.iter().enumerate() {
            for r in &o.reconstruction {
                let a = row_mat(&r.xstar);
                let b = row_mat(&r.y);
                let got = &a * &o.phi + &b * &ev.c;
                let size = abs_prod(&a, &o.phi) + abs_prod(&b, &ev.c);
                let unit: Vec<f64> = (0..5)
                    .map(|j| if j == r.state { 1.0 } else { 0.0 })
                    .collect();
                for j in 0..5 {
                    let err = (got[(0, j)] - unit[j]).abs();
                    assert!(
                        err <= 1e-12 * size[(0, j)].max(1.0),
                        "{desc}, O{}: reconstruction of state {} column {j}: {} vs {}",
                        i + 1,
                        r.state,
                        got[(0, j)],
                        unit[j]
                    );
                }
            }
        }
        // O2 needs a_m_dot (measured, y2) for B* and its regressor; O3 needs the current I
        // (measured, y3) for its regressor -I/L, nothing for B*.
        let o2: Vec<usize> = obs[1].reconstruction.iter().map(|r| r.state).collect();
        assert_eq!(o2, vec![3], "{desc}: O2 reconstructions");
        let o3: Vec<usize> = obs[2].reconstruction.iter().map(|r| r.state).collect();
        assert_eq!(o3, vec![4], "{desc}: O3 reconstructions");
    }
}

#[test]
fn eq8_holds_by_the_library_and_by_hand() {
    for (desc, ev, obs) in synthesized_points() {
        for (i, o) in obs.iter().enumerate() {
            let what = format!("{desc}, O{}", i + 1);
            assert!(
                o.eq8.max() <= EQ8_TOL,
                "{what}: library eq. 8 residual {:?}",
                o.eq8
            );
            assert_eq8(&what, o, &ev);
        }
    }
}

#[test]
fn the_paper_printed_m_star_of_o1_violates_eq8() {
    // The paper's printed M* of O1 (M*11 = +(k_vg+h)/H, M*21 = −c i_g/H) must fail eq. 8 by
    // this file's own check, and the corrected one must pass: guards the derivation above.
    let model = servo();
    let p = trajectory_point(&model, 3.3);
    let ev = model.evaluate(&p).unwrap();
    let s = Sym::new(&ev);
    let want = expected(&s, 0);
    let phi = mat_rows(&want.phi, 5);
    let fstar = shift(3);
    let printed = mat_rows(
        &[
            vec![s.b(), 0.0, 0.0],
            vec![-s.e(), 0.0, 0.0],
            vec![0.0, s.e(), 0.0],
        ],
        3,
    );
    let corrected = mat_rows(&want.mstar, 3);
    let resid = |m: &Mat<f64>| dynamics_residual(&phi, &ev.f, &fstar, m, &ev.c);
    assert!(
        resid(&corrected) <= EQ8_TOL,
        "corrected M*: {:e}",
        resid(&corrected)
    );
    assert!(resid(&printed) > 1e-3, "printed M*: {:e}", resid(&printed));
}
