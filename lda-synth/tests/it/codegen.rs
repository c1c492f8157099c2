//! The code generator on the servo model: what it emits, checked on the rendered source.

use lda_synth::codegen::{generate, render, CodegenError, Float, Options};
use lda_synth::model::feedback::{parse_poles, FeedbackSpec};

const SERVO: &str = include_str!("../../../models/servo.json");

fn code(options: &Options) -> String {
    let tokens = generate(SERVO, "models/servo.json", options).unwrap_or_else(|e| panic!("{e}"));
    render(&tokens).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn zero_entries_emit_nothing() {
    let c = code(&Options::default());
    // A product with a literal zero, or a zero added, would be an emitted zero entry.
    for bad in ["(0.0 *", "* 0.0)", "+ 0.0)", "(0.0 +"] {
        assert!(!c.contains(bad), "emitted `{bad}`");
    }
    // O3 (first order): x*' = G* u + M* y + T r with M* = [0, -k_w/L, -R/L], G* = k_u/L,
    // T = 100; G* u and M* y do not depend on the state, so they are computed with the
    // inputs (`Inputs::new`) and the rate adds them.
    let d3 = &c[c.find("pub mod d3").unwrap_or(0)..];
    let rate = &d3[d3.find("__out[0] =").unwrap_or(0)..];
    let rate = &rate[..rate.find(';').unwrap_or(0)];
    assert_eq!(rate, "__out[0] = ((__d3_1 + __d3_2) + (100.0 * __r))");
    let at = &c[c.find("pub fn new(").unwrap_or(0)..];
    assert!(at.contains("let __d3_1: Real = (1600000.0 * u);"));
    assert!(at.contains("let __d3_2: Real = (((-80.0) * a_m_dot) + ((-1000.0) * I));"));
}

#[test]
fn poles_override_the_model_file() {
    // (s + 50)^3 = 125000 (T0 s^3 + T1 s^2 + T2 s + 1) with T0 = 1/50^3, T1 = 3/50^2,
    // T2 = 3/50; O1's fault enters row 2: k_p = (T1/T0, T2/T0) = (150, 7500), k_i = 1/T0.
    let poles = parse_poles("-50,-50,-50").unwrap_or_default();
    let c = code(&Options {
        feedback: vec![("d1".into(), FeedbackSpec::Poles(poles))],
        ..Default::default()
    });
    let d1 = &c[c.find("pub mod d1").unwrap_or(0)..c.find("pub mod d2").unwrap_or(0)];
    let gains = |of: &str| -> Vec<f64> {
        d1.split(&format!(" * __{of})"))
            .filter_map(|s| s.rsplit('(').next()?.trim().parse().ok())
            .collect::<Vec<_>>()
    };
    let close = |a: &[f64], b: &[f64]| {
        a.len() == b.len()
            && a.iter()
                .zip(b)
                .all(|(x, y)| (x - y).abs() <= 1e-12 * y.abs())
    };
    assert!(close(&gains("r"), &[150.0, 7500.0]), "{:?}", gains("r"));
    assert!(close(&gains("z"), &[125000.0]), "{:?}", gains("z"));
}

#[test]
fn options_reach_the_code() {
    let c = code(&Options {
        float: Float::F32,
        substeps: 3,
        module: Some("servo_f32".into()),
        include_path: Some("/abs/models/servo.json".into()),
        ..Default::default()
    });
    assert!(c.contains("pub mod servo_f32"));
    assert!(c.contains("pub type Real = f32;"));
    // The kernel's libm functions, generic over `Real` (sinf/cosf for f32); the sine and
    // cosine of one angle computed together.
    // (`f64` only in the docs, which tell an f32 caller to give Δt by `Period::from_f64`.)
    let mut arithmetic = c.lines().filter(|l| !l.trim_start().starts_with("//"));
    assert!(c.contains("kernel::math::sincos(") && !arithmetic.any(|l| l.contains("f64")));
    assert!(c.contains("pub const SUBSTEPS: usize = 3;"));
    assert!(c.contains("include_bytes!(\"/abs/models/servo.json\")"));
    assert!(!code(&Options::default()).contains("include_bytes!"));
}

#[test]
fn correction_can_be_left_out() {
    let exact = code(&Options::default());
    let frozen = code(&Options {
        correction: false,
        ..Default::default()
    });
    // O1's row 3 carries −Ḣ/H·x*₃ only with the correction (−Ḣ/H computed with the inputs).
    let lifted = exact
        .lines()
        .find(|l| l.trim().ends_with("= ((-H_dot) / H);"))
        .and_then(|l| l.trim().strip_prefix("let "))
        .and_then(|l| l.split(':').next())
        .unwrap_or("none")
        .to_string();
    assert!(exact.contains(&format!("({lifted} * xs3)")), "{lifted}");
    assert!(!frozen.contains("H_dot"));
}

#[test]
fn errors_name_the_file_and_the_fault() {
    let broken = SERVO.replacen("\"k_vg\"", "\"k_vq\"", 1);
    let e = generate(&broken, "models/servo.json", &Options::default()).err();
    assert!(matches!(e, Some(CodegenError::Input(_))), "{e:?}");
    let poles = parse_poles("-1").unwrap_or_default();
    let e = generate(
        SERVO,
        "models/servo.json",
        &Options {
            feedback: vec![("d9".into(), FeedbackSpec::Poles(poles))],
            ..Default::default()
        },
    )
    .err()
    .map(|e| e.to_string())
    .unwrap_or_default();
    assert!(
        e.starts_with("models/servo.json: unknown fault `d9`"),
        "{e}"
    );
}
