lda_macros::observers!("models/servo.json", poles(d9 = "-90,-90,-90"));

fn main() {}
