//! Output folders that are replaced whole or not at all.
//!
//! A run writes into a hidden folder beside its target, `.<name>.lda-staging.<pid>`, and
//! [`Staging::commit`] swaps it into place when everything is written: on Linux by one
//! `renameat2(RENAME_EXCHANGE)`, so that no instant sees the target half old, half new;
//! elsewhere by two renames. A run that fails or is interrupted drops its staging folder
//! and leaves the target as it was. A target that exists must be empty or an earlier
//! output of lda (it holds the [`MARKER`] file), unless the caller forces it.
//!
//! A target never contains (or is) an input of the command that writes it: replacing it
//! would delete the input, or the shard a merge reads. [`Staging::begin`] takes the
//! command's inputs and refuses, on canonical paths and before anything is written, a
//! target that holds one of them; this is the one place the rule lives.

use std::path::{Path, PathBuf};

/// The file that marks a folder as lda's output.
pub const MARKER: &str = ".lda-output";

/// Why an output folder cannot be prepared or committed.
#[derive(Debug, thiserror::Error)]
pub enum StagingError {
    /// The target exists and is not a folder.
    #[error("{0}: exists and is not a folder")]
    NotAFolder(String),
    /// The target holds files that lda did not write.
    #[error(
        "{0}: the folder is not empty and is not an earlier output of lda (no {MARKER}); \
         choose another --out, or give --force to replace it and everything in it"
    )]
    Foreign(String),
    /// The target holds the current directory, which no run may replace.
    #[error("{0}: holds the current directory; choose an output folder inside it")]
    HoldsCurrentDir(String),
    /// An input of the command is inside the target (or is it).
    #[error(
        "{input}: the {what} is inside the output folder {out} (or is it), which is replaced \
         whole; choose another --out"
    )]
    HoldsInput {
        /// What the input is (`scenario`, `model`, `shard`, …).
        what: String,
        /// The input as named.
        input: String,
        /// The target as named.
        out: String,
    },
    /// The target's name cannot be a folder name beside its staging folder.
    #[error("{0}: {1}")]
    BadName(String, String),
    /// A file operation failed.
    #[error("{path}: {source}")]
    Io {
        /// The file or folder.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> StagingError + '_ {
    move |source| StagingError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// The longest folder name an output may have: with the staging folder's `.`,
/// `.lda-staging.` and a process id it stays within the 255 bytes of a file name.
pub const MAX_NAME: usize = 255 - 1 - ".lda-staging.".len() - 10;

/// Whether `name` can name an output folder: at most [`MAX_NAME`] bytes (a staging folder
/// beside it must fit a file name), not `.`, `..` or empty, no `/` and no NUL.
///
/// # Errors
/// Why not, in words (for the caller to put at its file and JSON path).
pub fn check_name(name: &str) -> Result<(), String> {
    if name.is_empty() || name == "." || name == ".." || name.contains(['/', '\0']) {
        return Err(format!("`{name}` cannot name a folder"));
    }
    if name.len() > MAX_NAME {
        return Err(format!(
            "a folder name of {} bytes is longer than the {MAX_NAME} an output may have",
            name.len()
        ));
    }
    Ok(())
}

/// An input of a command: what it is (`scenario`, `log`, …) and its path as given.
pub type Input<'a> = (&'a str, &'a Path);

/// The first of `inputs` that is inside `target` or is it, both canonical (an input or
/// target that does not exist holds nothing; standard input, `-`, is no file).
fn check_inputs(target: &Path, inputs: &[Input<'_>]) -> Result<(), StagingError> {
    let Ok(out) = std::fs::canonicalize(target) else {
        return Ok(());
    };
    for &(what, path) in inputs {
        if path.as_os_str() == "-" {
            continue;
        }
        if std::fs::canonicalize(path).is_ok_and(|p| p.starts_with(&out)) {
            return Err(StagingError::HoldsInput {
                what: what.to_string(),
                input: path.display().to_string(),
                out: target.display().to_string(),
            });
        }
    }
    Ok(())
}

/// A staging folder for one target; removed on drop unless committed.
#[derive(Debug)]
pub struct Staging {
    target: PathBuf,
    dir: PathBuf,
    committed: bool,
}

impl Staging {
    /// Check `target` against the command's `inputs` and itself, and create its staging
    /// folder beside it (stale staging folders of processes that no longer run are removed).
    ///
    /// # Errors
    /// An input is inside the target; the target's name is too long; the target is a file,
    /// or a non-empty folder without the marker and `force` is off; the staging folder
    /// cannot be created.
    pub fn begin(
        target: &Path,
        force: bool,
        inputs: &[Input<'_>],
    ) -> Result<Staging, StagingError> {
        check_inputs(target, inputs)?;
        let name = target
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "out".into());
        check_name(&name).map_err(|m| StagingError::BadName(target.display().to_string(), m))?;
        check_target(target, force)?;
        let parent = match target.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        std::fs::create_dir_all(&parent).map_err(io(&parent))?;
        remove_stale(&parent, &name);
        let dir = parent.join(format!(".{name}.lda-staging.{}", std::process::id()));
        if dir.exists() {
            std::fs::remove_dir_all(&dir).map_err(io(&dir))?;
        }
        std::fs::create_dir(&dir).map_err(io(&dir))?;
        Ok(Staging {
            target: target.to_path_buf(),
            dir,
            committed: false,
        })
    }

    /// The folder to write into.
    pub fn path(&self) -> &Path {
        &self.dir
    }

    /// Mark the staging folder as lda's output (`what`: the command that made it) and put
    /// it in the target's place; the target's earlier content is removed.
    ///
    /// # Errors
    /// The marker cannot be written or the folders cannot be swapped (the target is then
    /// unchanged).
    pub fn commit(mut self, what: &str) -> Result<(), StagingError> {
        let marker = self.dir.join(MARKER);
        std::fs::write(&marker, format!("{what}\n")).map_err(io(&marker))?;
        sync_dir(&self.dir);
        if self.target.exists() {
            exchange(&self.dir, &self.target)?;
            // The staging path now holds the old content.
            let _ = std::fs::remove_dir_all(&self.dir);
        } else {
            std::fs::rename(&self.dir, &self.target).map_err(io(&self.target))?;
        }
        self.committed = true;
        if let Some(parent) = self.target.parent() {
            sync_dir(parent);
        }
        Ok(())
    }
}

impl Drop for Staging {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

fn check_target(target: &Path, force: bool) -> Result<(), StagingError> {
    let shown = || target.display().to_string();
    let meta = match std::fs::symlink_metadata(target) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(io(target)(e)),
    };
    if !meta.is_dir() {
        return Err(StagingError::NotAFolder(shown()));
    }
    let (here, there) = (std::env::current_dir(), std::fs::canonicalize(target));
    if let (Ok(here), Ok(there)) = (here, there) {
        if here.starts_with(&there) {
            return Err(StagingError::HoldsCurrentDir(shown()));
        }
    }
    let mut entries = std::fs::read_dir(target).map_err(io(target))?;
    let empty = entries.next().is_none();
    if empty || force || target.join(MARKER).is_file() {
        Ok(())
    } else {
        Err(StagingError::Foreign(shown()))
    }
}

/// Remove `.<name>.lda-staging.<pid>` folders in `parent` whose process has ended (e.g.
/// killed by SIGKILL, which leaves no chance to clean up).
fn remove_stale(parent: &Path, name: &str) {
    let prefix = format!(".{name}.lda-staging.");
    let Ok(entries) = std::fs::read_dir(parent) else {
        return;
    };
    for entry in entries.flatten() {
        let file = entry.file_name().to_string_lossy().into_owned();
        let Some(pid) = file.strip_prefix(&prefix) else {
            continue;
        };
        let alive = Path::new("/proc").join(pid).exists();
        if pid.parse::<u32>().is_ok() && !alive && Path::new("/proc/self").exists() {
            let _ = std::fs::remove_dir_all(entry.path());
        }
    }
}

/// Swap the folders `a` and `b` atomically where the system can.
#[cfg(target_os = "linux")]
fn exchange(a: &Path, b: &Path) -> Result<(), StagingError> {
    use std::os::unix::ffi::OsStrExt;
    let c = |p: &Path| std::ffi::CString::new(p.as_os_str().as_bytes());
    let (Ok(ca), Ok(cb)) = (c(a), c(b)) else {
        return two_renames(a, b);
    };
    // SAFETY: both paths are NUL-terminated C strings that live across the call.
    let rc = unsafe {
        libc::renameat2(
            libc::AT_FDCWD,
            ca.as_ptr(),
            libc::AT_FDCWD,
            cb.as_ptr(),
            libc::RENAME_EXCHANGE,
        )
    };
    if rc == 0 {
        return Ok(());
    }
    let e = std::io::Error::last_os_error();
    match e.raw_os_error() {
        // The file system or kernel cannot exchange.
        Some(libc::EINVAL) | Some(libc::ENOSYS) => two_renames(a, b),
        _ => Err(io(b)(e)),
    }
}

#[cfg(not(target_os = "linux"))]
fn exchange(a: &Path, b: &Path) -> Result<(), StagingError> {
    two_renames(a, b)
}

/// `b` aside, `a` into its place, the old `b` to `a`'s path.
fn two_renames(a: &Path, b: &Path) -> Result<(), StagingError> {
    let aside = a.with_extension("old");
    std::fs::rename(b, &aside).map_err(io(b))?;
    if let Err(e) = std::fs::rename(a, b) {
        let _ = std::fs::rename(&aside, b);
        return Err(io(b)(e));
    }
    std::fs::rename(&aside, a).map_err(io(a))
}

/// Make a folder's entries durable (best effort: not every system can sync a folder).
fn sync_dir(dir: &Path) {
    if let Ok(f) = std::fs::File::open(dir) {
        let _ = f.sync_all();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn files(dir: &Path) -> Vec<(String, String)> {
        let mut out: Vec<(String, String)> = std::fs::read_dir(dir)
            .map(|r| {
                r.flatten()
                    .map(|e| {
                        let name = e.file_name().to_string_lossy().into_owned();
                        let text = std::fs::read_to_string(e.path()).unwrap_or_default();
                        (name, text)
                    })
                    .collect()
            })
            .unwrap_or_default();
        out.sort();
        out
    }

    #[test]
    fn commit_replaces_whole_and_drop_leaves_target_alone() {
        let root = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
        let target = root.path().join("out");
        let first = Staging::begin(&target, false, &[]).unwrap_or_else(|e| panic!("{e}"));
        std::fs::write(first.path().join("stale.txt"), "old").unwrap_or_else(|e| panic!("{e}"));
        first.commit("test 1").unwrap_or_else(|e| panic!("{e}"));
        let before = files(&target);
        assert!(before.iter().any(|(n, _)| n == "stale.txt"));
        // An uncommitted run leaves the target and no staging folder.
        let second = Staging::begin(&target, false, &[]).unwrap_or_else(|e| panic!("{e}"));
        std::fs::write(second.path().join("new.txt"), "new").unwrap_or_else(|e| panic!("{e}"));
        drop(second);
        assert_eq!(files(&target), before);
        assert_eq!(
            std::fs::read_dir(root.path()).map(|r| r.count()).ok(),
            Some(1)
        );
        // A committed one replaces everything: the stale file is gone.
        let third = Staging::begin(&target, false, &[]).unwrap_or_else(|e| panic!("{e}"));
        std::fs::write(third.path().join("new.txt"), "new").unwrap_or_else(|e| panic!("{e}"));
        third.commit("test 3").unwrap_or_else(|e| panic!("{e}"));
        let names: Vec<String> = files(&target).into_iter().map(|(n, _)| n).collect();
        assert_eq!(names, vec![MARKER.to_string(), "new.txt".to_string()]);
        assert_eq!(
            std::fs::read_dir(root.path()).map(|r| r.count()).ok(),
            Some(1)
        );
    }

    #[test]
    fn foreign_folders_and_files_are_refused() {
        let root = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
        let target = root.path().join("mine");
        std::fs::create_dir(&target).unwrap_or_else(|e| panic!("{e}"));
        std::fs::write(target.join("thesis.tex"), "x").unwrap_or_else(|e| panic!("{e}"));
        let e = Staging::begin(&target, false, &[])
            .err()
            .map(|e| e.to_string());
        assert!(e.is_some_and(|e| e.contains("--force")));
        assert!(Staging::begin(&target, true, &[]).is_ok());
        let file = root.path().join("file");
        std::fs::write(&file, "x").unwrap_or_else(|e| panic!("{e}"));
        assert!(matches!(
            Staging::begin(&file, true, &[]),
            Err(StagingError::NotAFolder(_))
        ));
        // Not even --force replaces the folder a user stands in, or one above it.
        for here in [".", ".."] {
            assert!(matches!(
                Staging::begin(Path::new(here), true, &[]),
                Err(StagingError::HoldsCurrentDir(_))
            ));
        }
    }

    #[test]
    fn a_target_holding_an_input_is_refused_before_anything_is_written() {
        let root = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
        let target = root.path().join("out");
        let first = Staging::begin(&target, false, &[]).unwrap_or_else(|e| panic!("{e}"));
        first.commit("test").unwrap_or_else(|e| panic!("{e}"));
        let inside = target.join("scenario.json");
        std::fs::write(&inside, "{}").unwrap_or_else(|e| panic!("{e}"));
        let outside = root.path().join("model.json");
        std::fs::write(&outside, "{}").unwrap_or_else(|e| panic!("{e}"));
        // A link outside that points inside is inside; so is the target itself.
        let link = root.path().join("link.json");
        std::os::unix::fs::symlink(&inside, &link).unwrap_or_else(|e| panic!("{e}"));
        for (what, input) in [("scenario", &inside), ("log", &link), ("shard", &target)] {
            let inputs = [("model", outside.as_path()), (what, input.as_path())];
            let e = Staging::begin(&target, true, &inputs).err();
            let Some(StagingError::HoldsInput {
                what: w, input: i, ..
            }) = e
            else {
                panic!("{what}: {e:?}");
            };
            assert_eq!((w.as_str(), i), (what, input.display().to_string()));
        }
        // Nothing was staged, and the input is still there.
        assert_eq!(
            std::fs::read_dir(root.path()).map(|r| r.count()).ok(),
            Some(3)
        );
        assert!(inside.is_file());
        assert!(Staging::begin(&target, false, &[("model", &outside)]).is_ok());
    }

    #[test]
    fn names_that_leave_no_room_for_the_staging_folder_are_refused() {
        let root = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
        // 255 − 1 − 13 − 10 = 231 bytes fit, 232 do not.
        assert_eq!(MAX_NAME, 231);
        assert!(check_name(&"a".repeat(231)).is_ok());
        let long = root.path().join("b".repeat(232));
        let e = Staging::begin(&long, false, &[]).err();
        assert!(matches!(e, Some(StagingError::BadName(..))), "{e:?}");
        assert!(!long.exists());
        for bad in ["", ".", "..", "a/b"] {
            assert!(check_name(bad).is_err(), "{bad}");
        }
    }
}
