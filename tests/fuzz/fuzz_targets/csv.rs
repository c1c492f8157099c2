//! The csv reader of `lda replay` on arbitrary bytes (seeds: tests/fuzz/corpus/csv/).
#![no_main]

#[path = "common.rs"]
mod common;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    common::replay(data, "csv", &["t", "a_g", "u", "q3_dot"]);
});
