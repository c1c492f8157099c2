//! The parquet reader of `lda replay` on arbitrary bytes (seeds: tests/fuzz/corpus/parquet/).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    lda_fuzz::replay(data, "parquet", &["t", "a_g", "u", "q3_dot"]);
});
