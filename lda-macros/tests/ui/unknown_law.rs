lda_macros::observers!("models/servo.json", identification = exact);

fn main() {}
