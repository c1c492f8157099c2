lda_macros::observers!("lda-macros/tests/models/undetectable.json");

fn main() {}
