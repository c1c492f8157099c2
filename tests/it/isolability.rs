//! `lda isolability` and the explained failures of `lda derive` from the command line, on the
//! servo with other sensor sets: what the JSON lists, what the text says, and that redundant
//! sensors give observers of physical states in closed form that `--emit rust` writes.

use crate::cli;

use cli::{describe, lda, load, Scratch};
use serde_json::{json, Value};

/// The servo with `outputs` (C from the names) written into `dir`.
fn servo_with(dir: &Scratch, outputs: &[&str]) -> String {
    let mut m = load("models/servo.json");
    m["outputs"] = json!(outputs);
    dir.json(&format!("servo-{}.json", outputs.join("-")), &m)
}

fn names(v: &Value) -> Vec<&str> {
    v.as_array()
        .map(|a| a.iter().filter_map(Value::as_str).collect())
        .unwrap_or_default()
}

#[test]
fn the_json_lists_detectable_and_isolable_faults_beside_the_signature_matrix() {
    let dir = Scratch::new();
    for (outputs, detectable, isolable) in [
        (
            &["a_g", "I"][..],
            vec!["d1", "d2", "d3"],
            vec!["d1", "d2", "d3"],
        ),
        (&["a_m_dot", "I"][..], vec!["d3"], vec!["d3"]),
    ] {
        let run = lda(&[
            "isolability",
            &servo_with(&dir, outputs),
            "--format",
            "json",
        ]);
        assert_eq!(run.status, Some(0), "{}", describe(&run));
        let v: Value = serde_json::from_str(&run.stdout).unwrap_or_else(|e| panic!("{e}"));
        let iso = &v["isolability"];
        assert_eq!(names(&iso["detectable"]), detectable, "{outputs:?}");
        assert_eq!(names(&iso["isolable"]), isolable, "{outputs:?}");
        let rows = iso["residuals"]
            .as_array()
            .unwrap_or_else(|| panic!("no residuals"));
        assert_eq!(
            rows.len(),
            7,
            "every blind set of three faults but all of them"
        );
        for r in rows {
            let sig = r["signature"].as_array().unwrap_or_else(|| panic!("{r}"));
            assert_eq!(sig.len(), 3);
            // A row with an observer sees exactly its non-blind faults.
            if !r["order"].is_null() {
                let seen: Vec<&str> = ["d1", "d2", "d3"]
                    .into_iter()
                    .zip(sig)
                    .filter(|(_, x)| x.as_u64() == Some(1))
                    .map(|(f, _)| f)
                    .collect();
                assert_eq!(seen, names(&r["sensitive"]), "{r}");
            }
        }
        // The isolability matrix, from the signatures: f and g are told apart where some row
        // with an observer sees one and not the other.
        let with: Vec<&Vec<Value>> = rows
            .iter()
            .filter(|r| !r["order"].is_null())
            .filter_map(|r| r["signature"].as_array())
            .collect();
        let want: Vec<Vec<bool>> = (0..3)
            .map(|f| (0..3).map(|g| with.iter().all(|s| s[f] == s[g])).collect())
            .collect();
        let got: Vec<Vec<bool>> =
            serde_json::from_value(iso["matrix"].clone()).unwrap_or_else(|e| panic!("matrix: {e}"));
        assert_eq!(got, want, "{outputs:?}");
        let isolated: Vec<&str> = ["d1", "d2", "d3"]
            .into_iter()
            .enumerate()
            .filter(|&(f, _)| (0..3).all(|g| got[f][g] == (f == g)))
            .map(|(_, name)| name)
            .collect();
        assert_eq!(isolated, isolable, "{outputs:?}");
    }
}

#[test]
fn the_text_says_why_d1_and_d2_are_not_isolable_from_motor_speed_and_current() {
    let dir = Scratch::new();
    let run = lda(&["isolability", &servo_with(&dir, &["a_m_dot", "I"])]);
    assert_eq!(run.status, Some(0), "{}", describe(&run));
    for fault in ["d1", "d2"] {
        let block = run
            .stdout
            .split("\nfault ")
            .find(|b| b.starts_with(&format!("{fault}:")))
            .unwrap_or_else(|| panic!("no verdict for {fault}: {}", run.stdout));
        assert!(block.contains("not detectable"), "{block}");
        assert!(block.contains("row 2 of B (a_g_dot) blocks"), "{block}");
        assert!(
            block.contains("`a_g` is unobservable from the linear part"),
            "{block}"
        );
    }
    assert!(run.stdout.contains("fault d3: isolable"), "{}", run.stdout);
}

#[test]
fn two_faults_in_one_equation_are_named_by_derive() {
    let dir = Scratch::new();
    let model = dir.json(
        "same-row.json",
        &json!({
            "name": "same-row", "states": [{"name": "x1"}, {"name": "x2"}],
            "outputs": ["x1"], "F": [[0, 1], [-1, -0.5]],
            "faults": [
                {"name": "d1", "enters": "x2", "size": "s1", "regressor": "1"},
                {"name": "d2", "enters": "x2", "size": "s2", "regressor": "1"}
            ]
        }),
    );
    let run = lda(&["derive", &model]);
    assert_eq!(run.status, Some(0), "{}", describe(&run));
    assert!(
        run.stdout
            .contains("without the decoupling from `d2`, an observer of order 2 exists"),
        "{}",
        run.stdout
    );
    let run = lda(&["derive", &model, "--format", "json"]);
    let v: Value = serde_json::from_str(&run.stdout).unwrap_or_else(|e| panic!("{e}"));
    let why = v["observers"][1]["explanation"]
        .as_str()
        .unwrap_or_default();
    assert!(why.contains("`d1`"), "{why}");
}

#[test]
fn redundant_sensors_give_physical_observers_in_closed_form_and_code() {
    let dir = Scratch::new();
    let model = servo_with(&dir, &["a_g", "a_m", "a_m_dot", "I"]);
    let run = lda(&["derive", &model, "--symbolic", "--format", "json"]);
    assert_eq!(run.status, Some(0), "{}", describe(&run));
    let v: Value = serde_json::from_str(&run.stdout).unwrap_or_else(|e| panic!("{e}"));
    // By hand: d2 enters a_m_dot, whose equation holds a_g, a_m, a_m_dot and I, all measured:
    // x* = a_m_dot is an observer of order 1; d3 likewise x* = I. Their closed forms hold the
    // model's symbols, not numbers.
    let phi = |i: usize| v["observers"][i]["Phi_sym"].clone();
    assert_eq!(
        phi(1),
        json!([["0", "0", "0", "1", "0"]]),
        "{}",
        v["observers"][1]
    );
    assert_eq!(
        phi(2),
        json!([["0", "0", "0", "0", "1"]]),
        "{}",
        v["observers"][2]
    );
    assert_eq!(
        v["observers"][1]["Mstar_sym"],
        json!([["c*i_g/J", "-c/J", "-k_vm/J", "k_m/J"]])
    );
    assert_eq!(v["observers"][0]["order"], json!(2));
    assert_eq!(phi(0)[1][0], json!("(k_vg + h)/H"));
    let run = lda(&["derive", &model, "--emit", "rust"]);
    assert_eq!(run.status, Some(0), "{}", describe(&run));
    assert!(run.stdout.contains("Cores"), "{}", cli::cut(&run.stdout));
}
