//! The examples in the documentation work as documented.

use std::path::Path;
use std::process::Command;

fn json_blocks(markdown: &str) -> Vec<String> {
    markdown
        .split("```json\n")
        .skip(1)
        .filter_map(|b| b.split("```").next().map(str::to_string))
        .collect()
}

#[test]
fn the_model_readme_example_derives_the_observer_computed_by_hand() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let readme = std::fs::read_to_string(root.join("models/README.md")).expect("models/README.md");
    let example = json_blocks(&readme)
        .into_iter()
        .find(|b| b.contains("\"name\": \"motor\""))
        .expect("the motor example");
    let dir = tempfile::tempdir().expect("temp dir");
    let file = dir.path().join("motor.json");
    std::fs::write(&file, example).expect("write");
    let out = Command::new(env!("CARGO_BIN_EXE_lda"))
        .args(["derive", &file.display().to_string(), "--format", "json"])
        .output()
        .expect("run lda");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    let o = &r["observers"][0];
    // By hand, with F = [[0, k/J], [−k/L, −R/L]] and y = w: order 1 fails (e1·F = [0, k/J]);
    // order 2 gives φ2 = [R/L, k/J], m1 = −R/L, m2 = −k²/(J L), G* = [0, k/(J L)].
    let (j, k, l, r_) = (0.001, 0.04, 0.0005, 0.5);
    let want_phi = [[1.0, 0.0], [r_ / l, k / j]];
    let want_m = [-r_ / l, -k * k / (j * l)];
    assert_eq!(o["order"], 2);
    for i in 0..2 {
        for c in 0..2 {
            let got = o["Phi"][i][c].as_f64().expect("number");
            assert!((got - want_phi[i][c]).abs() <= 1e-12 * want_phi[i][c].abs().max(1.0));
        }
        let got = o["Mstar"][i][0].as_f64().expect("number");
        assert!((got - want_m[i]).abs() <= 1e-12 * want_m[i].abs());
    }
    let g = o["Gstar"][1][0].as_f64().expect("number");
    assert!((g - k / (j * l)).abs() <= 1e-12 * k / (j * l));
    assert_eq!(o["nonlinear"][0]["status"], "admissible");
}
