lda_macros::observers!("models/nope.json");

fn main() {}
