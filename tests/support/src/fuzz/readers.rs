//! The four readers, each run on a case under the harness: what it answered and for which
//! file name, or (as `Err`) a panic or a broken invariant with its message.

use crate::fuzz::case::{Answer, Case, Expect};
use crate::fuzz::harness::guarded;
use lda_runtime::run::scenario::Scenario;
use lda_synth::diagnose::check::Reference;
use lda_synth::lang::expr::Expr;
use lda_synth::{Analysis, Design, Model};
use std::path::PathBuf;

/// What a reader said about a case.
pub struct Read {
    /// Accepted, or refused with this message.
    pub answer: Answer,
    /// The file name its messages must contain (empty for expressions).
    pub file: String,
    /// For models that were accepted: whether analysis and design accepted them too.
    pub analysis: Option<Answer>,
}

/// A temporary folder for the files of one test's cases.
pub struct Scratch {
    dir: tempfile::TempDir,
}

impl Default for Scratch {
    fn default() -> Scratch {
        Scratch::new()
    }
}

impl Scratch {
    /// A new, empty folder.
    pub fn new() -> Scratch {
        Scratch {
            dir: tempfile::tempdir().unwrap_or_else(|e| panic!("temporary folder: {e}")),
        }
    }

    /// `bytes` written to `name` in the folder.
    fn write(&self, name: &str, bytes: &[u8]) -> PathBuf {
        let path = self.dir.path().join(name);
        std::fs::write(&path, bytes).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        path
    }
}

/// The name models read from text are given.
const MODEL_NAME: &str = "fuzz/model.json";

/// The model reader (from text where the bytes are UTF-8, else from a file); then, on an
/// accepted model (but a gated one), `Analysis::of` and `Design::new`, whose answer counts
/// only for the cases that are for them (values that are not finite at the point); their
/// errors must name the file all the same.
pub fn model(case: &Case, scratch: &Scratch) -> Result<Read, String> {
    let (parsed, file) = match std::str::from_utf8(&case.bytes) {
        Ok(text) => (
            guarded("model reader", &case.bytes, || {
                Model::from_json_str(text, MODEL_NAME)
            })?,
            MODEL_NAME.to_string(),
        ),
        Err(_) => {
            let path = scratch.write("model.json", &case.bytes);
            let read = guarded("model reader", &case.bytes, || Model::from_file(&path))?;
            (read, path.display().to_string())
        }
    };
    let model = match parsed {
        Ok(m) => m,
        Err(e) => return Ok(refused(e.to_string(), file)),
    };
    // A gated mutation the reader should have refused is not analysed: the analysis of a
    // derivative cycle, for one, takes seconds (corpus/model/slow-derivative-cycle-…).
    if matches!(case.expect, Expect::Invalid { gate: Some(_), .. }) {
        return Ok(Read {
            answer: Ok(()),
            file,
            analysis: None,
        });
    }
    let analysis = guarded("model analysis and design", &case.bytes, || {
        let analysis = Analysis::of(&model).map_err(|e| e.to_string())?;
        Design::new(&analysis).map(drop).map_err(|e| e.to_string())
    })?;
    if let Err(e) = &analysis {
        if !e.contains(&file) {
            return Err(format!("the analysis' error does not name {file}: {e}"));
        }
    }
    let answer = match case.expect {
        Expect::Invalid {
            by_analysis: true, ..
        } => analysis.clone(),
        _ => Ok(()),
    };
    Ok(Read {
        answer,
        file,
        analysis: Some(analysis),
    })
}

fn refused(message: String, file: String) -> Read {
    Read {
        answer: Err(message),
        file,
        analysis: None,
    }
}

/// The reference reader, against `servo`.
pub fn reference(case: &Case, scratch: &Scratch, servo: &Model) -> Result<Read, String> {
    let path = scratch.write("reference.json", &case.bytes);
    let read = guarded("reference reader", &case.bytes, || {
        Reference::from_file(&path, servo).map(drop)
    })?;
    Ok(Read {
        answer: read.map_err(|e| e.to_string()),
        file: path.display().to_string(),
        analysis: None,
    })
}

/// The scenario reader.
pub fn scenario(case: &Case, scratch: &Scratch) -> Result<Read, String> {
    let path = scratch.write("scenario.json", &case.bytes);
    let read = guarded("scenario reader", &case.bytes, || {
        Scenario::from_file(&path).map(drop)
    })?;
    Ok(Read {
        answer: read.map_err(|e| e.to_string()),
        file: path.display().to_string(),
        analysis: None,
    })
}

/// The expression parser, with its invariants: an error's column lies within the text (or
/// one past its end), and an accepted expression prints as text that parses back and prints
/// the same.
pub fn expr(case: &Case) -> Result<Read, String> {
    let text = String::from_utf8_lossy(&case.bytes).into_owned();
    let parsed = guarded("expr parser", &case.bytes, || {
        let parsed = Expr::parse(&text);
        let again = parsed.as_ref().ok().map(|e| Expr::parse(&e.to_string()));
        (parsed, again)
    })?;
    let answer = match parsed {
        (Err(e), _) => {
            let end = text.chars().count() + 1;
            if !(1..=end).contains(&e.column) {
                return Err(format!("column {} outside 1..={end}", e.column));
            }
            Err(e.to_string())
        }
        (Ok(e), Some(again)) if again.as_ref().map(ToString::to_string) != Ok(e.to_string()) => {
            return Err(format!("`{e}` parses back as {again:?}"));
        }
        (Ok(_), _) => Ok(()),
    };
    Ok(Read {
        answer,
        file: String::new(),
        analysis: None,
    })
}
