//! A fuzz case (an input and what the reader must do with it) and the check of a reader's
//! answer against it.

use std::fmt;

/// Invalid inputs the readers accept today and must refuse once issue 12 lands (the
/// duplicate-key, duplicate-output, zero-regressor and derivative-cycle checks are being
/// written on other branches). The fuzzer keeps generating them; see `LENIENT` in
/// `tests/it/fuzz.rs` for how acceptance is judged.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Gate {
    /// A JSON object with the same key twice (serde_json keeps the last one).
    DuplicateKey,
    /// The same name twice in a model's `outputs`.
    DuplicateOutput,
    /// A fault whose regressor is identically 0 (its size can never be identified).
    ZeroRegressor,
    /// Signals whose declared derivatives form a cycle (`a` → `b` → `a`).
    DerivativeCycle,
}

impl Gate {
    /// Every gate.
    pub const ALL: [Gate; 4] = [
        Gate::DuplicateKey,
        Gate::DuplicateOutput,
        Gate::ZeroRegressor,
        Gate::DerivativeCycle,
    ];

    /// Its name in summaries and in the names of corpus files.
    pub fn name(self) -> &'static str {
        match self {
            Gate::DuplicateKey => "duplicate-key",
            Gate::DuplicateOutput => "duplicate-output",
            Gate::ZeroRegressor => "zero-regressor",
            Gate::DerivativeCycle => "derivative-cycle",
        }
    }
}

/// What the reader must do with a case.
#[derive(Debug, Clone)]
pub enum Expect {
    /// A generated valid input: the reader accepts it.
    Valid,
    /// A known-invalid input: the reader refuses it with a message that names the file and
    /// contains every one of `marks` (a JSON path, ``column N``, a key …). A gated mutation
    /// may still be accepted while its gate is lenient.
    Invalid {
        /// Text the error message must contain besides the file.
        marks: Vec<String>,
        /// Set while the readers do not refuse this kind yet.
        gate: Option<Gate>,
        /// A model the reader accepts but its analysis must refuse (a value that is not
        /// finite at the point).
        by_analysis: bool,
    },
    /// Validity unknown (random byte flips): no panic, no hang, and an error names the file.
    Unknown,
}

impl Expect {
    /// Known invalid, with the marks its message must contain.
    pub fn invalid(marks: &[&str]) -> Expect {
        Expect::marked(marks, None, false)
    }

    /// Known invalid once `gate`'s check lands.
    pub fn gated(gate: Gate, marks: &[&str]) -> Expect {
        Expect::marked(marks, Some(gate), false)
    }

    /// A model that `Analysis::of` must refuse, with these marks.
    pub fn invalid_at_point(marks: &[&str]) -> Expect {
        Expect::marked(marks, None, true)
    }

    fn marked(marks: &[&str], gate: Option<Gate>, by_analysis: bool) -> Expect {
        Expect::Invalid {
            marks: marks.iter().map(|m| m.to_string()).collect(),
            gate,
            by_analysis,
        }
    }
}

/// One input for a reader.
#[derive(Clone)]
pub struct Case {
    /// What made it: the generator or the mutation and where it applied.
    pub label: String,
    /// The file's bytes (or the expression's text).
    pub bytes: Vec<u8>,
    /// What the reader must do.
    pub expect: Expect,
}

impl Case {
    /// A case of UTF-8 text.
    pub fn text(label: impl Into<String>, text: impl Into<String>, expect: Expect) -> Case {
        Case {
            label: label.into(),
            bytes: text.into().into_bytes(),
            expect,
        }
    }
}

/// Shown by proptest when it reports a (minimised) failing case.
impl fmt::Debug for Case {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} ({:?}):\n{}",
            self.label,
            self.expect,
            crate::fuzz::harness::printable(&self.bytes)
        )
    }
}

/// How a reader answered: accepted, or refused with this message.
pub type Answer = Result<(), String>;

/// What a case came to, for the summary of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Verdict {
    /// Valid and accepted, or invalid and refused as required.
    Pass,
    /// A gated mutation the readers still accept (allowed while the gate is lenient).
    GatedAccepted(&'static str),
    /// Unknown validity, accepted.
    UnknownAccepted,
    /// Unknown validity, refused.
    UnknownRefused,
}

/// Judge `answer` (the reader's, for the file named `file`) against the case; `lenient`
/// lists the gates whose mutations may still be accepted. `Err` says what is wrong.
pub fn judge(
    case: &Case,
    file: &str,
    answer: &Answer,
    lenient: &[Gate],
) -> Result<Verdict, String> {
    match (&case.expect, answer) {
        (Expect::Valid, Ok(())) => Ok(Verdict::Pass),
        (Expect::Valid, Err(m)) => Err(format!("a valid input was refused: {m}")),
        (Expect::Invalid { marks, .. }, Err(m)) => {
            localised(m, file, marks)?;
            Ok(Verdict::Pass)
        }
        (Expect::Invalid { gate: Some(g), .. }, Ok(())) if lenient.contains(g) => {
            Ok(Verdict::GatedAccepted(g.name()))
        }
        (Expect::Invalid { .. }, Ok(())) => Err("an invalid input was accepted".to_string()),
        (Expect::Unknown, Ok(())) => Ok(Verdict::UnknownAccepted),
        (Expect::Unknown, Err(m)) => {
            localised(m, file, &[])?;
            Ok(Verdict::UnknownRefused)
        }
    }
}

/// The message names the file (when there is one) and contains every mark.
fn localised(message: &str, file: &str, marks: &[String]) -> Result<(), String> {
    let missing: Vec<&str> = std::iter::once(file)
        .filter(|f| !f.is_empty())
        .chain(marks.iter().map(String::as_str))
        .filter(|m| !message.contains(m))
        .collect();
    if missing.is_empty() {
        Ok(())
    } else {
        Err(format!("the error does not say {missing:?}: {message}"))
    }
}
