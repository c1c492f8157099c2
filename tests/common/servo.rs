//! The servo's generated observers and a trajectory to step them on, shared by the tests that
//! use them (`#[path = "common/servo.rs"] mod servo_gen;`).

mod gen {
    lda_macros::observers!("models/servo.json", module = servo);
}
pub use gen::servo;

/// A smooth trajectory with speed reversals (the friction switches), on the stack.
pub fn sample(t: f64) -> ([f64; servo::NY], [f64; servo::NU], [f64; servo::NR]) {
    let (a, w) = ((0.5 * t).sin(), 0.5 * (0.5 * t).cos());
    (
        [a, 100.0 * w, 6.8 * (3.0 * t).cos()],
        [0.3 * (2.0 * t).sin()],
        [
            (0.2 * t).sin(),
            0.2 * (0.2 * t).cos(),
            t.sin(),
            t.cos(),
            -t.sin(),
        ],
    )
}
