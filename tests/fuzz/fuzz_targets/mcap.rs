//! The MCAP reader of `lda replay` on arbitrary bytes (seeds: tests/fuzz/corpus/mcap/); the
//! first wanted column names the clock topic.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    lda_fuzz::replay(
        data,
        "mcap",
        &["/servo.t", "/servo.a_g", "/servo.u", "/servo.q3_dot"],
    );
});
