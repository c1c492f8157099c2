//! Closed forms against the paper and against the numeric synthesis.
//!
//! - The servo's Φ, F*, M*, N, G* print exactly as the paper prints them, except the two
//!   misprinted entries of M* in O1, whose derived forms are checked against a hand derivation.
//! - At 100 random points, for the servo and for random models with rational entries, the
//!   closed forms evaluated at the point agree with the numeric synthesis at that point.
//! - Every closed form prints to text that parses back to the same function.

use crate::common::{servo, trajectory_point, Lcg, PERTURBED};
use lda_synth::lang::expr::Expr;
use lda_synth::symbolic::ratfun::RatFun;
use lda_synth::synth::closed::ClosedForm;
use lda_synth::synth::closed_forms;
use lda_synth::synth::SymSystem;
use lda_synth::{synthesize, Model, Observer, Point, Tolerances};

/// Relative agreement of closed forms and numeric synthesis.
const RTOL: f64 = 1e-10;

fn forms(model: &Model) -> (SymSystem, Vec<Option<ClosedForm>>) {
    let mut sys = SymSystem::of(model).expect("closed forms of the model entries");
    let f = closed_forms(model, &mut sys, &Tolerances::default())
        .into_iter()
        .map(Result::ok)
        .collect();
    (sys, f)
}

fn show(sys: &SymSystem, m: &[Vec<RatFun>]) -> Vec<Vec<String>> {
    m.iter()
        .map(|r| r.iter().map(|x| sys.atoms.show(x)).collect())
        .collect()
}

fn strings(rows: &[&[&str]]) -> Vec<Vec<String>> {
    rows.iter()
        .map(|r| r.iter().map(|s| s.to_string()).collect())
        .collect()
}

#[test]
fn servo_closed_forms_read_as_the_paper_prints_them() {
    let model = servo();
    let (sys, f) = forms(&model);
    let o1 = f[0].as_ref().expect("O1 has a closed form");
    let o2 = f[1].as_ref().expect("O2 has a closed form");
    let o3 = f[2].as_ref().expect("O3 has a closed form");
    // Eq. 9 (O1), as printed, but for the two misprints in M* (column 1, rows 1 and 2).
    assert_eq!(
        show(&sys, &o1.phi),
        strings(&[
            &["1", "0", "0", "0", "0"],
            &["(k_vg + h)/H", "1", "0", "0", "0"],
            &["0", "0", "c*i_g/H", "0", "0"]
        ])
    );
    assert_eq!(
        show(&sys, std::slice::from_ref(&o1.n)),
        strings(&[&["1", "0", "0"]])
    );
    assert_eq!(
        show(&sys, &o1.fstar),
        strings(&[&["0", "1", "0"], &["0", "0", "1"], &["0", "0", "0"]])
    );
    assert_eq!(show(&sys, &o1.gstar), strings(&[&["0"], &["0"], &["0"]]));
    // By hand from eq. 8 and F of eq. 5: m1 = φ1F − φ2 restricted to y1 gives −(k_vg + h)/H,
    // m2 = φ2F − φ3 gives −c·i_g²/H; m3 = φ3F gives c·i_g/H on y2 (the paper's entry).
    assert_eq!(
        show(&sys, &o1.mstar),
        strings(&[
            &["-(k_vg + h)/H", "0", "0"],
            &["-c*i_g^2/H", "0", "0"],
            &["0", "c*i_g/H", "0"]
        ])
    );
    // Eq. 10 (O2) and eq. 11 (O3), exactly as printed.
    assert_eq!(
        show(&sys, &o2.phi),
        strings(&[&["0", "0", "0", "1", "0"], &["0", "0", "-c/J", "0", "0"]])
    );
    assert_eq!(
        show(&sys, &o2.mstar),
        strings(&[&["c*i_g/J", "-k_vm/J", "k_m/J"], &["0", "-c/J", "0"]])
    );
    assert_eq!(
        show(&sys, std::slice::from_ref(&o2.n)),
        strings(&[&["0", "1", "0"]])
    );
    assert_eq!(show(&sys, &o2.gstar), strings(&[&["0"], &["0"]]));
    assert_eq!(show(&sys, &o3.phi), strings(&[&["0", "0", "0", "0", "1"]]));
    assert_eq!(show(&sys, &o3.mstar), strings(&[&["0", "-k_w/L", "-R/L"]]));
    assert_eq!(show(&sys, &o3.gstar), strings(&[&["k_u/L"]]));
    assert_eq!(show(&sys, &o3.fstar), strings(&[&["0"]]));
}

#[test]
fn servo_bstar_has_the_gear_speed_reconstructed_from_the_observer() {
    let model = servo();
    let (_, f) = forms(&model);
    let o1 = f[0].as_ref().expect("O1");
    // a_g_dot = x*_2 − ((k_vg + h)/H)·y1, and y1 = a_g is an output (so it keeps its name).
    assert_eq!(o1.reconstruction.len(), 1);
    let rec = o1.reconstruction[0].1.to_string();
    let point = model.default_point();
    let ev = model.evaluate(&point).expect("point");
    let a = (ev.values["k_vg"] + ev.values["h"]) / ev.values["H"];
    let (xs2, y1) = (0.37, -1.3);
    let parsed = Expr::parse(&rec).expect("reconstruction parses");
    let got = parsed
        .eval(&|n| match n {
            "xs2" => Some(xs2),
            "a_g" => Some(y1),
            other => ev.values.get(other).copied(),
        })
        .expect("names resolve");
    assert!((got - (xs2 - a * y1)).abs() < 1e-12, "{rec} = {got}");
    let b = o1.bstar[1].to_string();
    assert!(
        b.contains("sign(") && b.contains("xs2") && !b.contains("a_g_dot"),
        "{b}"
    );
    assert_eq!(o1.bstar[0].to_string(), "0");
}

fn values(sys: &SymSystem, point_values: &indexmap::IndexMap<String, f64>) -> Vec<f64> {
    sys.atoms.values(&|n| point_values.get(n).copied())
}

/// |a − b| ≤ RTOL · max(|a|, |b|, floor): floor is the largest entry of the column.
fn close(a: f64, b: f64, floor: f64) -> bool {
    (a - b).abs() <= RTOL * a.abs().max(b.abs()).max(floor)
}

fn assert_matrix(what: &str, sym: &[Vec<RatFun>], num: &faer::Mat<f64>, vals: &[f64]) {
    for j in 0..num.ncols() {
        let floor = (0..num.nrows())
            .map(|i| num[(i, j)].abs())
            .fold(0.0, f64::max);
        for i in 0..num.nrows() {
            let s = sym[i][j].eval(vals);
            assert!(
                close(s, num[(i, j)], floor),
                "{what}[{i}][{j}]: closed form {s}, numeric {}",
                num[(i, j)]
            );
        }
    }
}

/// Compare one closed form with the numeric observer at the same point.
fn agree(cf: &ClosedForm, obs: &Observer, vals: &[f64]) {
    assert_eq!(cf.order, obs.order);
    let n = faer::Mat::from_fn(1, obs.n.len(), |_, j| obs.n[j]);
    assert_matrix("N", std::slice::from_ref(&cf.n), &n, vals);
    assert_matrix("Phi", &cf.phi, &obs.phi, vals);
    assert_matrix("Mstar", &cf.mstar, &obs.mstar, vals);
    assert_matrix("Gstar", &cf.gstar, &obs.gstar, vals);
}

#[test]
fn servo_closed_forms_agree_with_numeric_synthesis_at_100_random_points() {
    let model = servo();
    let (sys, f) = forms(&model);
    let mut rng = Lcg(7);
    for _ in 0..100 {
        let mut point = trajectory_point(&model, 30.0 * rng.next_f64());
        for name in PERTURBED {
            let v = point.get(name).expect("parameter");
            point.set(name, v * rng.factor()).expect("finite");
        }
        let ev = model.evaluate(&point).expect("point evaluates");
        let vals = values(&sys, &ev.values);
        for (i, cf) in f.iter().enumerate() {
            let cf = cf.as_ref().expect("closed form");
            let obs = synthesize(&model, &ev, i, &Tolerances::default()).expect("numeric observer");
            agree(cf, &obs, &vals);
        }
    }
}

/// A random sparse model with rational entries (products and sums of parameters over
/// products of parameters, as in actuator models): n states, the first p measured, 2 or 3 faults.
fn random_model(rng: &mut Lcg) -> String {
    let n = 3 + rng.index(3);
    let p = 2 + rng.index(2);
    let nparams = 6;
    let params: Vec<String> = (1..=nparams)
        .map(|i| format!("\"p{i}\": {{\"value\": {:.3}}}", 0.5 + 1.5 * rng.next_f64()))
        .collect();
    let pick = |rng: &mut Lcg| format!("p{}", 1 + rng.index(nparams));
    let entry = |rng: &mut Lcg| -> String {
        if rng.next_f64() < 0.6 {
            return "0".into();
        }
        let (a, b, c) = (pick(rng), pick(rng), pick(rng));
        match rng.index(6) {
            0 => "1".into(),
            1 => format!("-{a}"),
            2 => format!("{a}*{b}"),
            3 => format!("-{a}/{b}"),
            4 => format!("{a}*{b}/{c}"),
            _ => format!("-({a} + 2*{b})/{c}"),
        }
    };
    let f: Vec<String> = (0..n)
        .map(|_| {
            format!(
                "[{}]",
                (0..n)
                    .map(|_| format!("\"{}\"", entry(rng)))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        })
        .collect();
    let states: Vec<String> = (1..=n).map(|i| format!("{{\"name\": \"x{i}\"}}")).collect();
    let outputs: Vec<String> = (1..=p).map(|i| format!("\"x{i}\"")).collect();
    let faults: Vec<String> = (0..2 + rng.index(2))
        .map(|j| format!("{{\"name\": \"d{j}\", \"enters\": \"x{}\", \"size\": \"s{j}\", \"regressor\": \"1\"}}", 1 + rng.index(n)))
        .collect();
    format!(
        "{{\"name\": \"random\", \"states\": [{}], \"outputs\": [{}], \"parameters\": {{{}}}, \"F\": [{}], \"faults\": [{}]}}",
        states.join(", "),
        outputs.join(", "),
        params.join(", "),
        f.join(", "),
        faults.join(", ")
    )
}

#[test]
fn random_rational_models_agree_with_numeric_synthesis_at_100_random_points() {
    let mut rng = Lcg(2024);
    let mut compared = 0;
    for _ in 0..25 {
        let text = random_model(&mut rng);
        let model =
            Model::from_json_str(&text, "random.json").unwrap_or_else(|e| panic!("{e}\n{text}"));
        let (sys, f) = forms(&model);
        for (i, cf) in f.iter().enumerate() {
            let Some(cf) = cf else { continue };
            for _ in 0..100 {
                let point = random_parameters(&model, &mut rng);
                let Ok(ev) = model.evaluate(&point) else {
                    continue;
                };
                let Ok(obs) = synthesize(&model, &ev, i, &Tolerances::default()) else {
                    continue;
                };
                if obs.order != cf.order || obs.feasible_dim != 1 {
                    continue;
                }
                agree(cf, &obs, &values(&sys, &ev.values));
                compared += 1;
            }
        }
    }
    assert!(
        compared >= 1000,
        "only {compared} comparisons: the random models rarely have observers"
    );
}

fn random_parameters(model: &Model, rng: &mut Lcg) -> Point {
    let mut point = model.default_point();
    for q in &model.parameters {
        point
            .set(&q.name, 0.5 + 1.5 * rng.next_f64())
            .expect("finite");
    }
    point
}

#[test]
fn closed_forms_print_and_parse_back_to_the_same_function() {
    let mut rng = Lcg(99);
    let mut models = vec![servo()];
    for _ in 0..10 {
        let text = random_model(&mut rng);
        models.push(Model::from_json_str(&text, "random.json").expect("model"));
    }
    let mut checked = 0;
    for model in &models {
        let (sys, f) = forms(model);
        for cf in f.iter().flatten() {
            for m in [&cf.phi, &cf.mstar, &cf.gstar, &vec![cf.n.clone()]] {
                for x in m.iter().flatten() {
                    let text = sys.atoms.show(x);
                    let e = Expr::parse(&text).unwrap_or_else(|err| panic!("{text}: {err}"));
                    for _ in 0..5 {
                        let vals: Vec<f64> = sys
                            .atoms
                            .names()
                            .iter()
                            .map(|_| 0.5 + rng.next_f64())
                            .collect();
                        let lookup = |n: &str| {
                            sys.atoms
                                .names()
                                .iter()
                                .position(|a| a == n)
                                .map(|i| vals[i])
                        };
                        let got = e.eval(&lookup).expect("names resolve");
                        let want = x.eval(&vals);
                        assert!(
                            (got - want).abs() <= 1e-12 * want.abs().max(1.0),
                            "{text}: {got} vs {want}"
                        );
                    }
                    checked += 1;
                }
            }
        }
    }
    assert!(checked > 50);
}
