//! Residual feedback (section 4, eq. 19–27): gain placement against the paper's values,
//! the closed-loop matrix against its defining property, random round trips, and errors.
//!
//! Expected values are derived here independently: binomial expansions for the paper's
//! triple pole, the quadratic formula for the printed O2 gains, and the Faddeev–LeVerrier
//! recursion for the characteristic polynomial of the closed-loop matrix.

use faer::linalg::solvers::Solve;
use faer::Mat;
use lda_synth::design::feedback::{
    characteristic, closed_loop, feedback, fits, is_stable, open_loop_rows, place, poles,
    scheme_for, Complex64, FeedbackDesign, FeedbackError, Gains, Scheme,
};
use lda_synth::model::feedback::{parse_gains, parse_poles, FeedbackParseError, FeedbackSpec};
use lda_test_support::rng::Lcg;
use proptest::prelude::*;

fn c(re: f64, im: f64) -> Complex64 {
    Complex64::new(re, im)
}

fn real(ps: &[f64]) -> Vec<Complex64> {
    ps.iter().map(|&p| c(p, 0.0)).collect()
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(f64::MIN_POSITIVE)
}

/// Rounds to `n` significant digits, as the paper prints its gains.
fn round_sig(x: f64, n: usize) -> f64 {
    format!("{:.*e}", n - 1, x).parse().unwrap()
}

/// Characteristic polynomial det(sI − A), highest degree first (monic), by Faddeev–LeVerrier.
fn charpoly(a: &Mat<f64>) -> Vec<f64> {
    let n = a.nrows();
    let mut coeffs = vec![1.0];
    let mut m = Mat::<f64>::zeros(n, n);
    for k in 1..=n {
        let prev = *coeffs.last().unwrap();
        let mut next = a * &m;
        for i in 0..n {
            next[(i, i)] += prev;
        }
        m = next;
        let am = a * &m;
        let trace: f64 = (0..n).map(|i| am[(i, i)]).sum();
        coeffs.push(-trace / k as f64);
    }
    coeffs
}

/// Monic polynomial with the given roots, highest degree first (complex arithmetic).
fn from_roots(roots: &[Complex64]) -> Vec<f64> {
    let mut p = vec![c(1.0, 0.0)];
    for &r in roots {
        let mut next = vec![c(0.0, 0.0); p.len() + 1];
        for (i, &x) in p.iter().enumerate() {
            next[i] += x;
            next[i + 1] -= x * r;
        }
        p = next;
    }
    p.iter().map(|x| x.re).collect()
}

/// Every `want` has a distinct `got` within `tol · |want|` (nearest match).
fn assert_same_roots(got: &[Complex64], want: &[Complex64], tol: f64) {
    assert_eq!(got.len(), want.len(), "got {got:?}, want {want:?}");
    let mut used = vec![false; got.len()];
    for w in want {
        let (j, d) = got
            .iter()
            .enumerate()
            .filter(|(j, _)| !used[*j])
            .map(|(j, g)| (j, (g - w).norm()))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        assert!(
            d <= tol * w.norm(),
            "pole {w} recovered as {} (got {got:?})",
            got[j]
        );
        used[j] = true;
    }
}

fn eigenvalues(a: &Mat<f64>) -> Vec<Complex64> {
    a.eigenvalues().expect("eigenvalues converge")
}

#[test]
fn paper_o1_gains_from_triple_pole() {
    let g = place(&real(&[-90.0; 3]), 3, 2, Scheme::Integral).unwrap();
    assert_eq!(g.scheme, Scheme::Integral);
    assert_eq!(g.t.len(), 3);
    // Eq. 27: T01 = 1.372e-6, T1 = 3.704e-4, T2 = 0.033, printed to 4, 4 and 2 digits.
    assert_eq!(round_sig(g.t[0], 4), 1.372e-6);
    assert_eq!(round_sig(g.t[1], 4), 3.704e-4);
    assert_eq!(round_sig(g.t[2], 2), 0.033);
    // (1 + s/90)^3 = s³/90³ + 3s²/90² + 3s/90 + 1.
    let want = [1.0 / 729_000.0, 3.0 / 8_100.0, 3.0 / 90.0];
    for (t, w) in g.t.iter().zip(want) {
        assert!(rel(*t, w) < 1e-12, "{t} vs {w}");
    }
    assert_eq!(characteristic(&g).last(), Some(&1.0));
}

#[test]
fn paper_o1_feedback_vectors() {
    let g = place(&real(&[-90.0; 3]), 3, 2, Scheme::Integral).unwrap();
    let fb = feedback(&g, 3, 2).unwrap();
    // (s + 90)^3 = s³ + 270 s² + 24300 s + 729000: w11 = 270 r, w12 = 24300 r + 729000 z.
    let kp_want = [270.0, 24_300.0, 0.0];
    let ki_want = [0.0, 729_000.0, 0.0];
    for i in 0..3 {
        assert!((fb.kp[i] - kp_want[i]).abs() <= 1e-10 * kp_want[i].abs().max(1.0));
        assert!((fb.ki[i] - ki_want[i]).abs() <= 1e-10 * ki_want[i].abs().max(1.0));
    }
    assert_eq!(fb.integral_row, Some(1));
    // A triple pole is ill-conditioned as eigenvalues; check det(sI − A) = s (s + 90)^3.
    let p = charpoly(&closed_loop(3, &fb));
    let want = [1.0, 270.0, 24_300.0, 729_000.0, 0.0];
    for (x, w) in p.iter().zip(want) {
        assert!((x - w).abs() <= 1e-9 * w.abs().max(1.0), "{p:?}");
    }
}

#[test]
fn paper_o2_printed_gains_imply_quadratic_roots() {
    let (a, b, c0) = (2.564e-4, 0.033, 1.0);
    let disc: f64 = b * b - 4.0 * a * c0;
    assert!(disc > 0.0);
    // Cancellation-free quadratic formula.
    let q = -0.5 * (b + disc.sqrt());
    let mut want = [q / a, c0 / q];
    want.sort_by(f64::total_cmp);
    let g = Gains {
        scheme: Scheme::Integral,
        t: vec![a, b],
    };
    let got = poles(&g).unwrap();
    assert_eq!(got.len(), 2);
    for (p, w) in got.iter().zip(want) {
        assert!(rel(p.re, w) < 1e-12 && p.im == 0.0, "{p} vs {w}");
    }
    assert!((got[0].re + 79.9).abs() < 0.05 && (got[1].re + 48.8).abs() < 0.05);
    assert!(is_stable(&got));
}

#[test]
fn paper_o3_proportional_gain() {
    let g = Gains {
        scheme: Scheme::Proportional,
        t: vec![100.0],
    };
    assert_eq!(poles(&g).unwrap(), vec![c(-100.0, 0.0)]);
    // P(s) = 1 + s/T, normalised like the integral polynomial: its root is the pole −T.
    let p = characteristic(&g);
    assert_eq!(p, vec![0.01, 1.0]);
    assert_eq!(p[0] * -100.0 + p[1], 0.0);
    let placed = place(&real(&[-100.0]), 1, 1, Scheme::Proportional).unwrap();
    assert_eq!(placed, g);
    let fb = feedback(&g, 1, 1).unwrap();
    assert_eq!(
        (fb.kp, fb.ki, fb.integral_row),
        (vec![100.0], vec![0.0], None)
    );
    // One pole or gain for a first-order observer: eq. 24; two: the integral scheme, v = 1.
    assert_eq!(scheme_for(1, 1), Scheme::Proportional);
    assert_eq!(scheme_for(1, 2), Scheme::Integral);
    assert_eq!(scheme_for(2, 3), Scheme::Integral);
    assert_eq!(scheme_for(3, 3), Scheme::Integral);
    let two = place(&real(&[-10.0, -20.0]), 1, 1, scheme_for(1, 2)).unwrap();
    assert_eq!(two.t.len(), 2);
}

#[test]
fn closed_loop_eigenvalues_are_the_poles_plus_open_loop_zeros() {
    let cases: Vec<(usize, usize, Scheme, Vec<Complex64>)> = vec![
        (1, 1, Scheme::Proportional, real(&[-7.0])),
        (1, 1, Scheme::Integral, real(&[-5.0, -12.0])),
        (2, 1, Scheme::Integral, real(&[-48.0, -80.0])),
        (
            2,
            2,
            Scheme::Integral,
            vec![c(-20.0, 15.0), c(-20.0, -15.0), c(-60.0, 0.0)],
        ),
        (3, 2, Scheme::Integral, real(&[-30.0, -60.0, -90.0])),
        (
            3,
            1,
            Scheme::Integral,
            vec![c(-40.0, 30.0), c(-40.0, -30.0)],
        ),
        (
            4,
            4,
            Scheme::Integral,
            vec![
                c(-10.0, 0.0),
                c(-25.0, 20.0),
                c(-25.0, -20.0),
                c(-60.0, 5.0),
                c(-60.0, -5.0),
            ],
        ),
    ];
    for (k, v, scheme, want) in cases {
        let g = place(&want, k, v, scheme).unwrap();
        let fb = feedback(&g, k, v).unwrap();
        let a = closed_loop(k, &fb);
        let n = k + usize::from(scheme == Scheme::Integral);
        assert_eq!((a.nrows(), a.ncols()), (n, n));
        let zeros = open_loop_rows(k, &fb).len();
        assert_eq!(zeros, k - v);
        let eig = eigenvalues(&a);
        let scale = want.iter().map(|p| p.norm()).fold(0.0, f64::max);
        // Split off the open-loop zeros (a nilpotent block: accurate to ~sqrt(eps)·scale).
        let (small, rest): (Vec<_>, Vec<_>) = eig.iter().partition(|x| x.norm() < 1e-3 * scale);
        assert_eq!(small.len(), zeros, "k={k} v={v}: {eig:?}");
        assert_same_roots(&rest, &want, 1e-6);
        // And exactly through the polynomial: det(sI − A) = s^(k−v) ∏(s − p).
        let mut full = want.clone();
        full.extend(std::iter::repeat_n(c(0.0, 0.0), zeros));
        let (got, expect) = (charpoly(&a), from_roots(&full));
        for (i, (x, w)) in got.iter().zip(&expect).enumerate() {
            let size = scale.powi(i as i32);
            assert!(
                (x - w).abs() <= 1e-9 * size,
                "k={k} v={v}: {got:?} vs {expect:?}"
            );
        }
    }
}

#[test]
fn steady_state_gives_the_fault() {
    // Integral, k = v = 2: ẋ = A x + f d δ_v has the equilibrium z = f_v T_0 d (eq. 21).
    let (f, d) = (2.5, -0.7);
    let g = place(&real(&[-10.0, -20.0, -30.0]), 2, 2, Scheme::Integral).unwrap();
    let a = closed_loop(2, &feedback(&g, 2, 2).unwrap());
    let b = Mat::from_fn(3, 1, |i, _| if i == 1 { -f * d } else { 0.0 });
    let x = a.partial_piv_lu().solve(&b);
    assert!(x[(0, 0)].abs() < 1e-12, "residual must vanish");
    assert!(rel(x[(2, 0)] / (f * g.t[0]), d) < 1e-9);
    // Proportional: r = f d / T, so d = T r / f.
    let g = place(&real(&[-100.0]), 1, 1, Scheme::Proportional).unwrap();
    let a = closed_loop(1, &feedback(&g, 1, 1).unwrap());
    let r = -f * d / a[(0, 0)];
    assert!(rel(g.t[0] * r / f, d) < 1e-12);
}

/// `n` stable poles (reals and conjugate pairs), magnitudes in [1, 500], pairwise apart by
/// at least 5% of the largest magnitude.
fn random_poles(rng: &mut Lcg, n: usize, allow_complex: bool) -> Vec<Complex64> {
    loop {
        let mut ps = Vec::with_capacity(n);
        while ps.len() < n {
            let m = rng.range(1.0, 500.0);
            if allow_complex && n - ps.len() >= 2 && rng.next_f64() < 0.5 {
                let phi = rng.range(0.1, 1.4);
                ps.push(c(-m * phi.cos(), m * phi.sin()));
                ps.push(c(-m * phi.cos(), -m * phi.sin()));
            } else {
                ps.push(c(-m, 0.0));
            }
        }
        let max = ps.iter().map(|p| p.norm()).fold(0.0, f64::max);
        let apart = (0..n).all(|i| (i + 1..n).all(|j| (ps[i] - ps[j]).norm() >= 0.05 * max));
        if apart {
            return ps;
        }
    }
}

#[test]
fn random_pole_sets_round_trip() {
    let mut rng = Lcg(0x5eed_f00d);
    for k in 1..=4 {
        for v in 1..=k {
            let schemes: &[Scheme] = if k == 1 {
                &[Scheme::Integral, Scheme::Proportional]
            } else {
                &[Scheme::Integral]
            };
            for &scheme in schemes {
                for _ in 0..40 {
                    let n = if scheme == Scheme::Integral { v + 1 } else { 1 };
                    let want = random_poles(&mut rng, n, scheme == Scheme::Integral);
                    let g = place(&want, k, v, scheme).unwrap();
                    assert!(
                        g.t.iter().all(|t| *t > 0.0),
                        "stable poles give positive gains"
                    );
                    let got = poles(&g).unwrap();
                    assert_same_roots(&got, &want, 1e-9);
                    assert!(is_stable(&got));
                    let back = place(&got, k, v, scheme).unwrap();
                    for (x, w) in back.t.iter().zip(&g.t) {
                        assert!(
                            rel(*x, *w) < 1e-9,
                            "gains {:?} came back as {:?}",
                            g.t,
                            back.t
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn poles_are_sorted_and_conjugate() {
    let want = vec![c(-50.0, 20.0), c(-90.0, 0.0), c(-50.0, -20.0)];
    let got = poles(&place(&want, 3, 2, Scheme::Integral).unwrap()).unwrap();
    assert_same_roots(&got, &want, 1e-12);
    assert!(got[0].re < got[1].re && got[1].im < got[2].im);
    assert_eq!(got[1], got[2].conj());
}

#[test]
fn unstable_gains_are_reported_not_rejected() {
    // −s² + s + 1 has roots (1 ± √5)/2.
    let g = Gains {
        scheme: Scheme::Integral,
        t: vec![-1.0, 1.0],
    };
    let got = poles(&g).unwrap();
    let s5 = 5f64.sqrt();
    assert!(rel(got[0].re, (1.0 - s5) / 2.0) < 1e-12 && rel(got[1].re, (1.0 + s5) / 2.0) < 1e-12);
    assert!(!is_stable(&got));
    // s² + 1: a marginal pair ±i.
    let got = poles(&Gains {
        scheme: Scheme::Integral,
        t: vec![1.0, 0.0],
    })
    .unwrap();
    assert_same_roots(&got, &[c(0.0, -1.0), c(0.0, 1.0)], 1e-12);
    assert!(!is_stable(&got));
    let got = poles(&Gains {
        scheme: Scheme::Proportional,
        t: vec![-3.0],
    })
    .unwrap();
    assert_eq!(got, vec![c(3.0, 0.0)]);
    assert!(!is_stable(&got));
}

#[test]
fn errors_name_the_problem() {
    let e = place(&real(&[-90.0, -90.0]), 3, 2, Scheme::Integral).unwrap_err();
    assert!(
        matches!(
            e,
            FeedbackError::PoleCount {
                expected: 3,
                got: 2,
                ..
            }
        ),
        "{e:?}"
    );
    let msg = e.to_string();
    assert!(
        msg.contains("order-3 observer with the fault in row 2 needs 3 poles (v + 1"),
        "{msg}"
    );
    let e = place(&real(&[-1.0, -2.0]), 1, 1, Scheme::Proportional).unwrap_err();
    assert!(
        matches!(
            e,
            FeedbackError::PoleCount {
                expected: 1,
                got: 2,
                ..
            }
        ),
        "{e:?}"
    );

    let e = place(
        &[c(-50.0, 20.0), c(-50.0, 20.0), c(-9.0, 0.0)],
        3,
        2,
        Scheme::Integral,
    )
    .unwrap_err();
    assert!(
        matches!(e, FeedbackError::NotConjugate { pole } if pole == c(-50.0, 20.0)),
        "{e:?}"
    );
    let e = place(&[c(-50.0, 20.0)], 1, 1, Scheme::Proportional).unwrap_err();
    assert!(matches!(e, FeedbackError::NotConjugate { .. }), "{e:?}");

    let e = place(&real(&[-90.0, 5.0, -90.0]), 3, 2, Scheme::Integral).unwrap_err();
    assert!(
        matches!(e, FeedbackError::UnstablePole { pole } if pole.re == 5.0),
        "{e:?}"
    );
    assert!(e.to_string().contains("unstable"), "{e}");
    let e = place(&[c(0.0, 3.0), c(0.0, -3.0)], 1, 1, Scheme::Integral).unwrap_err();
    assert!(e.to_string().contains("marginally stable"), "{e}");

    let e = place(&real(&[-1.0]), 2, 1, Scheme::Proportional).unwrap_err();
    assert!(
        matches!(e, FeedbackError::ProportionalOrder { order: 2 }),
        "{e:?}"
    );
    let g1 = Gains {
        scheme: Scheme::Proportional,
        t: vec![100.0],
    };
    let e = feedback(&g1, 2, 1).unwrap_err();
    assert!(
        matches!(e, FeedbackError::ProportionalOrder { order: 2 }),
        "{e:?}"
    );

    for (k, v) in [(3, 0), (3, 4), (0, 1)] {
        let e = place(&real(&[-1.0, -2.0]), k, v, Scheme::Integral).unwrap_err();
        assert!(matches!(e, FeedbackError::FaultRow { .. }), "{e:?}");
    }
    let e = place(&[c(f64::NAN, 0.0), c(-1.0, 0.0)], 1, 1, Scheme::Integral).unwrap_err();
    assert!(matches!(e, FeedbackError::NonFinite { .. }), "{e:?}");

    let g = Gains {
        scheme: Scheme::Integral,
        t: vec![1.0, 2.0],
    };
    let e = feedback(&g, 3, 2).unwrap_err();
    assert!(
        matches!(
            e,
            FeedbackError::GainCount {
                expected: 3,
                got: 2,
                ..
            }
        ),
        "{e:?}"
    );
    let e = poles(&Gains {
        scheme: Scheme::Integral,
        t: vec![1.0],
    })
    .unwrap_err();
    assert!(matches!(e, FeedbackError::GainCount { .. }), "{e:?}");
    let e = poles(&Gains {
        scheme: Scheme::Proportional,
        t: vec![],
    })
    .unwrap_err();
    assert!(matches!(e, FeedbackError::GainCount { .. }), "{e:?}");
    let e = poles(&Gains {
        scheme: Scheme::Integral,
        t: vec![0.0, 1.0],
    })
    .unwrap_err();
    assert!(
        matches!(
            e,
            FeedbackError::ZeroGain {
                scheme: Scheme::Integral
            }
        ),
        "{e:?}"
    );
    let e = feedback(
        &Gains {
            scheme: Scheme::Proportional,
            t: vec![0.0],
        },
        1,
        1,
    )
    .unwrap_err();
    assert!(matches!(e, FeedbackError::ZeroGain { .. }), "{e:?}");
    let e = poles(&Gains {
        scheme: Scheme::Integral,
        t: vec![1.0, f64::INFINITY],
    })
    .unwrap_err();
    assert!(matches!(e, FeedbackError::NonFinite { .. }), "{e:?}");
}

#[test]
fn parse_errors_carry_the_item() {
    let cases = [
        ("abc", 1, "abc"),
        ("-90,,", 2, ""),
        ("1+", 1, "1+"),
        ("-90, 1+2", 2, "1+2"),
    ];
    for (s, position, item) in cases {
        let e = parse_poles(s).unwrap_err();
        let FeedbackParseError {
            position: p,
            item: i,
            ..
        } = &e;
        assert_eq!((*p, i.as_str()), (position, item), "{s}: {e}");
    }
    for s in [
        "", "  ", "-90,", "inf", "nan", "1e400", "--3i", "1++2i", "x+2i", "1+yi",
    ] {
        assert!(parse_poles(s).is_err(), "{s}");
    }
    for s in ["abc", "1,,2", "0.1i", "inf", ""] {
        assert!(parse_gains(s).is_err(), "{s}");
    }
}

#[test]
fn parse_accepts_reals_and_complex_forms() {
    assert_eq!(parse_poles("-90, -9e1,-90").unwrap(), real(&[-90.0; 3]));
    assert_eq!(
        parse_poles("-50+20i, -50-20i , -50 + 20j, -50 - 20J").unwrap(),
        vec![
            c(-50.0, 20.0),
            c(-50.0, -20.0),
            c(-50.0, 20.0),
            c(-50.0, -20.0)
        ]
    );
    assert_eq!(
        parse_poles("-3i, -i, i, +2.5e1i").unwrap(),
        vec![c(0.0, -3.0), c(0.0, -1.0), c(0.0, 1.0), c(0.0, 25.0)]
    );
    assert_eq!(
        parse_poles("-5e-3-2e+1i, 1E2+1e-2j, -4-i").unwrap(),
        vec![c(-5e-3, -20.0), c(100.0, 1e-2), c(-4.0, -1.0)]
    );
    assert_eq!(
        parse_gains(" 1.372e-6, 3.704e-4 ,0.033").unwrap(),
        vec![1.372e-6, 3.704e-4, 0.033]
    );
    // Parsed paper poles reproduce eq. 27.
    let g = place(&parse_poles("-90,-90,-90").unwrap(), 3, 2, Scheme::Integral).unwrap();
    assert_eq!(round_sig(g.t[0], 4), 1.372e-6);
}

#[test]
fn open_loop_rows_are_past_the_fault_row() {
    let fb = |k: usize, v: usize, ps: &[f64], scheme| {
        feedback(&place(&real(ps), k, v, scheme).unwrap(), k, v).unwrap()
    };
    let f = fb(3, 2, &[-90.0; 3], Scheme::Integral);
    assert_eq!(open_loop_rows(3, &f), vec![2]);
    let f = fb(2, 1, &[-48.8, -79.9], Scheme::Integral);
    assert_eq!(open_loop_rows(2, &f), vec![1]);
    let f = fb(1, 1, &[-100.0], Scheme::Proportional);
    assert_eq!(open_loop_rows(1, &f), Vec::<usize>::new());
    let f = fb(4, 1, &[-1.0, -2.0], Scheme::Integral);
    assert_eq!(open_loop_rows(4, &f), vec![1, 2, 3]);
    let f = fb(2, 2, &[-1.0, -2.0, -3.0], Scheme::Integral);
    assert_eq!(open_loop_rows(2, &f), Vec::<usize>::new());
}

#[test]
fn serializes_lowercase_scheme() {
    let g = Gains {
        scheme: Scheme::Integral,
        t: vec![1.0, 2.0],
    };
    let j = serde_json::to_value(&g).unwrap();
    assert_eq!(
        j,
        serde_json::json!({"scheme": "integral", "t": [1.0, 2.0]})
    );
    let j = serde_json::to_value(Scheme::Proportional).unwrap();
    assert_eq!(j, serde_json::json!("proportional"));
    let fb = feedback(
        &Gains {
            scheme: Scheme::Proportional,
            t: vec![4.0],
        },
        1,
        1,
    )
    .unwrap();
    let j = serde_json::to_value(&fb).unwrap();
    assert_eq!(
        j,
        serde_json::json!({"kp": [4.0], "ki": [0.0], "integral_row": null})
    );
}

/// `fits` is the count rule of section 4: v + 1 poles or gains for the integral scheme
/// (polynomial of degree v + 1, eq. 20), or the one of the proportional scheme of a
/// first-order observer (eq. 24); and exactly the counts for which a design exists (stable
/// real poles, and the gains they place).
#[test]
fn fits_is_the_count_rule_and_decides_whether_a_design_exists() {
    for k in 1..=4 {
        for v in 1..=k {
            for count in 0..=6 {
                let rule = count == v + 1 || (k == 1 && count == 1);
                assert_eq!(fits(k, v, count), rule, "k = {k}, v = {v}, {count}");
                let ps: Vec<Complex64> = (0..count).map(|i| c(-10.0 - i as f64, 0.0)).collect();
                let by_poles = FeedbackDesign::new(&FeedbackSpec::Poles(ps.clone()), k, v - 1);
                assert_eq!(by_poles.is_ok(), rule, "k = {k}, v = {v}, {count} poles");
                if let Ok(d) = by_poles {
                    let by_gains = FeedbackDesign::new(&FeedbackSpec::Gains(d.gains), k, v - 1);
                    assert!(by_gains.is_ok(), "k = {k}, v = {v}, {count} gains");
                }
            }
        }
    }
    assert!(!fits(2, 3, 4), "v past the order");
    assert!(!fits(0, 1, 2), "no observer");
}

proptest! {
    #[test]
    fn parsing_never_panics(s in "[-+0-9eEijIJ., ]{0,24}") {
        let _ = parse_poles(&s);
        let _ = parse_gains(&s);
    }

    #[test]
    fn any_gains_never_panic(
        t in prop::collection::vec(
            prop_oneof![-1e6f64..1e6, Just(0.0), Just(1e-300), Just(f64::NAN)],
            0..7,
        ),
        k in 0usize..6,
        v in 0usize..6,
    ) {
        for scheme in [Scheme::Integral, Scheme::Proportional] {
            let g = Gains { scheme, t: t.clone() };
            let _ = poles(&g);
            let _ = characteristic(&g);
            if let Ok(fb) = feedback(&g, k, v) {
                let _ = closed_loop(k, &fb);
                let _ = open_loop_rows(k, &fb);
            }
        }
    }

    #[test]
    fn any_poles_never_panic(
        ps in prop::collection::vec((-1e3f64..1e3, -1e3f64..1e3), 0..6),
        k in 0usize..6,
        v in 0usize..6,
    ) {
        let ps: Vec<Complex64> = ps.into_iter().map(|(a, b)| c(a, b)).collect();
        for scheme in [Scheme::Integral, Scheme::Proportional] {
            let _ = place(&ps, k, v, scheme);
        }
    }
}
