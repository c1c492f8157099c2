//! Write N copies of `models/servo.json` side by side (`lda_test_support::servos`) for timing
//! `lda derive` and `lda isolability` on independent parts.
//!
//! `cargo run --release --example servos -- N FILE`, e.g.
//! `cargo run --release --example servos -- 24 /tmp/servo24.json` and then
//! `time target/release/lda derive /tmp/servo24.json`.

use lda_test_support::servos;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (Some(n), Some(file)) = (args.first(), args.get(1)) else {
        eprintln!("usage: servos N FILE");
        return ExitCode::from(2);
    };
    let Ok(n) = n.parse::<usize>() else {
        eprintln!("N must be a whole number, not `{n}`");
        return ExitCode::from(2);
    };
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/models/servo.json");
    let servo = match std::fs::read_to_string(path) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("{path}: {e}");
            return ExitCode::from(3);
        }
    };
    if let Err(e) = std::fs::write(file, servos::side_by_side(&servo, n.max(1))) {
        eprintln!("{file}: {e}");
        return ExitCode::from(3);
    }
    ExitCode::SUCCESS
}
