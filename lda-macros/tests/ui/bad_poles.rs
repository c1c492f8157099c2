lda_macros::observers!("models/servo.json", poles(d1 = "-90,x,-90"));

fn main() {}
