//! The csv reader of `lda replay` on arbitrary bytes (seeds: tests/fuzz/corpus/csv/).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    lda_fuzz::replay(data, "csv", &["t", "a_g", "u", "q3_dot"]);
});
