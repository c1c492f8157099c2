lda_macros::observers!("models/servo.json", steps = 2);

fn main() {}
