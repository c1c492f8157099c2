//! `observers!` on the servo model expands to code that compiles.

mod m {
    lda_macros::observers!("../models/servo.json", module = servo);
}

/// Every option at once (and a trailing comma) is accepted.
mod all {
    lda_macros::observers!(
        "../models/servo.json",
        poles(d1 = "-90,-90,-90", d2 = "-50+20i,-50-20i"),
        gains(d3 = "100"),
        float = f32,
        substeps = 2,
        correction = false,
        module = servo_frozen,
    );
}

#[test]
fn expands() {}
