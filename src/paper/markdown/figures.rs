//! The figures of the run folders, linked from the report with a caption each.

use super::names::variant_label;
use crate::paper::study::ScenarioRuns;
use lda_synth::Design;
use std::fmt::Write;
use std::path::Path;

/// The sub-folders of `dir` with their `*.png` files, both sorted by name. A folder that
/// cannot be read is left out: the report then links nothing of it.
pub(super) fn figure_folders(dir: &Path) -> Vec<(String, Vec<String>)> {
    let names = |p: &Path| -> Vec<(String, bool)> {
        std::fs::read_dir(p)
            .map(|it| {
                it.flatten()
                    .map(|e| {
                        let is_dir = e.file_type().is_ok_and(|t| t.is_dir());
                        (e.file_name().to_string_lossy().into_owned(), is_dir)
                    })
                    .collect()
            })
            .unwrap_or_default()
    };
    let mut folders: Vec<(String, Vec<String>)> = names(dir)
        .into_iter()
        .filter(|(_, is_dir)| *is_dir)
        .map(|(folder, _)| {
            let mut pngs: Vec<String> = names(&dir.join(&folder))
                .into_iter()
                .filter(|(n, is_dir)| !is_dir && n.ends_with(".png"))
                .map(|(n, _)| n)
                .collect();
            pngs.sort();
            (folder, pngs)
        })
        .filter(|(_, pngs)| !pngs.is_empty())
        .collect();
    folders.sort();
    folders
}

/// A link target relative to `report.md`, in angle brackets where it has a space.
fn href(folder: &str, file: &str) -> String {
    let path = format!("{folder}/{file}");
    if path.contains([' ', '(', ')']) {
        format!("<{path}>")
    } else {
        path
    }
}

/// A one-line caption from a figure's file stem: `overview`, `fault_d1`, `fault_d1_frozen`.
fn caption(d: &Design, stem: &str) -> String {
    if stem == "overview" {
        return "every fault: its true size and the estimates".into();
    }
    if let Some(rest) = stem.strip_prefix("fault_") {
        // The longest fault name the stem starts with, then the variant drawn alone.
        let fault = d
            .observers
            .iter()
            .map(|o| o.fault.as_str())
            .filter(|f| rest == *f || rest.starts_with(&format!("{f}_")))
            .max_by_key(|f| f.len());
        if let Some(f) = fault {
            return match rest[f.len()..].strip_prefix('_') {
                None => {
                    format!("fault {f}: true size and the estimates of the variants on its scale")
                }
                Some(v) => format!(
                    "fault {f}: the {} estimate alone, off the true size's scale",
                    variant_label(v)
                ),
            };
        }
    }
    stem.replace('_', " ")
}

/// Every figure of one folder: the overview shown, each figure linked with its caption.
pub(super) fn figure_list(out: &mut String, d: &Design, folder: &str, pngs: &[String]) {
    for f in pngs {
        let stem = f.strip_suffix(".png").unwrap_or(f);
        if stem == "overview" {
            let _ = writeln!(out, "![{}]({})\n", caption(d, stem), href(folder, f));
        }
    }
    for f in pngs {
        let stem = f.strip_suffix(".png").unwrap_or(f);
        let _ = writeln!(out, "- [{stem}]({}): {}", href(folder, f), caption(d, stem));
    }
    let _ = writeln!(out);
}

/// The figures of the folders that are no scenario's own (the generated observers' runs, …).
pub(super) fn other_figures(
    out: &mut String,
    d: &Design,
    folders: &[(String, Vec<String>)],
    runs: &[ScenarioRuns],
) {
    let others: Vec<&(String, Vec<String>)> = folders
        .iter()
        .filter(|(f, _)| !runs.iter().any(|r| r.scenario.name == *f))
        .collect();
    if others.is_empty() {
        return;
    }
    let _ = writeln!(out, "## Figures of the other runs\n");
    for (folder, pngs) in others {
        let what = runs
            .iter()
            .find(|r| folder.strip_suffix("-generated") == Some(r.scenario.name.as_str()))
            .map_or(String::new(), |r| {
                format!(
                    ": `{}` with the generated observers (equal to the runtime's, see above)",
                    r.scenario.name
                )
            });
        let _ = writeln!(out, "`{folder}/`{what}\n");
        figure_list(out, d, folder, pngs);
    }
}
