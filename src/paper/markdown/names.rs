//! How the report names what its tables show: variants and units.

use lda_synth::Design;

/// A variant's name for the tables: `drift-free` for `drift_free`.
pub(super) fn variant_label(name: &str) -> String {
    name.replace('_', "-")
}

/// The unit of fault `f`'s size, from its identification law.
pub(super) fn unit_of<'a>(d: &'a Design, f: &str) -> &'a str {
    d.observers
        .iter()
        .find(|o| o.fault == f)
        .map(|o| o.identification.unit.as_str())
        .filter(|u| !u.is_empty())
        .unwrap_or("model units")
}
