//! An expression in serde formats is its text: written as it prints, read by parsing.

use super::Expr;

impl serde::Serialize for Expr {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        // The text `Display` writes; a zero (most entries of a large model's Φ̇ and P) and a
        // name without the formatting machinery.
        match self {
            Expr::Num(v) if *v == 0.0 && v.is_sign_positive() => s.serialize_str("0"),
            Expr::Name(n) => s.serialize_str(n),
            _ => s.collect_str(self),
        }
    }
}

impl<'de> serde::Deserialize<'de> for Expr {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Expr, D::Error> {
        let text = String::deserialize(d)?;
        Expr::parse(&text).map_err(serde::de::Error::custom)
    }
}
