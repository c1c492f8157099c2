//! `lda glossary [TERM]`: the terms the outputs print (`src/glossary.md`, compiled in, so
//! that it is at hand wherever the binary is).

use crate::failure::Failure;
use std::process::ExitCode;

/// The glossary, as the repository has it.
pub const GLOSSARY: &str = include_str!("../glossary.md");

/// Print the whole glossary, or the entries (paragraphs) whose bold term contains `term`.
pub fn run(term: Option<&str>) -> Result<ExitCode, Failure> {
    let Some(term) = term else {
        print!("{GLOSSARY}");
        return Ok(ExitCode::SUCCESS);
    };
    let found = entries(term);
    if found.is_empty() {
        return Err(Failure::input(format!(
            "no term of the glossary contains `{term}`; `lda glossary` prints them all"
        )));
    }
    println!("{}", found.join("\n\n"));
    Ok(ExitCode::SUCCESS)
}

/// The paragraphs of the glossary with a bold term containing `term` (any case).
pub fn entries(term: &str) -> Vec<&'static str> {
    let want = term.to_lowercase();
    GLOSSARY
        .split("\n\n")
        .filter(|p| bold_terms(p).any(|t| t.to_lowercase().contains(&want)))
        .map(str::trim)
        .collect()
}

/// The `**bold**` terms of a paragraph.
pub fn bold_terms(paragraph: &str) -> impl Iterator<Item = &str> {
    paragraph.split("**").skip(1).step_by(2)
}
