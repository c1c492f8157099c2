//! The design: residual feedback and the design value.

mod feedback;
mod value;
