//! Prints the module cycles of every crate under a folder (default: this workspace), the
//! check that the architecture test makes; exits 1 where there is one. With `--uses`, also
//! every file-to-file use, crate by crate.
//!
//! `cargo run -q --example layers -- [DIR] [--uses]`

use lda_test_support::layers;
use std::path::PathBuf;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let uses = args.iter().any(|a| a == "--uses");
    let root = args
        .iter()
        .find(|a| *a != "--uses")
        .map_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")), PathBuf::from);
    if uses {
        for (name, file) in layers::crates(&root) {
            println!("{name} ({})", file.display());
            match layers::crate_uses(&file) {
                Ok(edges) => edges
                    .iter()
                    .for_each(|(a, b, n)| println!("    {a} → {b}: {}", n.join(", "))),
                Err(e) => eprintln!("layers: {e}"),
            }
        }
    }
    match layers::workspace_cycles(&root) {
        Ok(cycles) if cycles.is_empty() => {
            println!("no module cycles under {}", root.display());
            ExitCode::SUCCESS
        }
        Ok(cycles) => {
            println!("{} module cycles under {}:", cycles.len(), root.display());
            cycles.iter().for_each(|c| print!("{c}"));
            ExitCode::FAILURE
        }
        Err(e) => {
            eprintln!("layers: {e}");
            ExitCode::from(2)
        }
    }
}
