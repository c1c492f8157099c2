lda_macros::observers!("models/servo.json", float = "f32");

fn main() {}
