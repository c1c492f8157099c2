//! The invariants of `ARCHITECTURE.md`, checked on the source: no module cycles, each crate
//! in its stated layers, a code map that names every folder, the kernel `no_std`, exit
//! statuses and global state where the document says, tests that link once.

use lda_test_support::layers;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn architecture() -> String {
    let path = root().join("ARCHITECTURE.md");
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The files of the workspace, relative to its root: what git tracks, or (outside a git
/// checkout) every file but those under `target/`, hidden folders and `.gitignore`d ones.
fn files() -> Vec<PathBuf> {
    let git = Command::new("git")
        .args(["ls-files", "--cached", "--others", "--exclude-standard"])
        .current_dir(root())
        .output();
    match git {
        Ok(out) if out.status.success() => String::from_utf8_lossy(&out.stdout)
            .lines()
            .map(PathBuf::from)
            .filter(|p| root().join(p).exists())
            .collect(),
        _ => walk(&root(), Path::new("")),
    }
}

fn walk(dir: &Path, rel: &Path) -> Vec<PathBuf> {
    let ignored: Vec<String> = std::fs::read_to_string(root().join(".gitignore"))
        .unwrap_or_default()
        .lines()
        .map(|l| l.trim_matches('/').to_string())
        .collect();
    let mut out = Vec::new();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return out;
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let path = rel.join(&name);
        let skip = name == "target"
            || (name.starts_with('.') && name != ".ci" && name != ".cargo")
            || (rel.as_os_str().is_empty() && ignored.contains(&name));
        if skip {
            continue;
        }
        if e.path().is_dir() {
            out.extend(walk(&e.path(), &path));
        } else {
            out.push(path);
        }
    }
    out
}

/// Every folder that holds a file of the workspace (the root left out).
fn folders() -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for f in files() {
        let mut d = f.parent();
        while let Some(p) = d.filter(|p| !p.as_os_str().is_empty()) {
            out.insert(p.to_string_lossy().replace('\\', "/"));
            d = p.parent();
        }
    }
    out
}

#[test]
fn no_module_imports_one_that_imports_it_back() {
    let cycles = layers::workspace_cycles(&root()).unwrap_or_else(|e| panic!("{e}"));
    let text: Vec<String> = cycles.iter().map(ToString::to_string).collect();
    assert!(cycles.is_empty(), "module cycles:\n{}", text.join(""));
    // Not vacuous: the crates were found and read.
    let crates: Vec<String> = layers::crates(&root()).into_iter().map(|c| c.0).collect();
    for c in [
        ".",
        "lda-synth",
        "lda-runtime",
        "lda-runtime/kernel",
        "lda-macros",
    ] {
        assert!(
            crates.iter().any(|x| x == c),
            "{c} not found among {crates:?}"
        );
    }
}

/// The layers `ARCHITECTURE.md` states: crate folder → module → layer (0 at the bottom).
fn stated_layers() -> BTreeMap<String, BTreeMap<String, usize>> {
    let mut out = BTreeMap::new();
    for line in architecture().lines() {
        let Some(rest) = line.trim_start().strip_prefix("- Layers of `") else {
            continue;
        };
        let Some((krate, layers)) = rest.split_once("`:") else {
            panic!("unreadable layers line: {line}");
        };
        let mut modules = BTreeMap::new();
        for (level, layer) in layers.split(" < ").enumerate() {
            for m in layer.split(',') {
                let m = m.trim().trim_matches('`');
                assert!(!m.is_empty(), "an empty module in: {line}");
                modules.insert(m.to_string(), level);
            }
        }
        out.insert(krate.to_string(), modules);
    }
    out
}

/// The top-level module of a file of a crate's `src/` (`None` for the root file).
fn top_module(file: &str) -> Option<String> {
    let first = file.split('/').next()?;
    let m = first.strip_suffix(".rs").unwrap_or(first);
    (!matches!(m, "lib" | "main")).then(|| m.to_string())
}

#[test]
fn each_crate_reads_bottom_up_in_its_stated_layers() {
    let stated = stated_layers();
    for c in [
        "lda-synth",
        "lda-runtime",
        "lda-runtime/kernel",
        "lda-macros",
        ".",
    ] {
        assert!(
            stated.contains_key(c),
            "ARCHITECTURE.md states no layers of `{c}`"
        );
    }
    let mut bad = Vec::new();
    for (krate, levels) in &stated {
        let dir = root().join(krate).join("src");
        let file = ["lib.rs", "main.rs"]
            .iter()
            .map(|f| dir.join(f))
            .find(|f| f.is_file());
        let file = file.unwrap_or_else(|| panic!("{krate}: no src/lib.rs or src/main.rs"));
        let uses = layers::crate_uses(&file).unwrap_or_else(|e| panic!("{e}"));
        let mut seen = BTreeSet::new();
        for (from, to, names) in &uses {
            let (Some(a), Some(b)) = (top_module(from), top_module(to)) else {
                continue;
            };
            seen.extend([a.clone(), b.clone()]);
            if a == b {
                continue;
            }
            match (levels.get(&a), levels.get(&b)) {
                (Some(la), Some(lb)) if lb < la => {}
                (Some(_), Some(_)) => bad.push(format!(
                    "{krate}: {from} uses {to} ({}), which is not in a lower layer",
                    names.join(", ")
                )),
                _ => {}
            }
        }
        // Every top-level module is placed (a module without uses either way included).
        let children = std::fs::read_dir(&dir).unwrap_or_else(|e| panic!("{e}"));
        for e in children.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if let Some(m) =
                top_module(&name).filter(|_| name.ends_with(".rs") || e.path().is_dir())
            {
                if !levels.contains_key(&m) {
                    bad.push(format!("{krate}: the module `{m}` is in no stated layer"));
                }
            }
        }
        assert!(
            !seen.is_empty() || levels.len() == 1,
            "{krate}: no uses read"
        );
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

#[test]
fn the_code_map_names_every_folder() {
    let doc = architecture();
    let all = folders();
    // Not vacuous: the folders of every crate were listed.
    for f in [
        "lda-synth/src/synth",
        "lda-runtime/kernel/src",
        "tests/support/src",
        "src",
    ] {
        assert!(all.contains(f), "{f} not among the folders found");
    }
    let missing: Vec<&String> = all
        .iter()
        .filter(|f| !doc.contains(&format!("`{f}/`")))
        .collect();
    assert!(
        missing.is_empty(),
        "ARCHITECTURE.md does not name: {missing:?}"
    );
}

/// The code of the libraries' sources, comment lines dropped.
fn library_sources() -> Vec<(PathBuf, String)> {
    let libraries = [
        "lda-synth/src",
        "lda-runtime/src",
        "lda-runtime/kernel/src",
        "lda-macros/src",
    ];
    let mut out = Vec::new();
    for f in files() {
        let s = f.to_string_lossy().replace('\\', "/");
        if f.extension().is_some_and(|e| e == "rs") && libraries.iter().any(|l| s.starts_with(l)) {
            let text = std::fs::read_to_string(root().join(&f)).unwrap_or_default();
            let code: Vec<&str> = text
                .lines()
                .filter(|l| !l.trim_start().starts_with("//"))
                .collect();
            out.push((f, code.join("\n")));
        }
    }
    assert!(out.len() > 50, "only {} library files read", out.len());
    out
}

#[test]
fn only_the_binary_knows_exit_statuses() {
    for (file, code) in library_sources() {
        for word in ["process::exit", "ExitCode"] {
            assert!(
                !code.contains(word),
                "{}: `{word}` in a library",
                file.display()
            );
        }
    }
}

#[test]
fn the_libraries_keep_no_mutable_global_state() {
    // plotters keeps its fonts in a registry of its own: the embedded font is registered once.
    // A panic hook is process-wide: lda-runtime's replay installs one once, silent only for the
    // panics its `guarded` calls into foreign decoders catch (counted per thread).
    let allowed = [
        "static FONT_ONCE: Once",
        "static QUIET_HOOK: Once",
        "thread_local!(static GUARDED_CALLS: Cell<u32>",
    ];
    let mutable = ["Mutex", "RwLock", "Cell", "Atomic", "Once", "static mut"];
    for (file, code) in library_sources() {
        for line in code.lines().map(str::trim) {
            let is_static = line.starts_with("static ") || line.starts_with("pub static ");
            let bad = (is_static && mutable.iter().any(|m| line.contains(m)))
                || line.starts_with("static mut")
                || line.contains("thread_local!");
            if bad && !allowed.iter().any(|a| line.contains(a)) {
                panic!("{}: mutable global state: {line}", file.display());
            }
        }
    }
}

#[test]
fn the_kernel_is_no_std_with_alloc_behind_its_feature() {
    let path = root().join("lda-runtime/kernel/src/lib.rs");
    let lib = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{e}"));
    // no_std but in its own unit tests, which use std's test harness.
    let no_std = ["#![no_std]", "#![cfg_attr(not(test), no_std)]"];
    let is_no_std = lib.lines().any(|l| no_std.contains(&l.trim()));
    assert!(is_no_std, "lda-kernel is not #![no_std]");
    let lines: Vec<&str> = lib.lines().map(str::trim).collect();
    for (i, l) in lines.iter().enumerate() {
        if l.starts_with("extern crate alloc") || l.starts_with("extern crate std") {
            let gated = i > 0 && lines[i - 1].contains("feature = \"alloc\"");
            assert!(gated, "lda-kernel: `{l}` is not behind the feature `alloc`");
        }
    }
}

#[test]
fn tests_link_once_and_share_helpers_through_the_support_crate() {
    let mut bad = Vec::new();
    for f in files() {
        let s = f.to_string_lossy().replace('\\', "/");
        if !s.ends_with(".rs") {
            continue;
        }
        let text = std::fs::read_to_string(root().join(&f)).unwrap_or_default();
        if text.lines().any(|l| l.trim_start().starts_with("#[path")) {
            bad.push(format!("{s}: a #[path] include"));
        }
        // A crate's test targets: tests/it/ and the zero-allocation binary, nothing else.
        for krate in ["", "lda-synth/", "lda-runtime/", "lda-macros/"] {
            let Some(rest) = s.strip_prefix(&format!("{krate}tests/")) else {
                continue;
            };
            if !rest.contains('/') && rest != "allocations.rs" {
                bad.push(format!("{s}: a test binary of its own"));
            }
        }
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

#[test]
fn a_folder_is_a_module_by_its_mod_rs() {
    let all = folders();
    let mut bad = Vec::new();
    for f in files() {
        let s = f.to_string_lossy().replace('\\', "/");
        if let Some(stem) = s.strip_suffix(".rs") {
            if all.contains(stem) && s.contains("src/") {
                bad.push(format!(
                    "{s} beside the folder {stem}/: the folder's module is its mod.rs"
                ));
            }
        }
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}
