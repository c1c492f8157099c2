lda_macros::observers!("lda-macros/tests/models/malformed.json");

fn main() {}
