//! How a number is written in a message: the one law for every f64 in an error or a note,
//! here because every crate's messages can reach it (lda-runtime's `out::format` uses it).
//!
//! Rust's `{}` writes the shortest decimal that reads back to the same f64, which for 1e300
//! is a 301-digit integer and for 1e-320 a 320-digit fraction. [`Num`] keeps that shortest
//! form inside 10⁻⁶ ≤ |x| < 10⁶ (`0.5`, `20000`, `-3.25`) and switches to exponent form past
//! it (`1e300`, `1e-320`, `1.5e-7`); zero, NaN and the infinities as `{}` writes them.

use std::fmt;

/// An f64 written by the law of messages: shortest round-trip form, in exponent notation
/// outside 10⁻⁶ ≤ |x| < 10⁶.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Num(pub f64);

impl fmt::Display for Num {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let x = self.0;
        let a = x.abs();
        if x.is_finite() && a != 0.0 && !(1e-6..1e6).contains(&a) {
            write!(f, "{x:e}")
        } else {
            write!(f, "{x}")
        }
    }
}

/// `[lo, hi]` of two numbers, each by [`Num`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Span(pub [f64; 2]);

impl fmt::Display for Span {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "[{}, {}]", Num(self.0[0]), Num(self.0[1]))
    }
}

#[cfg(test)]
mod tests {
    use super::Num;

    #[test]
    fn exponent_form_past_one_millionth_and_one_million() {
        let s = |x: f64| Num(x).to_string();
        assert_eq!(s(1e300), "1e300");
        assert_eq!(s(1e-320), "1e-320");
        assert_eq!(s(-2.5e6), "-2.5e6");
        assert_eq!(s(1.5e-7), "1.5e-7");
        assert_eq!(s(999_999.5), "999999.5");
        assert_eq!(s(1e-6), "0.000001");
        assert_eq!(s(0.5), "0.5");
        assert_eq!(s(0.0), "0");
        assert_eq!(s(f64::NAN), "NaN");
        assert_eq!(s(f64::NEG_INFINITY), "-inf");
    }
}
