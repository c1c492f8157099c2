lda_macros::observers!("lda-macros/tests/models/exponent_overflow.json");

fn main() {}
