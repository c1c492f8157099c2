//! Plant–model mismatch, visible and not hidden: the section-5 servo run with a plant 10 %
//! stiffer (c = 5.5 N·m/rad) than the observers' model (c = 5) moves the estimates, and the
//! run's own account (`summary.txt`, `metrics.json`, the printed summary) says so; the same
//! run without the mismatch says nothing of the kind. And a plant of another model file,
//! wired by name.

use crate::cli;

use cli::{describe, lda, load, s, Scratch};
use serde_json::{json, Value};

/// paper-constant shortened to 8 s, its faults moved into them (d1 1–4 s, d2 3–6 s, d3
/// 5–8 s), the exact observers only, the model by its absolute path.
fn short_scenario() -> Value {
    let mut v = load("models/scenarios/paper-constant.json");
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    v["model"] = json!(s(&root.join("models/servo.json")));
    v["duration"] = json!(8.0);
    v["variants"] = json!(["exact"]);
    for (f, (a, b)) in [(1.0, 4.0), (3.0, 6.0), (5.0, 8.0)].iter().enumerate() {
        v["faults"][f]["start"] = json!(a);
        v["faults"][f]["end"] = json!(b);
    }
    v
}

/// Run `scenario` with the generated observers; (metrics.json, summary.txt, stdout).
fn simulate(dir: &Scratch, name: &str, scenario: &Value) -> (Value, String, String) {
    let file = dir.json(&format!("{name}.json"), scenario);
    let out = dir.path(name);
    let run = lda(&[
        "simulate",
        &file,
        "--out",
        &s(&out),
        "--observers",
        "generated",
    ]);
    assert_eq!(run.status, Some(0), "{}", describe(&run));
    // In a pipe, no progress bar: stderr stays empty.
    assert!(run.stderr.is_empty(), "{}", describe(&run));
    let text =
        |f: &str| std::fs::read_to_string(out.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
    let metrics = serde_json::from_str(&text("metrics.json")).unwrap_or_else(|e| panic!("{e}"));
    (metrics, text("summary.txt"), run.stdout)
}

fn array(v: &mut Value) -> &mut Vec<Value> {
    v.as_array_mut().unwrap_or_else(|| panic!("not an array"))
}

fn rms_rel(m: &Value, fault: &str) -> f64 {
    m["variants"]["exact"][fault]["rms_rel"]
        .as_f64()
        .unwrap_or_else(|| panic!("no rms_rel of {fault}: {m}"))
}

#[test]
fn a_stiffer_plant_moves_the_estimates_and_the_run_says_so() {
    let dir = Scratch::new();
    let nominal = short_scenario();
    let mut stiff = nominal.clone();
    stiff["plant"] = json!({ "parameters": { "c": 5.5 } });
    let (m0, sum0, out0) = simulate(&dir, "nominal", &nominal);
    let (m1, sum1, out1) = simulate(&dir, "stiff", &stiff);
    // Said: in the summary printed and written, and in metrics.json with the numbers.
    for text in [&sum1, &out1] {
        assert!(
            text.contains("PLANT–MODEL MISMATCH: c = 5.5 in the plant, 5 in the model (+10.0 %)"),
            "{text}"
        );
    }
    let c = &m1["mismatch"]["parameters"][0];
    assert_eq!(
        (c["name"].as_str(), c["model"].as_f64(), c["plant"].as_f64()),
        (Some("c"), Some(5.0), Some(5.5))
    );
    assert!(
        (c["relative"].as_f64().unwrap_or(0.0) - 0.1).abs() < 1e-12,
        "{c}"
    );
    for (m, text) in [(&m0, &sum0), (&m0, &out0)] {
        assert!(!text.contains("MISMATCH"), "{text}");
        assert!(m.get("mismatch").is_none(), "{m}");
    }
    // Moved: c enters O1 (through c·i_g/H, c·i_g²/H) and O2 (c/J, c·i_g/J); O3 does not
    // contain c. The nominal estimates are within 0.1 % (the section-5 accuracy at 20 kHz).
    for f in ["d1", "d2"] {
        let (a, b) = (rms_rel(&m0, f), rms_rel(&m1, f));
        eprintln!("{f}: rms_rel {a:.3e} with the model's c, {b:.3e} with c + 10 %");
        assert!(a < 1e-3, "{f}: nominal rms_rel {a}");
        assert!(
            b > 10.0 * a && b > 1e-2,
            "{f}: rms_rel {a} nominal, {b} with c + 10 %"
        );
    }
}

#[test]
fn a_plant_of_another_model_file_is_wired_by_name() {
    // The servo with an extra, unmodelled state: a first-order lag of the amplifier,
    // k_u u → V with V̇ = (k_u u − V)/T_a, so the armature sees V instead of k_u u; T_a =
    // 0.1 ms, a tenth of the armature's L/R and twice the plant step (RK4 stays stable).
    let dir = Scratch::new();
    let mut plant = load("models/servo.json");
    array(&mut plant["states"]).push(json!({ "name": "V", "unit": "V", "value": 5.4 }));
    plant["parameters"]["T_a"] = json!({ "value": 1e-4 });
    let rows = array(&mut plant["F"]);
    for r in rows.iter_mut() {
        array(r).push(json!(0));
    }
    rows[4][5] = json!("1/L");
    rows.push(json!([0, 0, 0, 0, 0, "-1/T_a"]));
    plant["G"] = json!([[0], [0], [0], [0], [0], ["k_u/T_a"]]);
    array(&mut plant["B"]).push(json!(0));
    // The plant's model is read, not analysed: its faults keep the servo's feedback.
    let plant_file = dir.json("servo-lag.json", &plant);
    let mut sc = short_scenario();
    sc["plant"] = json!({ "model": plant_file });
    sc["initial_state"]["V"] = json!(5.4);
    let (m, summary, _) = simulate(&dir, "lag", &sc);
    assert!(
        summary.contains("the plant is another model") && summary.contains("unmodelled states V"),
        "{summary}"
    );
    assert_eq!(m["mismatch"]["unmodelled_states"], json!(["V"]));
    // The lag acts on O3 as an input error k_u(u − V)/L ≈ k_u T_a u̇/L, small against the
    // fault dR·I/L on this trajectory; O1, O2 do not see u. Every fault is still identified.
    for f in ["d1", "d2", "d3"] {
        assert!(rms_rel(&m, f) < 1e-2, "{f}: {}", rms_rel(&m, f));
    }
    // A plant without an output of the model is refused, naming it.
    let mut blind = plant.clone();
    blind["outputs"] = json!(["a_g", "I"]);
    let blind_file = dir.json("blind.json", &blind);
    sc["plant"] = json!({ "model": blind_file });
    let file = dir.json("blind-scenario.json", &sc);
    let run = lda(&["simulate", &file, "--out", &s(&dir.path("blind-out"))]);
    assert_eq!(run.status, Some(2), "{}", describe(&run));
    assert!(
        run.stderr.contains("$.plant.model") && run.stderr.contains("no output `a_m_dot`"),
        "{}",
        run.stderr
    );
}
