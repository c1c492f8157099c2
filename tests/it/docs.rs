//! The examples in the documentation work as documented.

use crate::cli::{assert_status, lda, s};
use std::path::Path;
use std::process::Command;

fn json_blocks(markdown: &str) -> Vec<String> {
    markdown
        .split("```json\n")
        .skip(1)
        .filter_map(|b| b.split("```").next().map(str::to_string))
        .collect()
}

/// The `motor` example of models/README.md, and the file it says it is.
fn motor_example(root: &Path) -> String {
    let readme = std::fs::read_to_string(root.join("models/README.md")).expect("models/README.md");
    json_blocks(&readme)
        .into_iter()
        .find(|b| b.contains("\"name\": \"motor\""))
        .expect("the motor example")
}

#[test]
fn the_model_readme_example_is_the_template_file_it_names() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let shown: serde_json::Value = serde_json::from_str(&motor_example(root)).expect("JSON");
    let file = std::fs::read_to_string(root.join("models/motor/model.json"))
        .expect("models/motor/model.json");
    let file: serde_json::Value = serde_json::from_str(&file).expect("JSON");
    assert_eq!(shown, file);
}

#[test]
fn the_model_readme_example_derives_the_observer_computed_by_hand() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().expect("temp dir");
    let file = dir.path().join("motor.json");
    std::fs::write(&file, motor_example(root)).expect("write");
    let run = lda(&["derive", &file.display().to_string(), "--format", "json"]);
    assert_status(&run, 0);
    let r: serde_json::Value = serde_json::from_str(&run.stdout).expect("JSON");
    let o = &r["observers"][0];
    // By hand, with F = [[−b/J, k/J], [−k/L, −R/L]], G = [0, 1/L]ᵀ and y = (w, I): order 1
    // with N = [1, 0] gives φ1 = e1, and φ1 F = m1 C (C = I) gives M* = [−b/J, k/J],
    // G* = φ1 G = 0; the fault enters row 1 with f_v = 1.
    let (j, b, k) = (0.001, 0.0001, 0.04);
    let want_m = [-b / j, k / j];
    assert_eq!(o["order"], 1);
    let num = |v: &serde_json::Value| v.as_f64().expect("number");
    assert_eq!((num(&o["Phi"][0][0]), num(&o["Phi"][0][1])), (1.0, 0.0));
    for (c, want) in want_m.iter().enumerate() {
        let got = num(&o["Mstar"][0][c]);
        assert!((got - want).abs() <= 1e-12 * want.abs(), "M*[{c}] = {got}");
    }
    assert_eq!(num(&o["Gstar"][0][0]), 0.0);
    assert_eq!(o["nonlinear"][0]["status"], "admissible");
}

#[test]
fn the_model_readme_example_simulates_as_written() {
    // The command models/README.md gives, run from the repository's root.
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().expect("temp dir");
    let out_dir = dir.path().join("motor-out");
    // `lda` runs from the repository's root.
    let run = lda(&[
        "simulate",
        "models/motor/scenario.json",
        "--out",
        &s(&out_dir),
    ]);
    assert_status(&run, 0);
    let metrics = std::fs::read_to_string(out_dir.join("metrics.json")).expect("metrics.json");
    let m: serde_json::Value = serde_json::from_str(&metrics).expect("JSON");
    // A constant friction change, measured by an order-1 observer from noiseless sensors:
    // within 1 % RMS of its size once settled.
    let rms = m["variants"]["exact"]["d"]["rms_rel"]
        .as_f64()
        .expect("rms_rel");
    assert!(rms < 0.01, "rms_rel {rms}");
}

/// The shell commands of the README's sections from `from` up to `to`, one per line.
fn readme_commands(from: &str, to: &str) -> Vec<String> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let readme = std::fs::read_to_string(root.join("README.md")).expect("README.md");
    let start = readme.find(from).expect("section");
    let end = readme[start..].find(to).map_or(readme.len(), |e| start + e);
    readme[start..end]
        .split("```sh\n")
        .skip(1)
        .filter_map(|b| b.split("```").next())
        .flat_map(|b| b.lines().map(|l| l.trim().to_string()))
        .filter(|l| !l.is_empty())
        .collect()
}

#[test]
fn the_readme_quick_start_and_own_motor_steps_run_verbatim() {
    let commands = readme_commands("## Quick start", "## Commands");
    // The quick start's three and the five steps' copy and four commands.
    assert_eq!(commands.len(), 8, "{commands:?}");
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().expect("temp dir");
    // A fresh clone's models/, where the commands run.
    let copied = Command::new("cp")
        .arg("-r")
        .arg(root.join("models"))
        .arg(dir.path())
        .status()
        .expect("cp");
    assert!(copied.success());
    for command in &commands {
        // `lda paper` is run verbatim by .ci/run (a minute); here every other command.
        if command.ends_with("paper --out paper-out") {
            continue;
        }
        let line = command.replace("cargo run --release --", env!("CARGO_BIN_EXE_lda"));
        let out = Command::new("sh")
            .arg("-c")
            .arg(&line)
            .current_dir(dir.path())
            .output()
            .expect("sh");
        assert!(
            out.status.success(),
            "{command}: {}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
    }
    assert!(dir.path().join("motor-out/metrics.json").is_file());
    assert!(dir.path().join("my-motor/out/metrics.json").is_file());
}

#[test]
fn the_readme_is_short_and_names_what_it_promises() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let readme = std::fs::read_to_string(root.join("README.md")).expect("README.md");
    assert!(
        readme.lines().count() < 200,
        "{} lines",
        readme.lines().count()
    );
    // Every file it links exists.
    for link in readme
        .split("](")
        .skip(1)
        .filter_map(|s| s.split(')').next())
    {
        if !link.starts_with("http") {
            assert!(root.join(link).exists(), "README links {link}");
        }
    }
}

#[test]
fn every_label_lda_derive_prints_is_in_the_glossary() {
    // The labels of derive's text (what precedes `:` or ` = ` on a line), on every library
    // model, with and without closed forms, less what names the model's own things.
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let glossary = std::fs::read_to_string(root.join("src/glossary.md")).expect("glossary");
    let terms: Vec<String> = glossary
        .split("**")
        .skip(1)
        .step_by(2)
        .filter_map(|t| normalised(t, &[]))
        .collect();
    let mut models: Vec<std::path::PathBuf> = std::fs::read_dir(root.join("models"))
        .expect("models/")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "json") && !p.ends_with("servo.paper.json"))
        .collect();
    models.push(root.join("models/motor/model.json"));
    let mut missing = std::collections::BTreeSet::new();
    for m in &models {
        let model: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(m).expect("model")).expect("JSON");
        let own = own_names(&model);
        for extra in [&[][..], &["--symbolic"][..]] {
            let mut args = vec!["derive".to_string(), s(m)];
            args.extend(extra.iter().map(|x| x.to_string()));
            let run = lda(&args);
            assert_status(&run, 0);
            for line in run.stdout.lines() {
                // Without the model's names (`d1 (dM_cfg0, N·m)` is no term), or with them
                // where a name is also a letter of a term (a state `v`, `x`).
                let Some(label) = label(line, &own) else {
                    continue;
                };
                let whole = self::label(line, &[]).unwrap_or_default();
                if !terms.contains(&label) && !terms.contains(&whole) {
                    missing.insert(label);
                }
            }
        }
    }
    assert!(missing.is_empty(), "not in src/glossary.md: {missing:?}");
    // And the words of statuses and results.
    for word in [
        "admissible",
        "annihilated",
        "blocking",
        "f_v",
        "offset",
        "drift",
        "held",
    ] {
        assert!(terms.iter().any(|t| t == word), "{word}");
    }
    assert!(!missing.contains("model") && terms.contains(&"model".to_string()));
}

/// The label of a line: what precedes its first `:` or ` = `, normalised; `None` for a line
/// without one or whose label names only the model's own things (`d1 (dM_cfg0, N·m)`).
fn label(line: &str, own: &[String]) -> Option<String> {
    let line = line.trim();
    let end = [line.find(':'), line.find(" = ")]
        .into_iter()
        .flatten()
        .min()?;
    normalised(&line[..end], own)
}

/// `text` without parenthesised parts, numbers and the names `own`, in lower case:
/// `B row 2 (a_g_dot)` → `b row`; `None` where nothing (or a sentence) is left.
fn normalised(text: &str, own: &[String]) -> Option<String> {
    let mut kept = String::new();
    let mut depth = 0;
    for c in text.chars() {
        match c {
            '(' => depth += 1,
            ')' => depth -= 1,
            _ if depth == 0 => kept.push(c),
            _ => {}
        }
    }
    let words: Vec<&str> = kept
        .split_whitespace()
        .filter(|w| !w.chars().all(|c| c.is_ascii_digit() || c == '.'))
        .filter(|w| !own.iter().any(|n| n == w))
        .collect();
    (!words.is_empty() && words.len() <= 6).then(|| words.join(" ").to_lowercase())
}

/// The model's own names (states, parameters, signals, expressions, faults) and rates.
fn own_names(model: &serde_json::Value) -> Vec<String> {
    let mut names: Vec<String> = model["name"]
        .as_str()
        .map(str::to_string)
        .into_iter()
        .collect();
    for key in ["states", "inputs", "faults"] {
        for v in model[key].as_array().into_iter().flatten() {
            names.extend(v["name"].as_str().map(str::to_string));
        }
    }
    for key in ["parameters", "signals", "expressions"] {
        names.extend(
            model[key]
                .as_object()
                .into_iter()
                .flatten()
                .map(|(k, _)| k.clone()),
        );
    }
    let rates: Vec<String> = names.iter().map(|n| format!("{n}_dot")).collect();
    names.extend(rates);
    names
}

#[test]
fn the_documents_and_model_files_name_only_files_the_repository_has() {
    // Every `….md` named in a Markdown file or in a model, scenario or other file of models/
    // exists, beside the file or from the repository's root; `report.md` is what
    // `lda paper` writes.
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = vec![root.join("README.md"), root.join("ARCHITECTURE.md")];
    let mut dirs = vec![root.join("models"), root.join("src"), root.join("benches")];
    dirs.extend(["lda-synth", "lda-macros", "tests/firmware"].map(|d| root.join(d)));
    while let Some(d) = dirs.pop() {
        for e in std::fs::read_dir(&d).expect("dir").flatten() {
            let p = e.path();
            if p.is_dir() && d.starts_with(root.join("models")) {
                dirs.push(p);
            } else if p.extension().is_some_and(|x| x == "md" || x == "json") {
                files.push(p);
            }
        }
    }
    let mut missing = Vec::new();
    for f in &files {
        let text = std::fs::read_to_string(f).expect("text");
        let names = text
            .split(|c: char| !(c.is_alphanumeric() || "_./-".contains(c)))
            .filter(|w| w.ends_with(".md") && w.len() > 3);
        for name in names {
            let name = name.trim_start_matches("./");
            let here = f.parent().map(|p| p.join(name));
            let found = name.ends_with("report.md")
                || root.join(name).exists()
                || here.is_some_and(|h| h.exists());
            if !found {
                missing.push(format!("{}: {name}", f.display()));
            }
        }
    }
    assert!(missing.is_empty(), "{missing:#?}");
}
