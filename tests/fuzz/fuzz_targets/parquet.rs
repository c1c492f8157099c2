//! The parquet reader of `lda replay` on arbitrary bytes (seeds: tests/fuzz/corpus/parquet/).
#![no_main]

#[path = "common.rs"]
mod common;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    common::replay(data, "parquet", &["t", "a_g", "u", "q3_dot"]);
});
