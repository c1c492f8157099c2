//! One scenario run: the scenario file ([`scenario`]), what the run will cost and the limits
//! it must stay within ([`cost`]), the plant wired to the observers' model ([`rig`]), the
//! closed loop on its own thread ([`closed_loop`]), the run loop ([`simulate`]) and what it
//! records ([`trace`]).

pub mod closed_loop;
pub mod cost;
pub mod rig;
pub mod scenario;
pub mod simulate;
pub mod trace;
