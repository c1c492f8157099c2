//! The integration tests of lda-macros, one binary: what `observers!` expands to (run
//! against the generic runtime) and its errors at the call site (trybuild UI tests).

mod compile_fail;
mod expand;
