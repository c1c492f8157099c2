//! The errors of `observers!` at the call site (trybuild UI tests).
//!
//! trybuild compiles each case inside `target/tests/trybuild/`, where `CARGO_MANIFEST_DIR`
//! no longer points at a directory with the models, so the cases name their files relative to
//! the workspace root through `LDA_MANIFEST_DIR`, as `lda derive` run from there would.

#[test]
fn ui() {
    std::env::set_var(
        "LDA_MANIFEST_DIR",
        concat!(env!("CARGO_MANIFEST_DIR"), "/.."),
    );
    trybuild::TestCases::new().compile_fail("tests/ui/*.rs");
}
