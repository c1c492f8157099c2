//! The cargo-fuzz crate of the log readers. What its three targets share: the input written
//! to a file of the format's extension (the readers open paths) and read row by row through `lda_runtime::replay::open`, as
//! `lda replay` does. Errors are fine; a panic, a hang or an allocation past libFuzzer's
//! `-rss_limit_mb` is a finding.

use std::path::PathBuf;

/// At most this many rows are read (a mutated length must not make a target slow).
const MAX_ROWS: usize = 100_000;

/// The file this process writes its inputs to.
fn scratch(ext: &str) -> PathBuf {
    std::env::temp_dir().join(format!("lda-fuzz-{}.{ext}", std::process::id()))
}

/// Replay `data` as a log of extension `ext` for the columns `wanted`.
pub fn replay(data: &[u8], ext: &str, wanted: &[&str]) {
    let path = scratch(ext);
    if std::fs::write(&path, data).is_err() {
        return;
    }
    let wanted: Vec<String> = wanted.iter().map(|w| w.to_string()).collect();
    if let Ok(mut source) = lda_runtime::replay::open(&path, &wanted) {
        let mut row = vec![0.0; source.columns().len()];
        for _ in 0..MAX_ROWS {
            match source.next_row(&mut row) {
                Ok(true) => {}
                Ok(false) | Err(_) => break,
            }
        }
        let _ = source.row();
    }
}
