//! `report.md` of `lda paper` defines its terms: the observer variants its tables compare,
//! every metric they print (with a unit), a stated precision, the lag a varying fault is
//! seen with (from the design's poles), each sample-rate row's own plant step, and a link
//! to every figure of its run folders.
//!
//! One `lda paper` on a models folder whose section-5 scenarios last 2.5 s (at their own
//! 20 kHz and plant step, so that the sweep's rows run at another step than the last one);
//! the folder has none of the optional sections' files.

use lda_runtime::assess::metrics::{fault_metrics, FaultTrace, MetricOptions, Window};
use serde_json::json;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use crate::cli;
use cli::read_json;
use cli::{describe, lda};

const DURATION: f64 = 2.5;

/// A models folder of the servo, its printed observers and both section-5 scenarios,
/// shortened to `DURATION` s with the faults moved into the run (sizes unchanged).
fn short_models(dir: &Path) -> PathBuf {
    let files = ["servo.json", "servo.paper.json"];
    cli::models_folder(dir, &files, &cli::PAPER_SCENARIOS[..2], |name| {
        let s = cli::load(&format!("models/scenarios/{name}.json"));
        let f = DURATION / 5.0;
        let size = |k: usize| s["faults"][k]["size"].clone();
        json!({
            "model": "../servo.json",
            "duration": DURATION,
            "faults": [
                {"fault": "d1", "start": f, "end": 3.0 * f, "size": size(0)},
                {"fault": "d2", "start": 2.0 * f, "end": 4.0 * f, "size": size(1)},
                {"fault": "d3", "start": 3.0 * f, "end": 5.0 * f, "size": size(2)},
            ],
        })
    })
}

/// The output folder of one `lda paper` run on [`short_models`], shared by the tests.
fn paper_out() -> &'static Path {
    static OUT: OnceLock<(tempfile::TempDir, PathBuf)> = OnceLock::new();
    &OUT.get_or_init(|| {
        let tmp = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
        let models = short_models(tmp.path());
        let out = tmp.path().join("paper-out");
        let run = lda(&[
            "paper".as_ref(),
            "--models".as_ref(),
            models.as_os_str(),
            "--out".as_ref(),
            out.as_os_str(),
        ]);
        assert_eq!(run.status, Some(0), "{}", describe(&run));
        (tmp, out)
    })
    .1
}

fn report() -> String {
    let path = paper_out().join("report.md");
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The text of the section under heading `head` (`## …`), up to the next `## ` heading.
fn section<'a>(report: &'a str, head: &str) -> &'a str {
    let start = report
        .find(&format!("\n{head}\n"))
        .unwrap_or_else(|| panic!("no heading `{head}` in\n{report}"));
    let body = &report[start + head.len() + 2..];
    &body[..body.find("\n## ").unwrap_or(body.len())]
}

/// The cells of a table line `| a | b |`.
fn cells(line: &str) -> Vec<&str> {
    let inner = line.trim().trim_start_matches('|').trim_end_matches('|');
    inner.split('|').map(str::trim).collect()
}

/// The tables of `text`: each its header cells and its body rows.
fn tables(text: &str) -> Vec<(Vec<&str>, Vec<Vec<&str>>)> {
    let mut out = Vec::new();
    let lines: Vec<&str> = text.lines().collect();
    let mut i = 0;
    while i < lines.len() {
        if lines[i].starts_with('|') && lines.get(i + 1).is_some_and(|l| l.starts_with("|---")) {
            let head = cells(lines[i]);
            let mut rows = Vec::new();
            i += 2;
            while i < lines.len() && lines[i].starts_with('|') {
                rows.push(cells(lines[i]));
                i += 1;
            }
            out.push((head, rows));
        } else {
            i += 1;
        }
    }
    out
}

/// Whether `word` occurs in `text` as a whole identifier.
fn has_word(text: &str, word: &str) -> bool {
    let ident = |c: char| c.is_ascii_alphanumeric() || c == '_';
    text.match_indices(word).any(|(i, _)| {
        let before = text[..i].chars().next_back();
        let after = text[i + word.len()..].chars().next();
        !before.is_some_and(ident) && !after.is_some_and(ident)
    })
}

/// The names of every metric `lda_runtime::assess::metrics` computes: the fields of a
/// `FaultMetrics` as it serializes (a one-sample fault, so that none is skipped).
fn metric_names() -> BTreeSet<String> {
    let t = [0.0, 1.0];
    let trace = FaultTrace {
        name: "d",
        windows: vec![Window {
            start: 0.0,
            end: 2.0,
        }],
        truth: &[1.0, 1.0],
        estimate: &[1.0, 1.0],
        excited: &[true, true],
    };
    let m = fault_metrics(&t, &[trace], &MetricOptions::default());
    let v = serde_json::to_value(&m[0]).unwrap_or_else(|e| panic!("{e}"));
    let fields = v.as_object().unwrap_or_else(|| panic!("{v}"));
    fields.keys().cloned().collect()
}

/// The glossary: `name → unit` from the Metrics section's `- \`name\` (unit): …` lines.
fn glossary(report: &str) -> Vec<(String, String)> {
    section(report, "## Metrics")
        .lines()
        .filter_map(|l| {
            let rest = l.strip_prefix("- `")?;
            let (name, rest) = rest.split_once('`')?;
            let unit = rest.strip_prefix(" (")?.split_once("):")?.0;
            Some((name.to_string(), unit.to_string()))
        })
        .collect()
}

#[test]
fn the_report_has_its_sections_and_defines_the_variants_its_tables_compare() {
    let r = report();
    for head in [
        "## Observer variants",
        "## Metrics",
        "## The observers (closed forms)",
        "## Feedback gains and poles (eq. 22–24, 27)",
        "## Scenario `paper-constant`",
        "## Scenario `paper-variable`",
        "## Sample rate",
    ] {
        section(&r, head);
    }
    let defs = section(&r, "## Observer variants");
    // Each definition names the term that tells them apart.
    assert!(
        defs.contains("**exact**") && defs.contains("P_x x* + P_y y"),
        "{defs}"
    );
    assert!(
        defs.contains("**frozen**") && defs.contains("omits Φ̇x"),
        "{defs}"
    );
    assert!(defs.contains("**drift-free**"), "{defs}");
    // The main finding, measured: the frozen O1 against the exact one.
    assert!(defs.contains("the frozen d1 has rms_rel"), "{defs}");
    // Every variant a scenario table compares (the columns after `unit`) is defined.
    for name in ["paper-constant", "paper-variable"] {
        let sec = section(&r, &format!("## Scenario `{name}`"));
        let (head, _) = tables(sec)
            .into_iter()
            .find(|(h, _)| h.first() == Some(&"fault") && h.get(1) == Some(&"metric"))
            .unwrap_or_else(|| panic!("no accuracy table in {sec}"));
        let unit = head.iter().position(|h| *h == "unit");
        let Some(unit) = unit else {
            panic!("no unit column in {head:?}")
        };
        assert!(head.len() > unit + 1, "{head:?}");
        for v in &head[unit + 1..] {
            assert!(
                defs.contains(&format!("**{v}**")),
                "variant `{v}` is not defined"
            );
        }
    }
    // The rates print simplified: the chain rule's q3_dot*cos(q3)*q3_dot as a power.
    let rates = r
        .lines()
        .find(|l| l.starts_with("Rates: "))
        .unwrap_or_else(|| panic!("no rates line"));
    assert!(
        rates.contains("h_dot = ") && !rates.contains("q3_dot*cos(q3)*q3_dot"),
        "{rates}"
    );
    // Enum names are printed as words.
    for raw in ["none_needed", "from the integral;", "from the residual;"] {
        assert!(!r.contains(raw), "`{raw}` printed raw");
    }
}

#[test]
fn every_metric_a_table_prints_is_defined_in_the_glossary_with_a_unit() {
    let r = report();
    let glossary = glossary(&r);
    let defined: BTreeSet<&str> = glossary.iter().map(|(n, _)| n.as_str()).collect();
    for (name, unit) in &glossary {
        assert!(!unit.trim().is_empty(), "`{name}` has no unit");
    }
    // The metrics code's own names, and those the report writes in backticks in a table.
    let known = metric_names();
    assert!(
        known.contains("rms_rel") && known.contains("settle_s"),
        "{known:?}"
    );
    let mut used = BTreeSet::new();
    for (head, rows) in tables(&r) {
        for cell in head.iter().chain(rows.iter().flatten()) {
            // Whole words only where they cannot be plain English (`samples`, `size`).
            for name in known
                .iter()
                .filter(|n| n.contains('_') || *n == "crosstalk")
            {
                if has_word(cell, name) {
                    used.insert(name.clone());
                }
            }
            // A backticked snake_case name in a table is a metric name too.
            for part in cell.split('`').skip(1).step_by(2) {
                let metric_like = part.contains('_')
                    && part.chars().all(|c| c.is_ascii_lowercase() || c == '_')
                    && !part.starts_with('_');
                if metric_like {
                    used.insert(part.to_string());
                }
            }
        }
    }
    assert!(used.len() >= 6, "the tables print few metrics: {used:?}");
    let missing: Vec<&String> = used
        .iter()
        .filter(|u| !defined.contains(u.as_str()))
        .collect();
    assert!(
        missing.is_empty(),
        "used in a table, not in the glossary: {missing:?}\nglossary: {defined:?}"
    );
    // The accuracy tables give each row's unit; the others name it in the header.
    for (head, rows) in tables(&r) {
        if head.get(1) == Some(&"metric") {
            let unit = head.iter().position(|h| *h == "unit");
            let Some(unit) = unit else {
                panic!("no unit column in {head:?}")
            };
            for row in &rows {
                assert!(!row[unit].is_empty(), "no unit in {row:?}");
            }
        } else {
            for h in &head {
                let names_metric = known
                    .iter()
                    .any(|n| (n.contains('_') || n == "crosstalk") && has_word(h, n));
                assert!(
                    !names_metric || h.contains('(') && h.contains(')'),
                    "header `{h}` has no unit"
                );
            }
        }
    }
}

/// The number of significant digits of a decimal such as `0.0012` (2) or `8.720` (4).
fn significant(number: &str) -> usize {
    let digits: String = number.chars().filter(char::is_ascii_digit).collect();
    digits.trim_start_matches('0').len()
}

#[test]
fn percentages_carry_two_significant_digits_as_the_report_states() {
    let r = report();
    assert!(
        r.contains("two significant digits"),
        "the rule is not stated"
    );
    let mut seen = 0;
    for (i, _) in r.match_indices(" %") {
        let before = &r[..i];
        let start = before
            .rfind(|c: char| !(c.is_ascii_digit() || c == '.'))
            .map_or(0, |k| {
                k + before[k..].chars().next().map_or(1, char::len_utf8)
            });
        let number = &before[start..];
        // A number with a decimal point is rounded to two digits; a whole one is exact.
        if number.contains('.') {
            seen += 1;
            let from = before[..start]
                .char_indices()
                .rev()
                .nth(80)
                .map_or(0, |(k, _)| k);
            assert!(
                significant(number) <= 2,
                "`{number} %` has more than two significant digits: …{}…",
                &r[from..i + 2]
            );
        }
    }
    assert!(seen > 20, "few percentages with decimals: {seen}");
}

#[test]
fn each_sample_rate_row_shows_the_plant_step_it_ran_with() {
    let r = report();
    let sec = section(&r, "## Sample rate");
    let (head, rows) = tables(sec)
        .into_iter()
        .next()
        .unwrap_or_else(|| panic!("no table in {sec}"));
    let col = |name: &str| {
        head.iter()
            .position(|h| *h == name)
            .unwrap_or_else(|| panic!("no column `{name}` in {head:?}"))
    };
    let (rate, step) = (col("sample rate (Hz)"), col("plant step (s)"));
    let num = |s: &str| -> f64 { s.parse().unwrap_or_else(|e| panic!("`{s}`: {e}")) };
    let metrics = read_json(&paper_out().join("paper-constant/metrics.json"));
    let (main_rate, main_step) = (
        metrics["sample_rate"].as_f64().unwrap_or(f64::NAN),
        metrics["plant_step"].as_f64().unwrap_or(f64::NAN),
    );
    let mut steps = BTreeSet::new();
    for row in &rows {
        let (f, h) = (num(row[rate]), num(row[step]));
        // RK4 within a sample: the plant step is at most the sample interval.
        assert!(h <= 1.0 / f * (1.0 + 1e-12), "{row:?}");
        if f == main_rate {
            assert_eq!(h, main_step, "the scenario's own row: {row:?}");
        }
        steps.insert(row[step]);
    }
    assert!(rows.iter().any(|r| num(r[rate]) == main_rate), "{rows:?}");
    // The sweep rows run at another step than the 20 kHz scenario: one step for all would
    // be the statement this table used to make.
    assert!(steps.len() > 1, "one plant step for every row: {rows:?}");
}

#[test]
fn the_lag_of_the_varying_faults_is_computed_from_the_poles() {
    let r = report();
    // The poles of each observer, from the gains table.
    let gains = section(&r, "## Feedback gains and poles (eq. 22–24, 27)");
    let (head, rows) = tables(gains)
        .into_iter()
        .next()
        .unwrap_or_else(|| panic!("{gains}"));
    let poles_col = head.iter().position(|h| *h == "poles").unwrap_or(3);
    let tau_of = |fault: &str| -> f64 {
        let row = rows
            .iter()
            .find(|r| r[0] == fault)
            .unwrap_or_else(|| panic!("no gains of {fault}"));
        row[poles_col]
            .split(", ")
            .map(|p| -1.0 / p.parse::<f64>().unwrap_or_else(|e| panic!("`{p}`: {e}")))
            .sum()
    };
    let constant = section(&r, "## Scenario `paper-constant`");
    assert!(
        !constant.contains("Lag of a varying fault"),
        "constant faults have no lag to explain"
    );
    let variable = section(&r, "## Scenario `paper-variable`");
    assert!(variable.contains("Lag of a varying fault"), "{variable}");
    let (head, rows) = tables(variable)
        .into_iter()
        .find(|(h, _)| h.iter().any(|c| c.starts_with("τ")))
        .unwrap_or_else(|| panic!("no lag table in {variable}"));
    let tau = head.iter().position(|c| *c == "τ (ms)").unwrap_or(2);
    assert_eq!(rows.len(), 3, "{rows:?}");
    for row in &rows {
        let printed: f64 = row[tau].parse().unwrap_or_else(|e| panic!("{row:?}: {e}"));
        let expected = 1e3 * tau_of(row[0]);
        // Two significant digits.
        assert!(
            (printed - expected).abs() <= 0.05 * expected,
            "{}: τ {printed} ms, the poles give {expected} ms",
            row[0]
        );
    }
}

#[test]
fn every_figure_of_every_run_folder_is_linked_with_a_caption() {
    let r = report();
    let out = paper_out();
    let mut linked = 0;
    let folders = std::fs::read_dir(out).unwrap_or_else(|e| panic!("{e}"));
    for folder in folders.flatten().filter(|e| e.path().is_dir()) {
        let name = folder.file_name().to_string_lossy().into_owned();
        let files = std::fs::read_dir(folder.path()).unwrap_or_else(|e| panic!("{e}"));
        for f in files.flatten() {
            let file = f.file_name().to_string_lossy().into_owned();
            if let Some(stem) = file.strip_suffix(".png") {
                let link = format!("- [{stem}]({name}/{file}): ");
                assert!(
                    r.contains(&link),
                    "`{name}/{file}` is not linked as `{link}…`"
                );
                linked += 1;
            }
        }
    }
    assert!(linked >= 4, "only {linked} figures");
}
