lda_macros::observers!("lda-macros/tests/models/unknown_name.json");

fn main() {}
