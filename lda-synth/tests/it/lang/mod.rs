//! The expression language.

mod diff;
