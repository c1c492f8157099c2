//! The servo's generated observers and a trajectory to step them on, shared by the tests that
//! use them (`#[path = "common/servo.rs"] mod servo_gen;`).

mod gen {
    lda_macros::observers!("models/servo.json", module = servo);
}
pub use gen::servo;

#[path = "trajectory.rs"]
mod trajectory;
pub use trajectory::sample;
