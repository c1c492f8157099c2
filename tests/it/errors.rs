//! End-to-end tests of the `lda` binary: bad input of every class gives exit status 2,
//! nothing on stdout and one line `lda: …` on stderr that names the file, the JSON path and,
//! inside an expression, the column; good input gives the documented results.
//!
//! Bad files are made by loading `models/servo.json` (or `models/servo.paper.json`),
//! changing one thing and writing the copy into a temporary directory. Expected columns are
//! computed from the planted strings (1-based, counted in characters), never copied from the
//! program's output.

use serde_json::{json, Value};
use std::path::Path;

const MODEL: &str = "models/servo.json";
const REFERENCE: &str = "models/servo.paper.json";

use crate::cli;
use cli::{assert_status, derive_error, has, input_error, lda, load, s, Run, Scratch};

fn servo() -> Value {
    load(MODEL)
}

fn paper() -> Value {
    load(REFERENCE)
}

/// `value` changed by `change`, written as `name` into a new temporary directory; returns
/// the directory (keep it while the file is used) and the file's path.
fn write_changed(
    mut value: Value,
    name: &str,
    change: impl FnOnce(&mut Value),
) -> (Scratch, String) {
    let scratch = Scratch::new();
    change(&mut value);
    let path = scratch.json(name, &value);
    (scratch, path)
}

/// `check models/servo.json --reference <paper changed by change>`.
fn check_changed(change: impl FnOnce(&mut Value)) -> (Scratch, String, Run) {
    let (scratch, path) = write_changed(paper(), "reference.json", change);
    let run = lda(&["check", MODEL, "--reference", path.as_str()]);
    (scratch, path, run)
}

/// `check` against the paper reference changed by `change` is an input error whose line
/// names the reference file written and contains every one of `parts`; returns the line.
#[track_caller]
fn check_error(change: impl FnOnce(&mut Value), parts: &[&str]) -> String {
    let (_t, path, run) = check_changed(change);
    let line = input_error(&run);
    has(&line, &[path.as_str()]);
    has(&line, parts);
    line
}

/// `lda derive <path>` is an input error; returns its line.
#[track_caller]
fn derive_path_error(path: &str) -> String {
    input_error(&lda(&["derive", path]))
}

/// `lda derive` of a file `name` holding `text` is an input error; returns the file's path
/// and the line.
#[track_caller]
fn derive_text_error(name: &str, text: &str) -> (String, String) {
    let scratch = Scratch::new();
    let path = scratch.text(name, text);
    let line = derive_path_error(&path);
    (path, line)
}

/// `lda derive models/servo.json --set <assignment>` is an input error; returns its line.
#[track_caller]
fn set_error(assignment: &str) -> String {
    input_error(&lda(&["derive", MODEL, "--set", assignment]))
}

/// Asserts that `line` contains none of `parts`.
#[track_caller]
fn has_not(line: &str, parts: &[&str]) {
    for p in parts {
        assert!(
            !line.contains(p),
            "did not expect {p:?} in the message\n  {line}"
        );
    }
}

/// 1-based character column of the first occurrence of `needle` in `src`.
fn column_of(src: &str, needle: &str) -> usize {
    let at = src
        .find(needle)
        .unwrap_or_else(|| panic!("{needle:?} not in {src:?}"));
    src[..at].chars().count() + 1
}

/// 1-based character column one past the end of `src`.
fn column_past_end(src: &str) -> usize {
    src.chars().count() + 1
}

fn col(c: usize) -> String {
    format!("column {c}")
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1e-300)
}

// ---------------------------------------------------------------------------------------------
// Good input
// ---------------------------------------------------------------------------------------------

fn derive_json(extra: &[&str]) -> Value {
    let mut args = vec!["derive", MODEL, "--format", "json"];
    args.extend_from_slice(extra);
    let run = lda(&args);
    assert_status(&run, 0);
    assert!(!run.stderr.contains("panicked"), "{}", run.stderr);
    serde_json::from_str(&run.stdout)
        .unwrap_or_else(|e| panic!("stdout is not JSON: {e}\n{}", run.stdout))
}

#[test]
fn derive_json_has_point_matrices_and_observers() {
    let d = derive_json(&[]);
    let point = d["point"].as_object().expect("`point` must be an object");
    for name in ["c", "i_g", "J", "a_g", "H", "h", "M_E"] {
        assert!(point[name].is_f64(), "point lacks {name}: {point:?}");
    }
    let m = d["matrices"]
        .as_object()
        .expect("`matrices` must be an object");
    for name in ["F", "G", "C", "E"] {
        assert!(
            m.contains_key(name),
            "matrices lack {name}: {:?}",
            m.keys().collect::<Vec<_>>()
        );
    }
    assert_eq!(m["F"].as_array().unwrap().len(), 5);
    assert!(m["F"]
        .as_array()
        .unwrap()
        .iter()
        .all(|r| r.as_array().unwrap().len() == 5));
    assert_eq!(m["C"].as_array().unwrap().len(), 3);
    let obs = d["observers"]
        .as_array()
        .expect("`observers` must be an array");
    let got: Vec<(String, u64)> = obs
        .iter()
        .map(|o| {
            (
                o["fault"].as_str().unwrap().to_string(),
                o["order"].as_u64().unwrap(),
            )
        })
        .collect();
    let want: Vec<(String, u64)> = vec![("d1".into(), 3), ("d2".into(), 2), ("d3".into(), 1)];
    assert_eq!(got, want);
}

#[test]
fn derive_set_c_changes_point_and_observer() {
    let d = derive_json(&["--set", "c=10"]);
    let point = &d["point"];
    assert_eq!(point["c"].as_f64(), Some(10.0));
    let (c, i_g, h) = (
        point["c"].as_f64().unwrap(),
        point["i_g"].as_f64().unwrap(),
        point["H"].as_f64().unwrap(),
    );
    assert_eq!(i_g, 100.0);
    let d1 = &d["observers"][0];
    assert_eq!(d1["fault"], "d1");
    let phi22 = d1["Phi"][2][2].as_f64().expect("Phi[2][2] of d1");
    let want = c * i_g / h; // 10*100/H
    assert!(close(phi22, want), "Phi[2][2] = {phi22}, c*i_g/H = {want}");
    // and it differs from the default c = 5
    let d5 = derive_json(&[]);
    let phi22_5 = d5["observers"][0]["Phi"][2][2].as_f64().unwrap();
    assert!(close(
        phi22_5,
        5.0 * 100.0 / d5["point"]["H"].as_f64().unwrap()
    ));
}

#[test]
fn check_paper_reference_passes() {
    let run = lda(&["check", MODEL, "--reference", REFERENCE]);
    assert_status(&run, 0);
    assert!(run.stderr.is_empty(), "{}", run.stderr);
    let run = lda(&["check", MODEL, "--reference", REFERENCE, "--format", "json"]);
    assert_status(&run, 0);
    let v: Value = serde_json::from_str(&run.stdout).expect("check JSON");
    assert_eq!(v["passed"], json!(true));
    assert_eq!(v["differences"].as_array().unwrap().len(), 2);
}

#[test]
fn check_without_errata_fails_with_two_differences() {
    let (_t, path) = write_changed(paper(), "reference.json", |r| {
        r.as_object_mut()
            .unwrap()
            .remove("errata")
            .expect("the paper reference has errata");
    });
    let run = lda(&[
        "check",
        MODEL,
        "--reference",
        path.as_str(),
        "--format",
        "json",
    ]);
    assert_status(&run, 1);
    assert!(!run.stderr.contains("panicked"), "{}", run.stderr);
    let v: Value = serde_json::from_str(&run.stdout).expect("check JSON");
    assert_eq!(v["passed"], json!(false));
    let diffs = v["differences"].as_array().unwrap();
    let got: Vec<(&str, &str, u64, u64)> = diffs
        .iter()
        .map(|d| {
            (
                d["observer"].as_str().unwrap(),
                d["matrix"].as_str().unwrap(),
                d["row"].as_u64().unwrap(),
                d["col"].as_u64().unwrap(),
            )
        })
        .collect();
    assert_eq!(got, vec![("O1", "Mstar", 1, 1), ("O1", "Mstar", 2, 1)]);
    for d in diffs {
        assert!(
            d["erratum"].is_null(),
            "erratum must be null without errata: {d}"
        );
    }
    // The text format exits 1 as well.
    let run = lda(&["check", MODEL, "--reference", path.as_str()]);
    assert_status(&run, 1);
}

/// A model with no inputs (no `inputs`, no `G`) is valid: derive must not panic.
#[test]
fn derive_model_without_inputs_does_not_panic() {
    let (_t, path) = write_changed(servo(), "model.json", |m| {
        let o = m.as_object_mut().unwrap();
        o.remove("inputs");
        o.remove("G");
    });
    let run = lda(&["derive", path.as_str(), "--format", "json"]);
    assert!(
        !run.stderr.contains("panicked"),
        "the program panicked:\n{}",
        run.stderr
    );
    assert_status(&run, 0);
    let v: Value = serde_json::from_str(&run.stdout).expect("derive JSON");
    assert_eq!(v["observers"].as_array().unwrap().len(), 3);
}

// ---------------------------------------------------------------------------------------------
// 1. Unreadable files
// ---------------------------------------------------------------------------------------------

#[test]
fn unreadable_model_file() {
    let scratch = Scratch::new();
    let missing = s(&scratch.path("no-such-model.json"));
    let line = derive_path_error(&missing);
    has(&line, &[&missing, "cannot read"]);

    // A directory is not a readable file either.
    let dir = s(scratch.dir.path());
    let line = derive_path_error(&dir);
    has(&line, &[&dir, "cannot read"]);
}

#[test]
fn unreadable_reference_file() {
    let scratch = Scratch::new();
    let missing = s(&scratch.path("no-such-reference.json"));
    let line = input_error(&lda(&["check", MODEL, "--reference", missing.as_str()]));
    has(&line, &[&missing, "cannot read"]);
}

// ---------------------------------------------------------------------------------------------
// 2. Malformed JSON
// ---------------------------------------------------------------------------------------------

/// The model as pretty JSON with `outputs` moved to a line of its own, line 2, written as
/// `planted`; returns the text.
fn with_line_two(planted: &str) -> String {
    let mut m = servo();
    m.as_object_mut().unwrap().remove("outputs");
    let text = serde_json::to_string_pretty(&m).unwrap();
    let rest = text
        .strip_prefix("{\n")
        .expect("pretty JSON starts with `{`");
    format!("{{\n{planted}\n{rest}")
}

#[test]
fn malformed_json_trailing_comma() {
    let planted = r#"  "outputs": ["a_g", "a_m_dot", "I",],"#;
    let (path, line) = derive_text_error("model.json", &with_line_two(planted));
    // The offending character is the `]` after the trailing comma.
    let c = column_of(planted, ",]") + 1;
    has(
        &line,
        &[&path, "malformed JSON", "line 2", &col(c), "trailing comma"],
    );
}

#[test]
fn malformed_json_truncated_mid_line() {
    let planted = r#"  "outputs": ["a_g", "a_m"#;
    let (path, line) = derive_text_error("model.json", &format!("{{\n{planted}"));
    has(&line, &[&path, "malformed JSON", "line 2", "EOF"]);
    // The file ends after the last character of line 2: either that column or the one past it.
    let last = planted.chars().count();
    assert!(
        line.contains(&col(last)) || line.contains(&col(last + 1)),
        "expected column {last} or {} in\n  {line}",
        last + 1
    );
}

/// A file cut after a complete line ends at the start of the next line: line N+1, column 1.
/// Columns are 1-based (error.rs), so `column 0` is wrong.
#[test]
fn malformed_json_truncated_at_line_end_has_one_based_column() {
    let text = serde_json::to_string_pretty(&servo()).unwrap();
    let kept: Vec<&str> = text.lines().take(10).collect();
    let truncated = format!("{}\n", kept.join("\n"));
    let (path, line) = derive_text_error("model.json", &truncated);
    has(
        &line,
        &[&path, "malformed JSON", "EOF", "line 11", "column 1"],
    );
    has_not(&line, &["column 0"]);

    // An empty file: line 1, column 1.
    let (path, line) = derive_text_error("empty.json", "");
    has(&line, &[&path, "malformed JSON", "line 1", "column 1"]);
    has_not(&line, &["column 0"]);
}

/// JSON syntax columns, like expression columns, count characters, not bytes: on a line with
/// `·` (two bytes in UTF-8) before the error, the column is the character column.
#[test]
fn malformed_json_column_counts_characters() {
    let planted = r#"  "note": "N·m/rad" x,"#;
    let (path, line) = derive_text_error("model.json", &with_line_two(planted));
    let c = column_of(planted, " x") + 1; // the `x`
    has(&line, &[&path, "malformed JSON", "line 2", &col(c)]);
}

// ---------------------------------------------------------------------------------------------
// 3. Schema errors
// ---------------------------------------------------------------------------------------------

#[test]
fn schema_missing_required_field() {
    derive_error(
        |m| {
            m.as_object_mut().unwrap().remove("faults");
        },
        &["$", "missing field", "faults"],
    );

    derive_error(
        |m| {
            m["faults"][0].as_object_mut().unwrap().remove("regressor");
        },
        &["$.faults[0]", "missing field", "regressor"],
    );
}

#[test]
fn schema_wrong_type() {
    derive_error(
        |m| m["parameters"]["c"]["value"] = json!("five"),
        &["$.parameters.c.value", "invalid type", "five"],
    );

    // A matrix entry that is neither a number nor a string.
    derive_error(
        |m| m["F"][1][0] = json!(true),
        &["$.F[1][0]", "expected a number or an expression string"],
    );

    // An unknown field.
    derive_error(|m| m["Fx"] = json!(1), &["$.Fx", "unknown field"]);
}

// ---------------------------------------------------------------------------------------------
// 4. Unknown names in expressions
// ---------------------------------------------------------------------------------------------

#[test]
fn unknown_name_in_expression() {
    let src = "-(k_vg + hh)/H";
    derive_error(
        |m| m["F"][1][1] = json!(src),
        &[
            "$.F[1][1]",
            &col(column_of(src, "hh")),
            "unknown name `hh`",
            "did you mean `h`",
        ],
    );

    // Columns count characters: a non-breaking space (two bytes) before the name.
    let src = "-(k_vg\u{a0}+ hh)/H";
    derive_error(
        |m| m["F"][1][1] = json!(src),
        &["$.F[1][1]", &col(column_of(src, "hh")), "unknown name `hh`"],
    );

    // In a fault regressor.
    let src = "-sign(a_g_dt)/H";
    derive_error(
        |m| m["faults"][0]["regressor"] = json!(src),
        &[
            "$.faults[0].regressor",
            &col(column_of(src, "a_g_dt")),
            "unknown name `a_g_dt`",
            "did you mean `a_g_dot`",
        ],
    );
}

// ---------------------------------------------------------------------------------------------
// 5. Expressions that do not parse
// ---------------------------------------------------------------------------------------------

#[test]
fn parse_error_in_expression() {
    let src = "c*i_g^2/(H";
    // The error is at the end of the string; the message also names the open parenthesis.
    derive_error(
        |m| m["F"][1][0] = json!(src),
        &[
            "$.F[1][0]",
            &col(column_past_end(src)),
            "unclosed `(`",
            &col(column_of(src, "(H")),
        ],
    );

    let src = "2 $ 3";
    derive_error(
        |m| m["F"][1][0] = json!(src),
        &[
            "$.F[1][0]",
            &col(column_of(src, "$")),
            "unexpected character `$`",
        ],
    );

    let src = "-(k_vg + h)/H + sinn(c)";
    derive_error(
        |m| m["F"][1][1] = json!(src),
        &[
            "$.F[1][1]",
            &col(column_of(src, "sinn")),
            "unknown function `sinn`",
        ],
    );

    derive_error(|m| m["B"][1] = json!(""), &["$.B[1]", &col(1), "empty"]);
}

// ---------------------------------------------------------------------------------------------
// 6. Wrong dimensions
// ---------------------------------------------------------------------------------------------

#[test]
fn wrong_dimensions() {
    #[track_caller]
    fn dims(change: impl FnOnce(&mut Value), path: &str, expected: &str, found: &str) {
        derive_error(
            change,
            &[
                path,
                "wrong dimensions",
                &format!("expected {expected}"),
                &format!("found {found}"),
            ],
        );
    }

    dims(
        |m| {
            m["F"].as_array_mut().unwrap().pop();
        },
        "$.F:",
        "5 rows",
        "4",
    );

    dims(
        |m| {
            m["F"][2].as_array_mut().unwrap().pop();
        },
        "$.F[2]:",
        "5 entries",
        "4",
    );

    dims(
        |m| {
            m["B"].as_array_mut().unwrap().pop();
        },
        "$.B:",
        "5 entries",
        "4",
    );

    // C with 2 rows for 3 outputs.
    dims(
        |m| m["C"] = json!([[1, 0, 0, 0, 0], [0, 0, 0, 1, 0]]),
        "$.C:",
        "3 rows",
        "2",
    );

    // C with a row of 4 entries for 5 states.
    dims(
        |m| m["C"] = json!([[1, 0, 0, 0, 0], [0, 0, 0, 1], [0, 0, 0, 0, 1]]),
        "$.C[1]:",
        "5 entries",
        "4",
    );

    // G with a row of 2 entries for 1 input.
    dims(
        |m| m["G"][4] = json!(["k_u/L", 0]),
        "$.G[4]:",
        "1 entries",
        "2",
    );
}

// ---------------------------------------------------------------------------------------------
// 7. States in F
// ---------------------------------------------------------------------------------------------

#[test]
fn state_in_f_must_move_to_b() {
    let src = "-c*i_g^2/H*a_g";
    derive_error(
        |m| m["F"][1][0] = json!(src),
        &[
            "$.F[1][0]",
            &col(column_of(src, "a_g")),
            "`a_g`",
            "move the term into B",
        ],
    );

    // Through a named expression: M_E depends on a_g through q2.
    let src = "-(k_vg + h)/H + M_E";
    derive_error(
        |m| m["F"][1][1] = json!(src),
        &[
            "$.F[1][1]",
            &col(column_of(src, "M_E")),
            "`M_E`",
            "`a_g`",
            "move the term into B",
        ],
    );

    // A state in a fault column.
    let src = "a_g";
    derive_error(
        |m| {
            let f = m["faults"][1].as_object_mut().unwrap();
            f.remove("enters");
            f.insert("column".into(), json!([0, 0, 0, src, 0]));
        },
        &[
            "$.faults[1].column[3]",
            &col(1),
            "`a_g`",
            "move the term into B",
        ],
    );
}

/// An entry of degree 64⁶ = 2³⁶ (its exponent overflows a 32-bit monomial exponent): an input
/// error naming the entry, in every command that reads F, not a panic of the symbolic algebra.
#[test]
fn exponent_overflow_is_an_input_error() {
    let src = "((((((a^64)^64)^64)^64)^64)^64)";
    let (_t, path) = write_changed(servo(), "model.json", |m| {
        m["expressions"]["a"] = json!({ "expr": "c" });
        m["F"][1][0] = json!(src);
    });
    for args in [
        &["derive"][..],
        &["derive", "--symbolic"],
        &["derive", "--emit", "rust"],
        &["gains"],
    ] {
        let mut all: Vec<&str> = args.to_vec();
        all.push(&path);
        let line = input_error(&lda(&all));
        has(
            &line,
            &[&path, "$.F[1][0]", "degree 68719476736", "at most 1024"],
        );
    }
}

// ---------------------------------------------------------------------------------------------
// 8. Values that are not finite at the point
// ---------------------------------------------------------------------------------------------

#[test]
fn non_finite_value_at_the_point() {
    // k_m/J, c*i_g/J, … in row 4 of F become infinite.
    let line = set_error("J=0");
    has(&line, &[MODEL, "$.F[3][", "not finite"]);

    derive_error(
        |m| m["expressions"]["S_neg"] = json!({ "expr": "sqrt(-c)" }),
        &["$.expressions.S_neg.expr", "not finite"],
    );

    // A non-finite --set value is refused.
    let line = set_error("c=inf");
    has(&line, &["c=inf", "not finite"]);
}

// ---------------------------------------------------------------------------------------------
// 9. --set
// ---------------------------------------------------------------------------------------------

#[test]
fn set_errors() {
    let line = set_error("cc=1");
    has(&line, &["`cc`", "unknown name", "did you mean `c`", MODEL]);

    let line = set_error("c=abc");
    has(&line, &["c=abc", "`abc`", "not a number"]);

    let line = set_error("c");
    has(&line, &["--set c", "NAME=VALUE"]);
}

/// `q2` (a named expression) and `u` (an input) are names of the model: `--set` must not
/// call them unknown and suggest another name, but say why they cannot be set.
#[test]
fn set_of_a_named_expression_or_input_is_not_an_unknown_name() {
    let line = set_error("q2=1");
    has(&line, &["`q2`", "expression"]);
    has_not(&line, &["unknown name", "did you mean"]);

    let line = set_error("u=1");
    has(&line, &["`u`", "input"]);
    has_not(&line, &["unknown name", "did you mean"]);
}

// ---------------------------------------------------------------------------------------------
// 10. Names, cycles, outputs and fault columns
// ---------------------------------------------------------------------------------------------

#[test]
fn duplicate_name() {
    derive_error(
        |m| m["parameters"]["a_g"] = json!({ "value": 1.0 }),
        &["$.parameters.a_g", "`a_g`", "more than once"],
    );

    derive_error(
        |m| m["faults"][2]["name"] = json!("d1"),
        &["$.faults[2].name", "`d1`", "more than once"],
    );
}

#[test]
fn cycle_between_named_expressions() {
    let line = derive_error(
        |m| {
            m["expressions"]["cyc_one"] = json!({ "expr": "2*cyc_two" });
            m["expressions"]["cyc_two"] = json!({ "expr": "cyc_one + 1" });
        },
        &["cycle", "cyc_one", "cyc_two"],
    );
    assert!(
        line.contains("$.expressions.cyc_one") || line.contains("$.expressions.cyc_two"),
        "expected the path of one of the expressions in\n  {line}"
    );
}

#[test]
fn unknown_state_in_outputs() {
    derive_error(
        |m| m["outputs"][1] = json!("a_m_dt"),
        &[
            "$.outputs[1]",
            "unknown name `a_m_dt`",
            "did you mean `a_m_dot`",
        ],
    );
}

#[test]
fn unknown_state_in_fault_enters() {
    derive_error(
        |m| m["faults"][1]["enters"] = json!("a_m_dt"),
        &[
            "$.faults[1].enters",
            "unknown name `a_m_dt`",
            "did you mean `a_m_dot`",
        ],
    );
}

#[test]
fn fault_with_both_enters_and_column() {
    derive_error(
        |m| m["faults"][1]["column"] = json!([0, 0, 0, 1, 0]),
        &["$.faults[1]", "exactly one of", "enters", "column"],
    );

    derive_error(
        |m| {
            m["faults"][1].as_object_mut().unwrap().remove("enters");
        },
        &["$.faults[1]", "exactly one of"],
    );
}

// ---------------------------------------------------------------------------------------------
// 11. Reference files of `check`
// ---------------------------------------------------------------------------------------------

#[test]
fn check_reference_unknown_name() {
    let src = "(k_vg + hq)/H";
    check_error(
        |r| r["observers"][0]["Phi"][1][0] = json!(src),
        &[
            "$.observers[0].Phi[1][0]",
            &col(column_of(src, "hq")),
            "unknown name `hq`",
        ],
    );

    // In B*, a column vector: one index.
    let src = "-(M_E + M_cfq0*sign(x22))/H";
    check_error(
        |r| r["observers"][0]["Bstar"][1] = json!(src),
        &[
            "$.observers[0].Bstar[1]",
            &col(column_of(src, "x22")),
            "unknown name `x22`",
        ],
    );
}

#[test]
fn check_reference_parse_error() {
    let src = "-c*i_g/";
    check_error(
        |r| r["observers"][0]["Mstar"][1][0] = json!(src),
        &["$.observers[0].Mstar[1][0]", &col(column_past_end(src))],
    );
}

#[test]
fn check_reference_wrong_dimensions() {
    // A row of Phi (3 × 5 for O1) with 4 entries.
    check_error(
        |r| {
            r["observers"][0]["Phi"][1].as_array_mut().unwrap().pop();
        },
        &[
            "$.observers[0].Phi",
            "wrong dimensions",
            "3 × 5",
            "4 entries",
            "row 2",
        ],
    );

    // Mstar of O2 (2 × 3) with a row of 2 entries.
    check_error(
        |r| {
            r["observers"][1]["Mstar"][0].as_array_mut().unwrap().pop();
        },
        &[
            "$.observers[1].Mstar",
            "wrong dimensions",
            "2 × 3",
            "2 entries",
            "row 1",
        ],
    );

    // N of O3 with 2 entries for 3 outputs.
    check_error(
        |r| r["observers"][2]["N"] = json!([0, 1]),
        &["$.observers[2].N", "wrong dimensions", "1 × 3", "2 entries"],
    );
}

#[test]
fn check_reference_unknown_fault() {
    check_error(
        |r| r["observers"][1]["fault"] = json!("d7"),
        &["$.observers[1].fault", "unknown name `d7`"],
    );
}

#[test]
fn check_reference_unknown_trajectory_name_and_erratum_observer() {
    check_error(
        |r| r["trajectory"]["values"]["q9"] = json!("sin(t)"),
        &["$.trajectory.values.q9", "unknown name `q9`"],
    );

    check_error(
        |r| r["errata"][0]["observer"] = json!("O9"),
        &["$.errata[0].observer", "unknown name `O9`"],
    );

    check_error(
        |r| r["model"] = json!("other"),
        &["$.model", "`other`", "`servo`"],
    );
}

/// An observer of order 0 (every matrix but N empty) is bad input, not a crash.
#[test]
fn check_reference_empty_observer_is_an_input_error() {
    check_error(
        |r| {
            for k in ["Phi", "Fstar", "Mstar", "Gstar", "Bstar"] {
                r["observers"][2][k] = json!([]);
            }
        },
        &["$.observers[2]"],
    );
}

/// A trajectory value that is not finite at a time is an error of the reference file at
/// that value, naming the time; it is not a `--set` (there is none on the command line).
#[test]
fn check_reference_trajectory_not_finite_names_the_time() {
    let line = check_error(
        |r| r["trajectory"]["values"]["c"] = json!("5/(t - 1)"),
        &["$.trajectory.values.c", "not finite", "t = 1"],
    );
    has_not(&line, &["--set"]);
}

/// A reference entry that is not finite at a point of the trajectory is bad input (exit 2,
/// like a model entry), not a difference (exit 1).
#[test]
fn check_reference_entry_not_finite_is_an_input_error() {
    check_error(
        |r| r["observers"][0]["Phi"][1][0] = json!("sqrt(-c)"),
        &["$.observers[0].Phi[1][0]", "not finite"],
    );
}

/// Two reference observers with the same name make errata ambiguous: an input error, like two
/// faults with the same name in a model.
#[test]
fn check_reference_duplicate_observer_name() {
    check_error(
        |r| {
            let o1 = r["observers"][0].clone();
            r["observers"].as_array_mut().unwrap().push(o1);
        },
        &["$.observers[3]", "`O1`", "more than once"],
    );
}

/// `lda gains MODEL args… --format json`.
fn gains_json(args: &[&str]) -> Value {
    let mut all = vec!["gains", MODEL, "--format", "json"];
    all.extend_from_slice(args);
    let run = lda(&all);
    assert_status(&run, 0);
    serde_json::from_str(&run.stdout).expect("gains prints JSON")
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .map(|a| a.iter().filter_map(Value::as_f64).collect())
        .unwrap_or_default()
}

fn rel_close(a: f64, b: f64, rtol: f64) -> bool {
    (a - b).abs() <= rtol * a.abs().max(b.abs())
}

#[test]
fn gains_reproduce_eq_27() {
    let g = gains_json(&[]);
    let obs = &g["observers"];
    // O1: poles (−90)³ → T0 s³ + T1 s² + T2 s + 1 = (1 + s/90)³.
    let t = floats(&obs[0]["T"]);
    let want = [1.0 / 729_000.0, 3.0 / 8100.0, 3.0 / 90.0];
    assert!(
        t.iter().zip(want).all(|(a, b)| rel_close(*a, b, 1e-12)),
        "{t:?}"
    );
    assert_eq!(obs[0]["integral_row"], json!(2));
    let fb: Vec<Vec<f64>> = obs[0]["feedback"]
        .as_array()
        .unwrap()
        .iter()
        .map(floats)
        .collect();
    assert!(rel_close(fb[0][0], want[1] / want[0], 1e-12) && fb[0][1] == 0.0);
    assert!(
        rel_close(fb[1][0], want[2] / want[0], 1e-12) && rel_close(fb[1][1], 1.0 / want[0], 1e-12)
    );
    assert_eq!(fb[2], vec![0.0, 0.0]);
    // O2: printed gains → roots of 2.564e-4 s² + 0.033 s + 1 by the quadratic formula.
    let (a, b): (f64, f64) = (2.564e-4, 0.033);
    let disc = (b * b - 4.0 * a).sqrt();
    let mut want2 = [(-b - disc) / (2.0 * a), (-b + disc) / (2.0 * a)];
    want2.sort_by(f64::total_cmp);
    let mut got2: Vec<f64> = obs[1]["poles"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| floats(p)[0])
        .collect();
    got2.sort_by(f64::total_cmp);
    assert!(
        got2.iter().zip(want2).all(|(g, w)| rel_close(*g, w, 1e-9)),
        "{got2:?} vs {want2:?}"
    );
    // O3: w = T4 r with T4 = 100 → pole −100.
    assert_eq!(obs[2]["scheme"], json!("proportional"));
    assert!(rel_close(floats(&obs[2]["poles"][0])[0], -100.0, 1e-12));
}

#[test]
fn gains_from_complex_poles_and_from_gains() {
    let g = gains_json(&["--poles", "d1=-50+20i,-50-20i,-80"]);
    // (s² + 100 s + 2900)(s + 80) / (2900·80), constant term 1.
    let k = 2900.0 * 80.0;
    let want = [1.0 / k, 180.0 / k, (2900.0 + 8000.0) / k];
    let t = floats(&g["observers"][0]["T"]);
    assert!(
        t.iter().zip(want).all(|(a, b)| rel_close(*a, b, 1e-12)),
        "{t:?}"
    );
    // The printed (rounded) gains: each reported pole is a root of
    // T0 s³ + T1 s² + T2 s + 1, relative to the size of its terms.
    let t = [1.372e-6, 3.704e-4, 0.033, 1.0];
    let g = gains_json(&["--from-gains", "d1=1.372e-6,3.704e-4,0.033"]);
    let poles = g["observers"][0]["poles"].as_array().unwrap();
    assert_eq!(poles.len(), 3);
    for p in poles {
        let p = floats(p);
        let (mut re, mut im, mut size) = (0.0, 0.0, 0.0);
        let (mut pr, mut pi) = (1.0f64, 0.0f64); // p^i, from the constant term up
        for c in t.iter().rev() {
            re += c * pr;
            im += c * pi;
            size += c * (pr * pr + pi * pi).sqrt();
            (pr, pi) = (pr * p[0] - pi * p[1], pr * p[1] + pi * p[0]);
        }
        assert!(
            (re * re + im * im).sqrt() <= 1e-9 * size,
            "{p:?} is not a root"
        );
    }
}

#[test]
fn gains_errors() {
    let err = |args: &[&str], parts: &[&str]| {
        let mut all = vec!["gains", MODEL];
        all.extend_from_slice(args);
        let line = input_error(&lda(&all));
        has(&line, parts);
    };
    err(&["--poles", "d9=-1"], &["unknown fault `d9`"]);
    err(&["--poles", "d1=-90,-90"], &["fault d1", "3"]);
    err(
        &["--poles", "d1=-90,abc,-1"],
        &["--poles d1=-90,abc,-1", "abc"],
    );
    err(&["--poles", "d1=1,-2,-3"], &["fault d1"]);
    err(&["--poles", "d1=-1+2i,-1,-3"], &["fault d1"]);
    err(&["--poles=-90"], &["FAULT=LIST"]);
    err(&["--from-gains", "d3=x"], &["--from-gains d3=x"]);
}

#[test]
fn model_feedback_and_identification_fields_are_checked() {
    derive_error(
        |m| m["faults"][0]["gains"] = json!([1.0, 2.0, 3.0]),
        &["$.faults[0].gains", "not both"],
    );
    derive_error(
        |m| m["faults"][0]["poles"] = json!(["-1", "abc"]),
        &["$.faults[0].poles", "abc"],
    );
    derive_error(
        |m| m["faults"][2]["min_excitation"] = json!(-1.0),
        &["$.faults[2].min_excitation", "≥ 0"],
    );
    derive_error(
        |m| m["faults"][2]["excitation"] = json!("I +"),
        &["$.faults[2].excitation"],
    );
    derive_error(
        |m| m["signals"]["q3"]["derivative"] = json!("q3_dott"),
        &["$.signals.q3.derivative", "q3_dot"],
    );
    derive_error(
        |m| m["parameters"]["c"]["derivative"] = json!("q3_dot"),
        &["$.parameters.c.derivative", "constant"],
    );
    // The right number of poles, one unstable: wrong whatever the observer (a number that
    // does not fit the observer is a warning, tests/it/derive/feedback_fit.rs).
    derive_error(
        |m| m["faults"][0]["poles"] = json!([-90, 5, -90]),
        &["$.faults[0].poles", "Re ≥ 0"],
    );
}

#[test]
fn missing_signal_derivative_disables_the_correction_with_a_reason() {
    let (_t, path) = write_changed(servo(), "model.json", |m| {
        m["signals"]["q3_dot"]
            .as_object_mut()
            .map(|o| o.remove("derivative"));
    });
    let run = lda(&["derive", path.as_str(), "--format", "json"]);
    assert_status(&run, 0);
    let v: Value = serde_json::from_str(&run.stdout).expect("json");
    let c = &v["design"]["observers"][0]["correction"];
    assert_eq!(c["status"], json!("unavailable"));
    has(
        c["reason"].as_str().unwrap_or(""),
        &["q3_dot", "derivative"],
    );
}

/// `lda simulate` of the constant scenario changed by `change` (model path made absolute).
fn simulate_error(change: impl FnOnce(&mut Value), parts: &[&str]) {
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join(MODEL);
    let (_t, path) = write_changed(
        load("models/scenarios/paper-constant.json"),
        "s.json",
        |s| {
            s["model"] = json!(model.display().to_string());
            change(s);
        },
    );
    let out = Path::new(&path).with_file_name("out");
    let line = input_error(&lda(&["simulate", path.as_str(), "--out", &s(&out)]));
    has(&line, &[path.as_str()]);
    has(&line, parts);
}

#[test]
fn simulate_errors_name_the_file_and_path() {
    simulate_error(|s| s["duration"] = json!(-1.0), &["$.duration", "> 0"]);
    simulate_error(
        |s| s["faults"][1]["fault"] = json!("d7"),
        &["$.faults[1].fault", "unknown fault `d7`"],
    );
    simulate_error(|s| s["signals"]["q3"] = json!("sin(t"), &["$.signals.q3"]);
    simulate_error(
        |s| s["signals"]["q3"] = json!("sin(x)"),
        &["$.signals.q3", "`x`"],
    );
    simulate_error(
        |s| s["controller"]["kc"] = json!(3.0),
        &["$.controller.kc", "unstable"],
    );
    simulate_error(
        |s| s["sensors"] = json!({"a_g_dot": {"noise": 0.1}}),
        &["$.sensors.a_g_dot", "not an output"],
    );
    simulate_error(
        |s| s["plant_step"] = json!(0.01),
        &["$.plant_step", "sample interval"],
    );
}

/// `lda simulate --observers generated` on a scenario whose model differs from the one
/// compiled in, or whose discretisation differs, is refused with exit status 2.
#[test]
fn generated_observers_refuse_another_model() {
    let scratch = Scratch::new();
    let mut model = servo();
    model["parameters"]["R"]["value"] = json!(0.7);
    let m = scratch.json("other.json", &model);
    let mut sc = load("models/scenarios/paper-constant.json");
    sc["model"] = json!(m);
    sc["duration"] = json!(0.01);
    let path = scratch.json("s.json", &sc);
    let out = scratch.path("out");
    let run = lda(&[
        "simulate",
        &path,
        "--observers",
        "generated",
        "--out",
        &s(&out),
    ]);
    assert_eq!(run.status, Some(2), "{}", run.stderr);
    assert!(run.stdout.is_empty());
    has(
        run.stderr.trim(),
        &[
            "--observers generated",
            "models/servo.json",
            "other.json",
            "--observers runtime",
        ],
    );
    sc["model"] = json!(s(&Path::new(env!("CARGO_MANIFEST_DIR")).join(MODEL)));
    sc["observer_substeps"] = json!(2);
    let path = scratch.json("s2.json", &sc);
    let run = lda(&[
        "simulate",
        &path,
        "--observers",
        "generated",
        "--out",
        &s(&out),
    ]);
    assert_eq!(run.status, Some(2), "{}", run.stderr);
    has(run.stderr.trim(), &["observer_substeps is 2", "take 1"]);
}

/// `lda derive --emit rust` prints the module the macro emits, formatted Rust that parses.
#[test]
fn derive_emit_rust_prints_the_generated_module() {
    let run = lda(&["derive", MODEL, "--emit", "rust"]);
    assert_eq!(run.status, Some(0), "{}", run.stderr);
    for want in [
        "pub mod servo",
        "use ::lda_kernel as kernel;",
        "pub type Bank = kernel::Bank<Real, Cores>;",
        "pub type D1 = kernel::Bank<Real, d1::Core>;",
        "impl kernel::Observers<Real> for Cores",
        "impl kernel::Frame<Real> for Frame",
        "include_bytes!",
    ] {
        assert!(run.stdout.contains(want), "missing `{want}`");
    }
    // The stepping, the window, RK4 and the law are the kernel's, not copies.
    for copied in ["fn rk4", "fn lagrange", "fn piece", "struct Estimator"] {
        assert!(
            !run.stdout.contains(copied),
            "the module defines `{copied}`"
        );
    }
    // Formatted: no line of code of the token dump's length; and short enough to review.
    // (The doc comments hold the contract's tables, whose rows are as long as they are.)
    let code: Vec<&str> = run
        .stdout
        .lines()
        .filter(|l| !l.trim_start().starts_with("//"))
        .collect();
    assert!(code.iter().all(|l| l.chars().count() <= 120));
    assert!(code.len() <= 700, "{} lines of code", code.len());
    let bad = lda(&[
        "derive",
        "lda-macros/tests/models/undetectable.json",
        "--emit",
        "rust",
    ]);
    assert_eq!(bad.status, Some(2));
    has(
        bad.stderr.trim(),
        &["undetectable.json", "fault `d2` has no observer"],
    );
}

/// A servo log with the columns of models/mappings/servo-columns.json: `rows` samples at
/// 20 kHz of a smooth trajectory with speed reversals, `edit` applied to each line's fields.
fn servo_log(scratch: &Scratch, rows: usize, edit: impl Fn(usize, &mut Vec<String>)) -> String {
    let mut text = String::from("t,a_g,a_m_dot,I,u,q1,q1_dot,q3,q3_dot\n");
    for k in 0..rows {
        let t = k as f64 / 20_000.0;
        let v = [
            t,
            (0.5 * t).sin(),
            50.0 * (0.5 * t).cos() + 20.0 * (40.0 * t).sin(),
            6.8 * (3.0 * t).cos(),
            0.3 * (2.0 * t).sin(),
            (0.2 * t).sin(),
            0.2 * (0.2 * t).cos(),
            t.sin(),
            t.cos(),
        ];
        let mut fields: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
        edit(k, &mut fields);
        text += &(fields.join(",") + "\n");
    }
    scratch.text("log.csv", &text)
}

#[test]
fn replay_runs_generated_and_runtime_observers_to_the_same_bits() {
    let scratch = Scratch::new();
    let log = servo_log(&scratch, 4000, |_, _| {});
    let map = "models/mappings/servo-columns.json";
    let mut files = Vec::new();
    for obs in ["runtime", "generated"] {
        let out = s(&scratch.path(obs));
        let run = lda(&[
            "replay",
            MODEL,
            &log,
            "--map",
            map,
            "--out",
            &out,
            "--observers",
            obs,
            "--variants",
            "exact,drift_free",
            "--no-figures",
        ]);
        assert_status(&run, 0);
        has(&run.stdout, &["4000 samples", "0 gaps"]);
        files.push(std::fs::read_to_string(scratch.path(obs).join("estimates.csv")).expect("csv"));
    }
    assert_eq!(files[0], files[1], "generated and runtime estimates differ");
    let head = files[0].lines().next().unwrap_or("");
    has(
        head,
        &["size_exact_d1", "size_drift_free_d3", "start", "held"],
    );
}

#[test]
fn replay_errors_name_the_file_row_column_or_json_path() {
    let scratch = Scratch::new();
    let map = "models/mappings/servo-columns.json";
    let replay = |log: &str, map: &str| {
        let out = s(&scratch.path("out"));
        lda(&["replay", MODEL, log, "--map", map, "--out", &out])
    };
    // A time stamp that goes back, in row 101 (line 102).
    let log = servo_log(&scratch, 200, |k, f| {
        if k == 100 {
            f[0] = "0.001".into();
        }
    });
    let line = input_error(&replay(&log, map));
    has(&line, &[log.as_str(), "row 101", "goes back"]);
    // A column the mapping reads is not in the log.
    let log = scratch.text(
        "short.csv",
        "t,a_g,a_m_dot,u,q1,q1_dot,q3,q3_dot\n0,0,0,0,0,0,0,0\n",
    );
    has(
        &input_error(&replay(&log, map)),
        &["no column `I`", "a_m_dot"],
    );
    // Not a number.
    let log = servo_log(&scratch, 10, |k, f| {
        if k == 4 {
            f[3] = "n/a".into();
        }
    });
    has(
        &input_error(&replay(&log, map)),
        &["row 5", "column `I`", "`n/a` is not a number"],
    );
    // A mapping that misnames an output, and one whose derivative's filter is negative.
    let mut m = load(map);
    m["outputs"]["a_gg"] = json!("a_g");
    let bad = scratch.json("bad.json", &m);
    has(
        &input_error(&replay(&log, &bad)),
        &["bad.json", "$.outputs.a_gg", "did you mean `a_g`?"],
    );
    let mut m = load(map);
    m["signals"]["q3_ddot"]["filter_s"] = json!(-1.0);
    let bad = scratch.json("bad2.json", &m);
    has(
        &input_error(&replay(&log, &bad)),
        &["$.signals.q3_ddot.filter_s", "≥ 0"],
    );
    // The log inside the folder the replay would replace.
    let out = s(&scratch.path("inside"));
    std::fs::create_dir_all(&out).expect("dir");
    let inside = format!("{out}/log.csv");
    std::fs::copy(&log, &inside).expect("copy");
    let run = lda(&["replay", MODEL, &inside, "--map", map, "--out", &out]);
    has(&input_error(&run), &["inside the output folder"]);
    assert!(Path::new(&inside).exists(), "the log was deleted");
    // A log of no known format.
    let other = scratch.text("log.txt", "t\n0\n");
    has(
        &input_error(&replay(&other, map)),
        &["log.txt", ".csv, .parquet or .mcap"],
    );
}

#[test]
fn another_kind_of_lda_file_given_as_a_model_says_which_command_reads_it() {
    // (file, its top-level field that a model does not have, the command to suggest)
    let cases = [
        (
            "models/scenarios/dc-motor.json",
            "$.model",
            "lda simulate models/scenarios/dc-motor.json --out DIR",
        ),
        (
            "models/servo.paper.json",
            "$.model",
            "lda check MODEL --reference models/servo.paper.json",
        ),
        (
            "models/campaigns/servo-encoder-4khz.json",
            "$.scenario",
            "lda campaign models/campaigns/servo-encoder-4khz.json --out DIR",
        ),
        (
            "models/sensors/servo-realistic.json",
            "$.sensors",
            "lda robustness MODEL --sensors models/sensors/servo-realistic.json",
        ),
        (
            "models/mappings/servo-trace.json",
            "$.time",
            "lda replay --map models/mappings/servo-trace.json MODEL LOG",
        ),
    ];
    for (file, path, command) in cases {
        let line = derive_path_error(file);
        has(&line, &[file, path, "this is not a model file", command]);
        // The schema's list of model fields says nothing useful here.
        has_not(&line, &["expected one of"]);
    }
}

#[test]
fn a_fault_without_feedback_says_where_to_put_how_many_poles() {
    // The motor of models/README.md without its poles: an order-1 observer whose fault enters
    // row v = 1 takes v + 1 = 2 poles (eq. 20), or 1 (the proportional scheme, eq. 24).
    let scratch = Scratch::new();
    let mut model = load("models/motor/model.json");
    model["faults"][0]
        .as_object_mut()
        .expect("fault")
        .remove("poles");
    let model_path = scratch.json("motor.json", &model);
    let mut scenario = load("models/motor/scenario.json");
    scenario["model"] = json!("motor.json");
    let scenario_path = scratch.json("scenario.json", &scenario);
    let out = scratch.path("out").display().to_string();
    let line = input_error(&lda(&["simulate", &scenario_path, "--out", &out]));
    has(
        &line,
        &[
            &model_path,
            "$.faults[0]",
            "no `poles` or `gains`",
            "needs 1 pole (proportional, eq. 24) or 2 (integral, eq. 20)",
            "\"poles\": [-20, -25]",
        ],
    );
}
