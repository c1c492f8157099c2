lda_macros::observers!("models/servo.json", float = f32, float = f64);

fn main() {}
