//! Unit tests of reading, validating and evaluating model files, on the servo model and
//! changes of it.

use super::{suggestion, Model, MAX_WRITTEN_OUT};
use crate::input::error::{InputError, InputErrorKind as K};
use crate::input::InputLimits;
use crate::lang::expr::{Expr, MAX_DEPTH};
use std::path::Path;

fn servo() -> Model {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/servo.json");
    match Model::from_file(&path) {
        Ok(m) => m,
        Err(e) => panic!("servo model: {e}"),
    }
}

/// The servo model changed by `change`, validated.
fn changed(change: impl FnOnce(&mut serde_json::Value)) -> Result<Model, InputError> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/servo.json");
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{e}"));
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{e}"));
    change(&mut v);
    Model::from_json_str(&v.to_string(), "m.json")
}

/// The error of the servo model changed by `change`: (path, kind).
fn refused(change: impl FnOnce(&mut serde_json::Value)) -> (Option<String>, K) {
    match changed(change) {
        Ok(_) => panic!("accepted"),
        Err(e) => (e.location.path.clone(), e.kind),
    }
}

#[test]
fn the_size_limit_can_be_raised_by_the_caller() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/servo.json");
    let small = InputLimits { max_bytes: 1000 };
    let e = Model::from_file_with(&path, small)
        .err()
        .unwrap_or_else(|| panic!("read"));
    assert!(matches!(e.kind, K::TooLarge { limit: 1000, .. }), "{e}");
    let large = InputLimits { max_bytes: 1 << 30 };
    assert!(Model::from_file_with(&path, large).is_ok());
}

#[test]
fn an_output_named_twice_is_refused() {
    let (path, kind) = refused(|m| m["outputs"] = serde_json::json!(["a_g", "I", "a_g"]));
    assert_eq!(path.as_deref(), Some("$.outputs[2]"));
    assert_eq!(kind, K::Duplicate("a_g".into()));
    // With C, outputs are free names, still one each.
    let (path, _) = refused(|m| {
        m["outputs"] = serde_json::json!(["y", "y"]);
        m["C"] = serde_json::json!([[1, 0, 0, 0, 0], [0, 0, 0, 0, 1]]);
    });
    assert_eq!(path.as_deref(), Some("$.outputs[1]"));
}

#[test]
fn a_regressor_identically_zero_is_refused() {
    for (i, r) in [
        (0, "0"),
        (1, "a_m_dot - a_m_dot"),
        (2, "0*I/L"),
        (0, "sign(a_g_dot)*Z"),
    ] {
        let (path, kind) = refused(|m| {
            m["expressions"]["Z"] = serde_json::json!({ "expr": "H - H" });
            m["faults"][i]["regressor"] = serde_json::json!(r);
        });
        assert_eq!(path, Some(format!("$.faults[{i}].regressor")), "{r}");
        assert_eq!(kind, K::ZeroRegressor(format!("`{r}`")), "{r}");
    }
    // Zero at the operating point is not zero identically.
    assert!(changed(|m| m["faults"][0]["regressor"] = serde_json::json!("a_g - q2")).is_ok());
}

#[test]
fn a_cycle_of_signal_derivatives_is_refused_and_named() {
    let (path, kind) = refused(|m| m["signals"]["q3_ddot"]["derivative"] = serde_json::json!("q3"));
    assert_eq!(path.as_deref(), Some("$.signals.q3.derivative"));
    assert_eq!(
        kind,
        K::DerivativeCycle("q3 → q3_dot → q3_ddot → q3".into())
    );
    let (_, kind) = refused(|m| m["signals"]["q1_dot"]["derivative"] = serde_json::json!("q1"));
    assert_eq!(kind, K::DerivativeCycle("q1 → q1_dot → q1".into()));
    // A chain that ends is fine.
    let m = changed(|m| m["signals"]["q1_dot"]["derivative"] = serde_json::json!("q3"));
    assert!(m.is_ok());
}

/// Named expressions `e1 … en`, `e1` = `first`, `ek` = `step` with `{}` for `e(k-1)`.
fn chain(n: usize, first: &str, step: &str, reversed: bool) -> serde_json::Value {
    let mut items: Vec<(String, serde_json::Value)> = (1..=n)
        .map(|k| {
            let expr = if k == 1 {
                first.to_string()
            } else {
                step.replace("{}", &format!("e{}", k - 1))
            };
            (format!("e{k}"), serde_json::json!({ "expr": expr }))
        })
        .collect();
    if reversed {
        items.reverse();
    }
    serde_json::Value::Object(items.into_iter().collect())
}

#[test]
fn named_expressions_are_ordered_in_file_order_where_free() {
    let m = changed(|m| {
        m["expressions"] = chain(200, "q1", "2*{}", true);
        m["expressions"]["H"] = serde_json::json!({ "expr": "1 + q3" });
        m["expressions"]["h"] = serde_json::json!({ "expr": "q3_dot" });
        m["expressions"]["M_E"] = serde_json::json!({ "expr": "e200*a_g" });
    });
    let m = m.unwrap_or_else(|e| panic!("{e}"));
    let names: Vec<&str> = m.expressions.iter().map(|e| e.name.as_str()).collect();
    assert_eq!(&names[..3], ["e1", "e2", "e3"]);
    assert_eq!(&names[199..], ["e200", "H", "h", "M_E"]);
}

#[test]
fn a_cycle_of_named_expressions_is_named_by_its_members() {
    let (path, kind) = refused(|m| {
        m["expressions"] = chain(50, "e50 + q1", "{}", false);
        m["expressions"]["H"] = serde_json::json!({ "expr": "1 + q3" });
        m["expressions"]["h"] = serde_json::json!({ "expr": "q3_dot" });
        m["expressions"]["M_E"] = serde_json::json!({ "expr": "a_g + e7" });
    });
    assert_eq!(path.as_deref(), Some("$.expressions.e1"));
    let K::Cycle(cycle) = kind else {
        panic!("not a cycle: {kind}")
    };
    // e1 uses e50, which uses e49, …, e2 uses e1; H, h and M_E are not part of it.
    let want: Vec<String> = std::iter::once(1)
        .chain((2..=50).rev())
        .chain([1])
        .map(|k| format!("e{k}"))
        .collect();
    assert_eq!(cycle, want.join(" → "));
}

#[test]
fn named_expressions_nest_at_most_max_depth_levels() {
    let model = |n: usize, step: &str| {
        changed(|m| {
            m["expressions"] = chain(n, "q3", step, false);
            m["expressions"]["H"] = serde_json::json!({ "expr": "5 + q3" });
            m["expressions"]["h"] = serde_json::json!({ "expr": "q3_dot" });
            m["expressions"]["M_E"] = serde_json::json!({ "expr": "a_g" });
        })
    };
    // e1 = q3 is 1 deep, each use one more: e1000 is 1000 deep, e1001 too deep.
    assert!(model(MAX_DEPTH, "{}").is_ok());
    let e = model(MAX_DEPTH + 1, "{}")
        .err()
        .unwrap_or_else(|| panic!("accepted"));
    assert_eq!(e.location.path.as_deref(), Some("$.expressions.e1001.expr"));
    assert_eq!(
        e.kind,
        K::NestingTooDeep {
            found: 1001,
            limit: MAX_DEPTH
        }
    );
    // Each using the previous one twice: e_k has 2^k - 1 nodes written out, e14 16383.
    let e = model(20, "{}*{}")
        .err()
        .unwrap_or_else(|| panic!("accepted"));
    assert!(
        matches!(
            e.kind,
            K::WrittenOutTooLarge {
                limit: MAX_WRITTEN_OUT,
                ..
            }
        ),
        "{e}"
    );
    assert_eq!(e.location.path.as_deref(), Some("$.expressions.e14.expr"));
}

#[test]
fn servo_dimensions_and_outputs() {
    let m = servo();
    assert_eq!((m.n(), m.p(), m.inputs.len(), m.faults.len()), (5, 3, 1, 3));
    // C selects a_g, a_m_dot, I.
    let picks: Vec<usize> = (0..3)
        .map(|i| (0..5).find(|&j| m.c[(i, j)] == 1.0).unwrap_or(99))
        .collect();
    assert_eq!(picks, vec![0, 3, 4]);
    assert_eq!(
        m.faults.iter().map(|f| f.row).collect::<Vec<_>>(),
        vec![Some(1), Some(3), Some(4)]
    );
}

#[test]
fn m_e_depends_on_the_gear_angle_through_q2() {
    let m = servo();
    let me = Expr::Name("M_E".into());
    assert_eq!(m.state_deps(&me).into_iter().collect::<Vec<_>>(), vec![0]);
    let deps = m.dependencies(&me);
    for name in [
        "a_g", "q1_dot", "q3", "q3_dot", "q3_ddot", "g", "l2", "J_s3",
    ] {
        assert!(deps.contains(name), "M_E should depend on {name}: {deps:?}");
    }
    assert!(
        !deps.contains("q2") && !deps.contains("q1"),
        "q2 is followed down, q1 unused: {deps:?}"
    );
    // B row 2 depends on a_g (through M_E) and a_g_dot (sign), nothing else among states.
    assert_eq!(
        m.state_deps(&m.b[1].expr).into_iter().collect::<Vec<_>>(),
        vec![0, 1]
    );
}

#[test]
fn named_expressions_evaluate_to_eq_26() {
    let m = servo();
    let mut p = m.default_point();
    let (q3, q3d) = (0.3, -0.7);
    assert!(p.set("q3", q3).is_ok() && p.set("q3_dot", q3d).is_ok());
    let ev = match m.evaluate(&p) {
        Ok(ev) => ev,
        Err(e) => panic!("{e}"),
    };
    // Section 5 values: H = 0.14 + 0.2 + 5·0.04 + 5·0.04 + 10·0.25 + 5·0.25 + 2·0.5·(1 + 2.5) cos q3.
    let h_big = 0.14 + 0.2 + 0.2 + 0.2 + 2.5 + 1.25 + 3.5 * q3.cos();
    let h_small = -3.5 * q3d * q3.sin();
    assert!((ev.values["H"] - h_big).abs() < 1e-12 * h_big);
    assert!((ev.values["h"] - h_small).abs() < 1e-12 * h_small.abs());
    // F[1][1] = -(k_vg + h)/H.
    let want = -(0.005 + h_small) / h_big;
    assert!((ev.f[(1, 1)] - want).abs() < 1e-12 * want.abs());
}

#[test]
fn suggestion_finds_close_names() {
    let known = ["c", "i_g", "k_vg", "h", "H"];
    assert_eq!(
        suggestion("k_gv", known.iter().copied()),
        "; did you mean `k_vg`?"
    );
    assert!(suggestion("completely_different", known.iter().copied()).starts_with("; known names:"));
}
