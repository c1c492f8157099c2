//! The decomposition of a model into independent parts before synthesis (`lda_synth::synth::decompose`).
//!
//! - The coupling graph's components on small hand-made models: each kind of edge (F, B, an
//!   output of two states, a fault column, a fault's law, an unknown input) merges its parts.
//! - Six servos side by side (`tests/support/src/servos.rs`) have, joint by joint, the servo's
//!   observers: orders 3, 2, 1 and its Φ, N, M* at that joint's states and outputs, zeros
//!   elsewhere, to [`RTOL`] relative to the largest entry of the servo's matrix.
//! - A fault whose column touches two joints merges them: it is synthesised on the merged part,
//!   and the untouched joint keeps its own part and its observers.
//! - On every model of `models/` and on the servos side by side, the decomposed synthesis
//!   gives the undecomposed one's results: orders, Φ, N, M*, terms and reasons.

use lda_test_support::servos;

use faer::Mat;
use lda_synth::model::parts::{parts, Part};
use lda_synth::synth::{synthesize_whole, Why};
use lda_synth::{synthesize_all, Evaluated, Model, NoObserver, Observer, Tolerances};
use std::path::{Path, PathBuf};

/// Relative tolerance of a joint's matrices against the single servo's: the same numbers
/// computed on the same part agree to rounding; 1e-9 is the eq. 8 acceptance level.
const RTOL: f64 = 1e-9;

fn models_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../models")
}

fn servo_text() -> String {
    let path = models_dir().join("servo.json");
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn model(text: &str, file: &str) -> (Model, Evaluated) {
    let m = Model::from_json_str(text, file).unwrap_or_else(|e| panic!("{e}"));
    let ev = m
        .evaluate(&m.default_point())
        .unwrap_or_else(|e| panic!("{e}"));
    (m, ev)
}

fn servos(joints: usize) -> (Model, Evaluated) {
    let text = servos::side_by_side(&servo_text(), joints);
    model(&text, &format!("servo{joints}.json"))
}

fn observers(results: &[Result<Observer, NoObserver>]) -> Vec<&Observer> {
    results
        .iter()
        .map(|r| r.as_ref().unwrap_or_else(|e| panic!("{e}")))
        .collect()
}

fn largest(m: &Mat<f64>) -> f64 {
    let mut big = 0.0f64;
    for j in 0..m.ncols() {
        for i in 0..m.nrows() {
            big = big.max(m[(i, j)].abs());
        }
    }
    big
}

/// `got` (k × wide) against `want` (k × narrow) placed at columns `at`, zeros elsewhere, to
/// RTOL times the largest entry of `want`.
fn assert_embedded(got: &Mat<f64>, want: &Mat<f64>, at: &[usize], what: &str) {
    assert_eq!(got.nrows(), want.nrows(), "{what}: rows");
    let scale = largest(want);
    for j in 0..got.ncols() {
        let local = at.iter().position(|&c| c == j);
        for i in 0..got.nrows() {
            let w = local.map_or(0.0, |l| want[(i, l)]);
            assert!(
                (got[(i, j)] - w).abs() <= RTOL * scale,
                "{what}[{i}][{j}] = {:e}, want {w:e}",
                got[(i, j)]
            );
        }
    }
}

fn row(v: &[f64]) -> Mat<f64> {
    Mat::from_fn(1, v.len(), |_, j| v[j])
}

#[test]
fn six_servos_have_six_parts_each_with_the_servo_observers() {
    let (one, one_ev) = model(&servo_text(), "servo.json");
    let single = synthesize_all(&one, &one_ev, &Tolerances::default());
    let single = observers(&single);
    let (six, six_ev) = servos(6);
    let found = parts(&six);
    assert_eq!(found.len(), 6);
    for (j, part) in found.iter().enumerate() {
        let want = Part {
            states: (5 * j..5 * j + 5).collect(),
            outputs: (3 * j..3 * j + 3).collect(),
            faults: (3 * j..3 * j + 3).collect(),
            unknown_inputs: Vec::new(),
        };
        assert_eq!(part, &want, "joint {j}");
    }
    let results = synthesize_all(&six, &six_ev, &Tolerances::default());
    let all = observers(&results);
    for (j, part) in found.iter().enumerate() {
        for (f, s) in single.iter().enumerate() {
            let o = all[3 * j + f];
            let what = format!("{} of joint {j}", six.faults[3 * j + f].name);
            assert_eq!((o.fault, o.order), (3 * j + f, [3, 2, 1][f]), "{what}");
            assert_eq!(o.order, s.order, "{what}");
            assert_embedded(&o.phi, &s.phi, &part.states, &format!("Φ {what}"));
            assert_embedded(&o.mstar, &s.mstar, &part.outputs, &format!("M* {what}"));
            assert_embedded(&row(&o.n), &row(&s.n), &part.outputs, &format!("N {what}"));
            assert_eq!(o.entry_row, s.entry_row, "{what}");
        }
    }
}

/// Three servos whose first two share fault d3_0, entering both currents.
fn coupled_servos() -> (Model, Evaluated) {
    let text = servos::side_by_side(&servo_text(), 3);
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{e}"));
    let n = 15;
    let column: Vec<serde_json::Value> = (0..n)
        .map(|i| serde_json::Value::from(if i == 4 || i == 9 { 1.0 } else { 0.0 }))
        .collect();
    let d3 = &mut v["faults"][2];
    assert_eq!(d3["name"], "d3_0");
    d3.as_object_mut()
        .unwrap_or_else(|| panic!("fault object"))
        .remove("enters");
    d3["column"] = serde_json::Value::from(column);
    model(&v.to_string(), "coupled.json")
}

#[test]
fn a_fault_on_two_joints_is_synthesised_on_their_merged_part() {
    let (m, ev) = coupled_servos();
    let found = parts(&m);
    assert_eq!(found.len(), 2, "{found:?}");
    assert_eq!(found[0].states, (0..10).collect::<Vec<_>>());
    assert_eq!(found[0].outputs, (0..6).collect::<Vec<_>>());
    assert_eq!(found[0].faults, (0..6).collect::<Vec<_>>());
    assert_eq!(found[1].states, (10..15).collect::<Vec<_>>());
    let tol = Tolerances::default();
    let results = synthesize_all(&m, &ev, &tol);
    // d3_1 enters I_1 as d3_0 does: its observer must tell them apart through I_0, so it is
    // one of the merged part, reaching both joints and not the third.
    let o = results[5].as_ref().unwrap_or_else(|e| panic!("d3_1: {e}"));
    let touches = |cols: std::ops::Range<usize>| {
        cols.into_iter()
            .any(|c| (0..o.order).any(|i| o.phi[(i, c)] != 0.0))
    };
    assert!(touches(0..5) && touches(5..10), "Φ of d3_1 = {:?}", o.phi);
    assert!(!touches(10..15), "Φ of d3_1 reaches the third joint");
    // Each fault has the undecomposed synthesis's observer, or none as it has none.
    for (i, got) in results.iter().enumerate() {
        let whole = synthesize_whole(&m, &ev, i, &tol);
        assert_same_observer(got, &whole, &m.faults[i].name, RTOL);
    }
    // The third joint is untouched: the servo's observers.
    let third = observers(&results[6..]);
    assert_eq!(third.iter().map(|o| o.order).collect::<Vec<_>>(), [3, 2, 1]);
}

/// The same observer (orders, Φ, N, M*, terms, reconstructed states and chosen rows), or no
/// observer for both; Φ, N and M* to `rtol` relative to their largest entry (0: identical).
fn assert_same_observer(
    got: &Result<Observer, NoObserver>,
    want: &Result<Observer, NoObserver>,
    what: &str,
    rtol: f64,
) {
    let (o, w) = match (got, want) {
        (Ok(o), Ok(w)) => (o, w),
        (Err(_), Err(_)) => return,
        _ => panic!("{what}: decomposed {got:?}, whole {want:?}"),
    };
    assert_eq!((o.fault, o.order), (w.fault, w.order), "{what}");
    let close = |a: &Mat<f64>, b: &Mat<f64>, name: &str| {
        assert_eq!(
            (a.nrows(), a.ncols()),
            (b.nrows(), b.ncols()),
            "{what}: {name}"
        );
        let scale = largest(b);
        for j in 0..a.ncols() {
            for i in 0..a.nrows() {
                let d = (a[(i, j)] - b[(i, j)]).abs();
                assert!(
                    d <= rtol * scale,
                    "{what}: {name}[{i}][{j}] = {:e}, whole {:e}",
                    a[(i, j)],
                    b[(i, j)]
                );
            }
        }
    };
    close(&o.phi, &w.phi, "Φ");
    close(&o.mstar, &w.mstar, "M*");
    close(&row(&o.n), &row(&w.n), "N");
    assert_eq!(o.entry_row, w.entry_row, "{what}");
    let fv_close = (o.fv - w.fv).abs() <= rtol * w.fv.abs();
    assert!(fv_close, "{what}: f_v {} against {}", o.fv, w.fv);
    assert_eq!(
        (&o.sees, &o.blind, &o.outputs, o.sparsest_of),
        (&w.sees, &w.blind, &w.outputs, w.sparsest_of),
        "{what}: seen and blind faults, outputs, choice"
    );
    let statuses = |o: &Observer| -> Vec<_> {
        o.nonlinear
            .iter()
            .map(|t| (t.row, t.status, t.depends_on.clone(), t.missing.clone()))
            .collect()
    };
    assert_eq!(statuses(o), statuses(w), "{what}: terms");
    let states =
        |o: &Observer| -> Vec<usize> { o.reconstruction.iter().map(|r| r.state).collect() };
    assert_eq!(states(o), states(w), "{what}: reconstructed states");
    if rtol == 0.0 {
        assert_eq!(
            o.reconstruction, w.reconstruction,
            "{what}: reconstructions"
        );
        assert_eq!(o.annihilated_by_choice, w.annihilated_by_choice, "{what}");
        assert_eq!(
            (o.null_dim, o.feasible_dim),
            (w.null_dim, w.feasible_dim),
            "{what}"
        );
    }
}

#[test]
fn every_model_file_synthesises_as_the_whole_model_does() {
    let mut files: Vec<PathBuf> = std::fs::read_dir(models_dir())
        .unwrap_or_else(|e| panic!("models/: {e}"))
        .filter_map(|e| e.ok().map(|e| e.path()))
        // `*.paper.json` are reference observers (models/README.md), not models.
        .filter(|p| {
            let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
            name.ends_with(".json") && !name.ends_with(".paper.json")
        })
        .collect();
    files.sort();
    assert!(files.len() >= 5, "{files:?}");
    let tol = Tolerances::default();
    for path in files {
        let m = Model::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
        let ev = m
            .evaluate(&m.default_point())
            .unwrap_or_else(|e| panic!("{e}"));
        let results = synthesize_all(&m, &ev, &tol);
        for (i, got) in results.iter().enumerate() {
            let whole = synthesize_whole(&m, &ev, i, &tol);
            let what = format!("{}: {}", path.display(), m.faults[i].name);
            assert_same_observer(got, &whole, &what, 0.0);
            // The reasons too, where there is no observer.
            if let (Err(a), Err(b)) = (got, &whole) {
                assert_eq!(a, b, "{what}");
            }
        }
    }
}

#[test]
fn six_servos_synthesise_as_the_whole_model_does() {
    // The whole model's synthesis takes the 2^12 choices of B rows; run once, here.
    let (m, ev) = servos(6);
    let tol = Tolerances::default();
    let results = synthesize_all(&m, &ev, &tol);
    for (i, got) in results.iter().enumerate() {
        let whole = synthesize_whole(&m, &ev, i, &tol);
        assert_same_observer(got, &whole, &m.faults[i].name, RTOL);
    }
}

#[test]
fn sensor_faults_and_pinned_outputs_stay_with_their_joint() {
    // Two servos, each with a bias fault of its current sensor (models/servo-current-bias.json);
    // the second joint's d1 pinned to its gear angle and motor speed.
    let path = models_dir().join("servo-current-bias.json");
    let one = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let text = servos::side_by_side(&one, 2);
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{e}"));
    let faults = v["faults"]
        .as_array_mut()
        .unwrap_or_else(|| panic!("faults"));
    let d1 = faults.len() / 2;
    assert_eq!(faults[d1]["name"], "d1_1");
    faults[d1]["outputs"] = serde_json::json!(["a_g_1", "a_m_dot_1"]);
    let (m, ev) = model(&v.to_string(), "bias2.json");
    let found = parts(&m);
    assert_eq!(found.len(), 2, "{found:?}");
    let bias = |j: usize| {
        m.fault_index(&format!("d_I_{j}"))
            .unwrap_or_else(|| panic!("d_I_{j}"))
    };
    assert!(found[0].faults.contains(&bias(0)) && found[1].faults.contains(&bias(1)));
    let tol = Tolerances::default();
    let results = synthesize_all(&m, &ev, &tol);
    for (i, got) in results.iter().enumerate() {
        let whole = synthesize_whole(&m, &ev, i, &tol);
        assert_same_observer(got, &whole, &m.faults[i].name, RTOL);
    }
    let pinned = results[d1].as_ref().unwrap_or_else(|e| panic!("d1_1: {e}"));
    let pin = ["a_g_1", "a_m_dot_1"];
    assert!(pinned
        .outputs
        .iter()
        .all(|&o| pin.contains(&m.outputs[o].as_str())));
}

/// Five states in three groups: x1–x2 (F), x3–x4 (B: sign(x4) in row 3), x5 alone; one
/// output and one fault on each group. `over` (a JSON object) adds or replaces fields.
fn small(over: &str) -> Model {
    let base = r#"{
        "name": "groups",
        "states": [{"name": "x1"}, {"name": "x2"}, {"name": "x3"}, {"name": "x4"}, {"name": "x5"}],
        "outputs": ["x1", "x3", "x5"],
        "parameters": {"k": {"value": 2}},
        "F": [[0, 1, 0, 0, 0], ["-k", 0, 0, 0, 0], [0, 0, -1, 0, 0], [0, 0, 0, -1, 0], [0, 0, 0, 0, -1]],
        "B": [0, 0, "sign(x4)", 0, 0],
        "faults": [
            {"name": "d1", "enters": "x2", "size": "s1", "regressor": "1"},
            {"name": "d2", "enters": "x4", "size": "s2", "regressor": "1"},
            {"name": "d3", "enters": "x5", "size": "s3", "regressor": "1"}
        ]
    }"#;
    let parse = |t: &str| -> serde_json::Value {
        serde_json::from_str(t).unwrap_or_else(|e| panic!("{e}: {t}"))
    };
    let mut v = parse(base);
    if let (Some(obj), serde_json::Value::Object(over)) = (v.as_object_mut(), parse(over)) {
        obj.extend(over);
    }
    Model::from_json_str(&v.to_string(), "groups.json").unwrap_or_else(|e| panic!("{e}"))
}

fn states_of(m: &Model) -> Vec<Vec<usize>> {
    parts(m).into_iter().map(|p| p.states).collect()
}

#[test]
fn the_parts_are_the_connected_components_of_the_coupling_graph() {
    let m = small("{}");
    let want = vec![
        Part {
            states: vec![0, 1],
            outputs: vec![0],
            faults: vec![0],
            unknown_inputs: vec![],
        },
        Part {
            states: vec![2, 3],
            outputs: vec![1],
            faults: vec![1],
            unknown_inputs: vec![],
        },
        Part {
            states: vec![4],
            outputs: vec![2],
            faults: vec![2],
            unknown_inputs: vec![],
        },
    ];
    assert_eq!(parts(&m), want);
    // An unknown input on x1 belongs to the first part and couples nothing.
    let w = small(r#"{"unknown_inputs": [{"name": "w", "enters": "x1"}]}"#);
    assert_eq!(parts(&w)[0].unknown_inputs, vec![0]);
    assert_eq!(states_of(&w).len(), 3);
}

#[test]
fn each_kind_of_coupling_merges_parts() {
    let merged = |extra: &str, want: Vec<Vec<usize>>, what: &str| {
        assert_eq!(states_of(&small(extra)), want, "{what}");
    };
    // An output measuring x2 + x5.
    merged(
        r#"{"outputs": ["x1", "x3", "x5", "s"],
           "C": [[1, 0, 0, 0, 0], [0, 0, 1, 0, 0], [0, 0, 0, 0, 1], [0, 1, 0, 0, 1]]}"#,
        vec![vec![0, 1, 4], vec![2, 3]],
        "output of a sum",
    );
    // A fault column on x1 and x3.
    merged(
        r#"{"faults": [
            {"name": "d1", "column": [1, 0, 1, 0, 0], "size": "s1", "regressor": "1"}]}"#,
        vec![vec![0, 1, 2, 3], vec![4]],
        "fault column",
    );
    // A fault entering x5 whose regressor depends on x1.
    merged(
        r#"{"faults": [
            {"name": "d1", "enters": "x5", "size": "s1", "regressor": "sign(x1)"}]}"#,
        vec![vec![0, 1, 4], vec![2, 3]],
        "fault law",
    );
    // An unknown input on x4 and x5.
    merged(
        r#"{"unknown_inputs": [{"name": "w", "column": [0, 0, 0, 1, 1]}]}"#,
        vec![vec![0, 1], vec![2, 3, 4]],
        "unknown input",
    );
    // A term of B in row 1 depending on x5 (through a named expression).
    merged(
        r#"{"expressions": {"e5": {"expr": "x5^3"}}, "B": ["e5", 0, "sign(x4)", 0, 0]}"#,
        vec![vec![0, 1, 4], vec![2, 3]],
        "term of B",
    );
    // F(5, 3) ≠ 0 (only in one direction).
    merged(
        r#"{"F": [[0, 1, 0, 0, 0], ["-k", 0, 0, 0, 0], [0, 0, -1, 0, 0], [0, 0, 0, -1, 0], [0, 0, "k", 0, -1]]}"#,
        vec![vec![0, 1], vec![2, 3, 4]],
        "entry of F",
    );
}

#[test]
fn a_part_without_an_observer_gives_its_reasons_in_the_whole_model_numbering() {
    // Two copies of an oscillator whose term sign(x3) of row 2 is blocking (see the unit
    // tests of synth.rs), side by side: the second copy's reasons name row 5 and x6.
    let json = r#"{
        "name": "blocking2",
        "states": [{"name": "x1"}, {"name": "x2"}, {"name": "x3"}, {"name": "x4"}, {"name": "x5"}, {"name": "x6"}],
        "outputs": ["x1", "x4"],
        "F": [[0, 1, 0, 0, 0, 0], [-1, 0, 0, 0, 0, 0], [1, 0, -1, 0, 0, 0],
              [0, 0, 0, 0, 1, 0], [0, 0, 0, -1, 0, 0], [0, 0, 0, 1, 0, -1]],
        "B": [0, "sign(x3)", 0, 0, "sign(x6)", 0],
        "faults": [
            {"name": "d1", "enters": "x1", "size": "s1", "regressor": "1"},
            {"name": "d2", "enters": "x4", "size": "s2", "regressor": "1"}
        ]
    }"#;
    let (m, ev) = model(json, "blocking2.json");
    assert_eq!(states_of(&m), vec![vec![0, 1, 2], vec![3, 4, 5]]);
    let results = synthesize_all(&m, &ev, &Tolerances::default());
    let Err(e) = &results[1] else {
        panic!("d2 has an observer")
    };
    assert_eq!(e.fault, 1);
    // Tried up to the part's three states, not the model's six.
    assert_eq!(e.attempts.len(), 3, "{e}");
    let blocking = e.attempts[1].reasons.iter().find_map(|w| match w {
        Why::Blocking { row, states } => Some((*row, states.clone())),
        _ => None,
    });
    assert_eq!(blocking, Some((4, vec!["x6".to_string()])), "{e}");
}
