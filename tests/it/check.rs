//! `lda check` compares entries as closed forms, not only as numbers at the points.

use std::path::Path;
use std::process::Command;

fn check(reference: &serde_json::Value) -> (i32, serde_json::Value) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().expect("temp dir");
    let file = dir.path().join("ref.json");
    std::fs::write(&file, reference.to_string()).expect("write");
    let out = Command::new(env!("CARGO_BIN_EXE_lda"))
        .current_dir(root)
        .args([
            "check",
            "models/servo.json",
            "--reference",
            &file.display().to_string(),
            "--format",
            "json",
        ])
        .output()
        .expect("run lda");
    let json = serde_json::from_slice(&out.stdout).unwrap_or(serde_json::Value::Null);
    (out.status.code().unwrap_or(-1), json)
}

fn paper() -> serde_json::Value {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("models/servo.paper.json")).expect("reference");
    serde_json::from_str(&text).expect("JSON")
}

#[test]
fn errata_are_listed_with_printed_and_derived_closed_forms() {
    let (code, out) = check(&paper());
    assert_eq!(code, 0, "{out}");
    let diffs = out["differences"].as_array().expect("differences");
    let forms: Vec<(String, String)> = diffs
        .iter()
        .map(|d| {
            (
                d["printed"].as_str().unwrap_or("").into(),
                d["derived_sym"].as_str().unwrap_or("").into(),
            )
        })
        .collect();
    // By hand from eq. 8 (see models/servo.paper.json): the sign of m11 and the square of i_g.
    assert_eq!(
        forms,
        vec![
            ("(k_vg + h)/H".to_string(), "-(k_vg + h)/H".to_string()),
            ("-c*i_g/H".to_string(), "-c*i_g^2/H".to_string())
        ]
    );
    assert!(diffs.iter().all(|d| d["symbolic_equal"] == false));
}

#[test]
fn an_entry_equal_at_the_points_but_not_identically_is_a_difference() {
    // −k_vm/J + 1e-14·k_m/J agrees with −k_vm/J to 1e-9 at every point, but is another function.
    let mut r = paper();
    r["observers"][1]["Mstar"][0][1] = serde_json::json!("-k_vm/J + 1e-14*k_m/J");
    let (code, out) = check(&r);
    assert_eq!(code, 1, "{out}");
    let d = out["differences"]
        .as_array()
        .and_then(|ds| ds.iter().find(|d| d["observer"] == "O2"))
        .expect("an O2 difference");
    assert_eq!(
        (d["matrix"].as_str(), d["row"].as_u64(), d["col"].as_u64()),
        (Some("Mstar"), Some(1), Some(2))
    );
    assert_eq!(d["symbolic_equal"], false);
    assert_eq!(d["derived_sym"], "-k_vm/J");
}

#[test]
fn an_equivalent_rewriting_is_not_a_difference() {
    // c*i_g/H written as i_g*c*H/H^2 is the same rational function.
    let mut r = paper();
    r["observers"][0]["Phi"][2][2] = serde_json::json!("i_g*c*H/H^2");
    let (code, out) = check(&r);
    assert_eq!(code, 0, "{out}");
    assert_eq!(out["differences"].as_array().map(Vec::len), Some(2));
}

#[test]
fn derive_symbolic_json_gives_closed_forms_that_evaluate_to_the_numeric_matrices() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = Command::new(env!("CARGO_BIN_EXE_lda"))
        .current_dir(root)
        .args([
            "derive",
            "models/servo.json",
            "--symbolic",
            "--format",
            "json",
            "--set",
            "q3=0.3",
            "--set",
            "c=7",
        ])
        .output()
        .expect("run lda");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    let point = r["point"].as_object().expect("point");
    let lookup = |n: &str| point.get(n).and_then(|v| v.as_f64());
    let mut checked = 0;
    for o in r["observers"].as_array().expect("observers") {
        for (sym, num) in [
            ("Phi_sym", "Phi"),
            ("Mstar_sym", "Mstar"),
            ("Gstar_sym", "Gstar"),
            ("Fstar_sym", "Fstar"),
        ] {
            let rows = o[sym].as_array().unwrap_or_else(|| panic!("{sym} missing"));
            for (i, row) in rows.iter().enumerate() {
                for (j, s) in row.as_array().expect("row").iter().enumerate() {
                    let text = s.as_str().expect("string");
                    let e = lda_synth::lang::expr::Expr::parse(text)
                        .unwrap_or_else(|err| panic!("{text}: {err}"));
                    let got = e
                        .eval(&lookup)
                        .unwrap_or_else(|err| panic!("{text}: {err}"));
                    let want = o[num][i][j].as_f64().expect("number");
                    assert!(
                        (got - want).abs() <= 1e-10 * want.abs().max(1.0),
                        "{sym}[{i}][{j}] = {text} = {got}, numeric {want}"
                    );
                    checked += 1;
                }
            }
        }
        assert!(o["N_sym"].is_array() && o["Bstar_sym"].is_array());
    }
    assert_eq!(
        checked,
        (15 + 9 + 3 + 9) + (10 + 6 + 2 + 4) + (5 + 3 + 1 + 1)
    );
}
