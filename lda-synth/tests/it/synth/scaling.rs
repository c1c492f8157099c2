//! State-scaling invariance of the synthesis.
//!
//! The servo model is rewritten in scaled states x̃ = D x (D = diag(d), each d_i = 10^±3 or 1):
//! F̃ = D F D⁻¹, G̃ = D G, C̃ = C D⁻¹, Ẽ = D E, B̃ = D B. The rewritten model file keeps every
//! parameter, signal and named expression of the original; the original state names become
//! named expressions of the scaled states (`a_g = a_g_s/(1e3)`), so that B, M_E and the fault
//! regressors keep their meaning. The observers of the same physical system must then be the
//! same observers in other coordinates: x* = Φx = (ΦD⁻¹)x̃, so Φ̃ = ΦD⁻¹, while N, M*, G*, F*,
//! the order, the entry row, f_v (Φ̃Ẽ = ΦE) and the status of every nonlinear term are
//! unchanged; a reconstruction x_s = αx* + βy becomes x̃_s = d_s·α x* + d_s·β y.

use crate::common::{
    assert_columns_close, assert_entries_close, observers_at, row_mat, servo, servo_path,
    set_trajectory, to_rows, Lcg, ZeroColumn, PERTURBED,
};
use faer::Mat;
use lda_synth::{Model, Point};
use serde_json::{json, Map, Value};

/// Relative tolerance of the comparisons between the two coordinate systems.
const RTOL: f64 = 1e-9;

/// `scale * entry` as a model-file entry (a number stays a number).
fn scaled_entry(entry: &Value, scale: f64) -> Value {
    match entry {
        Value::Number(n) => {
            let v = n.as_f64().expect("numeric entry");
            if v == 0.0 {
                json!(0)
            } else {
                json!(scale * v)
            }
        }
        Value::String(s) => {
            if scale == 1.0 {
                json!(s)
            } else {
                json!(format!("{scale:e}*({s})"))
            }
        }
        other => panic!("unexpected entry {other}"),
    }
}

/// The matrix `m` (an array of rows) with entry (i, j) scaled by `factor(i, j)`.
fn scaled_matrix(m: &Value, factor: impl Fn(usize, usize) -> f64) -> Value {
    let rows = m.as_array().unwrap().iter().enumerate().map(|(i, row)| {
        Value::Array(
            row.as_array()
                .unwrap()
                .iter()
                .enumerate()
                .map(|(j, e)| scaled_entry(e, factor(i, j)))
                .collect(),
        )
    });
    Value::Array(rows.collect())
}

/// The servo model file rewritten in the states x̃ = D x.
fn scaled_model_text(d: &[f64; 5]) -> String {
    let text = std::fs::read_to_string(servo_path()).expect("servo.json readable");
    let orig: Value = serde_json::from_str(&text).expect("servo.json is JSON");
    let o = orig.as_object().unwrap();
    let mut m: Map<String, Value> = o.clone();
    let states = o["states"].as_array().unwrap();
    let names: Vec<String> = states
        .iter()
        .map(|s| s["name"].as_str().unwrap().to_string())
        .collect();
    assert_eq!(names.len(), 5);

    // States: renamed, values scaled.
    let new_states: Vec<Value> = states
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let mut s = s.as_object().unwrap().clone();
            s.insert("name".into(), json!(format!("{}_s", names[i])));
            let v = s.get("value").and_then(Value::as_f64).unwrap_or(0.0);
            s.insert("value".into(), json!(d[i] * v));
            Value::Object(s)
        })
        .collect();
    m.insert("states".into(), Value::Array(new_states));

    // The original state names as expressions of the scaled states, then the original ones.
    let mut exprs = Map::new();
    for (i, name) in names.iter().enumerate() {
        exprs.insert(
            name.clone(),
            json!({ "expr": format!("{name}_s/({:e})", d[i]) }),
        );
    }
    for (k, v) in o["expressions"].as_object().unwrap() {
        exprs.insert(k.clone(), v.clone());
    }
    m.insert("expressions".into(), Value::Object(exprs));

    // Outputs y = C D⁻¹ x̃ under free names.
    let outputs = o["outputs"].as_array().unwrap();
    let c: Vec<Value> = outputs
        .iter()
        .map(|out| {
            let j = names
                .iter()
                .position(|n| n == out.as_str().unwrap())
                .unwrap();
            Value::Array(
                (0..5)
                    .map(|col| json!(if col == j { 1.0 / d[j] } else { 0.0 }))
                    .collect(),
            )
        })
        .collect();
    m.insert("outputs".into(), json!(["y1", "y2", "y3"]));
    m.insert("C".into(), Value::Array(c));

    // F̃_ij = d_i/d_j · F_ij, G̃_i = d_i · G_i, B̃_i = d_i · B_i.
    m.insert("F".into(), scaled_matrix(&o["F"], |i, j| d[i] / d[j]));
    m.insert("G".into(), scaled_matrix(&o["G"], |i, _| d[i]));
    let b: Vec<Value> = o["B"]
        .as_array()
        .unwrap()
        .iter()
        .enumerate()
        .map(|(i, e)| scaled_entry(e, d[i]))
        .collect();
    m.insert("B".into(), Value::Array(b));

    // Faults: the column D e_r in numbers.
    let faults: Vec<Value> = o["faults"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| {
            let mut f = f.as_object().unwrap().clone();
            let enters = f.remove("enters").expect("servo faults use `enters`");
            let r = names
                .iter()
                .position(|n| n == enters.as_str().unwrap())
                .unwrap();
            let col: Vec<Value> = (0..5)
                .map(|i| json!(if i == r { d[i] } else { 0.0 }))
                .collect();
            f.insert("column".into(), Value::Array(col));
            Value::Object(f)
        })
        .collect();
    m.insert("faults".into(), Value::Array(faults));
    m.insert("name".into(), json!("servo-scaled"));
    serde_json::to_string_pretty(&Value::Object(m)).unwrap()
}

fn scale_vectors() -> Vec<[f64; 5]> {
    let mut out = vec![
        [1e-3, 1e3, 1.0, 1e3, 1e-3],
        [1e3, 1e-3, 1e3, 1e-3, 1e3],
        [1e3; 5],
        [1e-3; 5],
        [1e-3, 1e-3, 1e3, 1e3, 1e-3],
    ];
    let mut rng = Lcg(0xd1a6_0000_5ca1_e001);
    for _ in 0..3 {
        let mut d = [0.0; 5];
        for x in d.iter_mut() {
            *x = if rng.next_f64() < 0.5 { 1e-3 } else { 1e3 };
        }
        out.push(d);
    }
    out
}

/// Operating points: (time, parameter overrides).
fn cases() -> Vec<(f64, Vec<(&'static str, f64)>)> {
    let base = servo();
    let p0 = base.default_point();
    let mut rng = Lcg(0x0bad_cafe_0000_0007);
    let mut out = vec![(3.3, Vec::new()), (13.9, Vec::new())];
    for _ in 0..2 {
        let t = 20.0 * rng.next_f64();
        let params = PERTURBED
            .iter()
            .map(|&n| (n, p0.get(n).unwrap() * rng.factor()))
            .collect();
        out.push((t, params));
    }
    out
}

/// |got − want| ≤ max(RTOL·|want|, RTOL·(largest |want| of its column)); an all-zero
/// expected column must be exactly zero (the zero decisions decide the term statuses).
fn assert_close(what: &str, got: &Mat<f64>, want: &Mat<f64>) {
    assert_eq!(
        (got.nrows(), got.ncols()),
        (want.nrows(), want.ncols()),
        "{what}: shape"
    );
    assert_columns_close(
        what,
        &to_rows(got),
        &to_rows(want),
        RTOL,
        RTOL,
        ZeroColumn::Exact,
    );
}

/// The diagonal matrix with `d` on its diagonal.
fn diag(d: [f64; 5]) -> Mat<f64> {
    Mat::from_fn(5, 5, |i, j| if i == j { d[i] } else { 0.0 })
}

/// The servo model rewritten in the states x̃ = D x.
fn scaled_model(d: &[f64; 5]) -> Model {
    Model::from_json_str(&scaled_model_text(d), "servo-scaled.json").expect("scaled model valid")
}

/// The trajectory point at time t with `params` in the original model and in the scaled one.
fn point_pair(
    base: &Model,
    scaled: &Model,
    t: f64,
    d: &[f64; 5],
    params: &[(&str, f64)],
) -> (Point, Point) {
    let mut p = base.default_point();
    set_trajectory(&mut p, t, "", &[1.0; 5], params);
    let mut ps = scaled.default_point();
    set_trajectory(&mut ps, t, "_s", d, params);
    (p, ps)
}

#[test]
fn the_scaled_model_evaluates_to_d_f_dinv() {
    // Guard of the rewrite itself: F̃ = D F D⁻¹, G̃ = D G, C̃ = C D⁻¹, Ẽ = D E computed here
    // from the original evaluated matrices.
    let base = servo();
    for d in scale_vectors() {
        let scaled = scaled_model(&d);
        for (t, params) in cases() {
            let (p, ps) = point_pair(&base, &scaled, t, &d, &params);
            let ev = base.evaluate(&p).unwrap();
            let evs = scaled.evaluate(&ps).unwrap();
            let dm = diag(d);
            let dinv = diag(d.map(|x| 1.0 / x));
            let tag = format!("d = {d:?}, t = {t}");
            assert_close(&format!("{tag}: F̃"), &evs.f, &(&(&dm * &ev.f) * &dinv));
            assert_close(&format!("{tag}: G̃"), &evs.g, &(&dm * &ev.g));
            assert_close(&format!("{tag}: C̃"), &evs.c, &(&ev.c * &dinv));
            assert_close(&format!("{tag}: Ẽ"), &evs.e, &(&dm * &ev.e));
            // The scaled model knows the same physics: H and M_E agree.
            for name in ["H", "h", "M_E"] {
                let (a, b) = (ev.values[name], evs.values[name]);
                assert!(
                    (a - b).abs() <= 1e-12 * a.abs().max(1.0),
                    "{tag}: {name} {a} vs {b}"
                );
            }
        }
    }
}

#[test]
fn observers_are_invariant_under_state_scaling() {
    let base = servo();
    for d in scale_vectors() {
        let scaled = scaled_model(&d);
        let dinv = diag(d.map(|x| 1.0 / x));
        for (t, params) in cases() {
            let (p, ps) = point_pair(&base, &scaled, t, &d, &params);
            let (_, obs) = observers_at(&base, &p);
            let (_, sobs) = observers_at(&scaled, &ps);
            for (i, (o, s)) in obs.iter().zip(&sobs).enumerate() {
                let tag = format!("d = {d:?}, t = {t}, params {params:?}, O{}", i + 1);
                assert_eq!(s.order, o.order, "{tag}: order");
                assert_eq!(s.entry_row, o.entry_row, "{tag}: entry_row");
                assert!(
                    (s.fv - o.fv).abs() <= RTOL * o.fv.abs(),
                    "{tag}: fv {} vs {}",
                    s.fv,
                    o.fv
                );
                assert_close(&format!("{tag}: N"), &row_mat(&s.n), &row_mat(&o.n));
                assert_close(&format!("{tag}: Φ̃ = ΦD⁻¹"), &s.phi, &(&o.phi * &dinv));
                assert_close(&format!("{tag}: M*"), &s.mstar, &o.mstar);
                assert_close(&format!("{tag}: G*"), &s.gstar, &o.gstar);
                assert_close(&format!("{tag}: F*"), &s.fstar, &o.fstar);
                assert_close(
                    &format!("{tag}: ΦE"),
                    &row_mat(&s.fault_image),
                    &row_mat(&o.fault_image),
                );
                assert!(s.eq8.max() <= 1e-9, "{tag}: eq. 8 residual {:?}", s.eq8);
                assert_eq!(
                    s.nonlinear.len(),
                    o.nonlinear.len(),
                    "{tag}: nonlinear terms"
                );
                for (ts, to) in s.nonlinear.iter().zip(&o.nonlinear) {
                    assert_eq!(
                        (ts.row, ts.status, &ts.depends_on),
                        (to.row, to.status, &to.depends_on),
                        "{tag}: term"
                    );
                }
                let rs: Vec<usize> = s.reconstruction.iter().map(|r| r.state).collect();
                let ro: Vec<usize> = o.reconstruction.iter().map(|r| r.state).collect();
                assert_eq!(rs, ro, "{tag}: reconstructed states");
                for (a, b) in s.reconstruction.iter().zip(&o.reconstruction) {
                    let k = d[b.state];
                    let want: Vec<f64> = b.xstar.iter().chain(&b.y).map(|c| k * c).collect();
                    let got: Vec<f64> = a.xstar.iter().chain(&a.y).copied().collect();
                    assert_entries_close(
                        &format!("{tag}: reconstruction of state {}", b.state),
                        &got,
                        &want,
                        RTOL,
                        RTOL,
                    );
                }
            }
        }
    }
}
