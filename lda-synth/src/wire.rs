//! The JSON edge of the typed values: how indices, messages and complex numbers are written.
//! Values stay typed inside the crate; these functions are only named in `serialize_with`.

use serde::Serializer;
use std::fmt::Display;

/// A 0-based index written 1-based, as the paper numbers rows.
pub(crate) fn one_based<S: Serializer>(i: &usize, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_u64(*i as u64 + 1)
}

/// A value written as its message.
pub(crate) fn display<T: Display, S: Serializer>(v: &T, s: S) -> Result<S::Ok, S::Error> {
    s.collect_str(v)
}

/// An optional value written as its message, or `null`.
pub(crate) fn display_opt<T: Display, S: Serializer>(
    v: &Option<T>,
    s: S,
) -> Result<S::Ok, S::Error> {
    match v {
        Some(v) => s.collect_str(v),
        None => s.serialize_none(),
    }
}

/// Messages written one string each.
pub(crate) fn display_all<T: Display, S: Serializer>(v: &[T], s: S) -> Result<S::Ok, S::Error> {
    s.collect_seq(v.iter().map(ToString::to_string))
}
