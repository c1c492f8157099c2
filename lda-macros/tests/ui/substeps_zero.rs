lda_macros::observers!("models/servo.json", substeps = 0);

fn main() {}
