//! How numbers are written in text for people: the one home of the laws every text view
//! follows (`lda`'s console and `report.md`, and this crate's campaign `summary.txt`).
//! JSON stays numeric and never comes here.
//!
//! Each law has one function, named for the precision it keeps; a view picks the law that
//! fits what it shows:
//!
//! | law | precision | e.g. | for |
//! |---|---|---|---|
//! | [`six_digits`] | 6 significant digits, trailing zeros dropped | `0.0333333`, `1.37174e-6` | values a design or a spec gives (matrices, gains, sensitivities) |
//! | [`four_digits`] | 4 significant digits, zeros kept | `0.05277`, `1.234e-5` | the aligned columns of quantile tables |
//! | [`two_digits`] | 2 significant digits, whole from 100, `m·10ⁿ` from 10⁴ | `0.0012`, `264`, `2.6·10⁵` | measured and predicted results |
//! | [`two_digits_sci`] | 2 significant digits as `m·10ⁿ` | `1.0·10⁻⁷` | absolute errors |
//! | [`three_digits_exp`] | up to 3 significant digits, exponent form | `5e-5`, `8.33e-5` | time steps |
//! | [`percent`] | [`two_digits`] of 100·x, then ` %` | `0.35 %`, `4.3·10⁵ %` | a result as a percentage |
//! | [`percent_given`] | [`six_digits`] of 100·x, then ` %` | `5 %`, `0.5 %` | a percentage someone asked for (a target) |
//! | [`percent_fixed`] | fixed decimals, then `%` | `1.307%` | console lines of a run, aligned line under line |
//! | [`pole`] | [`six_digits`] of each part, a conjugate pair once | `-90`, `-50 ± 20i` | closed-loop poles |
//! | [`message`] ([`Num`]) | shortest round-trip, exponent form outside 10⁻⁶ ≤ \|x\| < 10⁶ | `0.02`, `1e300`, `1e-320` | a value someone gave, quoted back in an error or a note |
//!
//! [`Num`] lives in `lda_synth::input::number` so that lda-synth's own messages follow the
//! same law (lda-synth cannot depend on this crate); every message of either crate and of
//! `lda` writes its numbers through it.
//!
//! A value that is not there is [`NONE`] (`—`); [`two_digits`] writes a NaN so too and an
//! infinite value `∞` (an estimate that diverged).

pub use lda_synth::input::number::{Num, Span};
use num_complex::Complex64;

/// A value quoted in a message: [`Num`]'s shortest round-trip form, in exponent notation
/// outside 10⁻⁶ ≤ |x| < 10⁶ (`1e300`, not 301 digits).
pub fn message(x: f64) -> String {
    Num(x).to_string()
}

/// What a table shows where it has no value.
pub const NONE: &str = "—";

/// `x` with at most 6 significant digits, trailing zeros dropped; exponent form
/// (`1.37200e-6`) outside 10⁻⁴ ≤ |x| < 10⁶; `0` for zero.
pub fn six_digits(x: f64) -> String {
    if x == 0.0 {
        return "0".into();
    }
    let a = x.abs();
    if !(1e-4..1e6).contains(&a) {
        return format!("{x:.5e}");
    }
    let decimals = (5 - a.log10().floor() as i32).max(0) as usize;
    let s = format!("{x:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// `x` with 4 significant digits, zeros kept so that columns align; exponent form
/// (`1.234e-5`) outside 10⁻³ ≤ |x| < 10⁵; `0` for zero.
pub fn four_digits(x: f64) -> String {
    if x == 0.0 {
        return "0".into();
    }
    if (1e-3..1e5).contains(&x.abs()) {
        let decimals = (3 - x.abs().log10().floor() as i32).max(0) as usize;
        format!("{x:.decimals$}")
    } else {
        format!("{x:.3e}")
    }
}

/// `x` with two significant digits: decimals below 100 (`0.0012`, `1.3`, `32`), whole from
/// 100 on (`264`), a power of ten from 10⁴ on (`2.6·10⁵`); [`NONE`] for NaN, `∞` or `−∞`.
pub fn two_digits(x: f64) -> String {
    if x.is_nan() {
        return NONE.into();
    }
    if x.is_infinite() {
        return if x > 0.0 { "∞" } else { "−∞" }.into();
    }
    if x == 0.0 {
        return "0".into();
    }
    match exponent(x) {
        e if e >= 4 => two_digits_sci(x),
        e if e >= 2 => format!("{x:.0}"),
        e => {
            let decimals = (1 - e).max(0) as usize;
            format!("{x:.decimals$}")
        }
    }
}

/// `x` with two significant digits as `m·10ⁿ` (`m` alone for n = 0); not finite as
/// [`two_digits`] writes it.
pub fn two_digits_sci(x: f64) -> String {
    if !x.is_finite() {
        return two_digits(x);
    }
    let s = format!("{x:.1e}");
    let (m, e) = s.split_once('e').unwrap_or((&s, "0"));
    if e == "0" {
        return m.to_string();
    }
    format!("{m}·10{}", superscript(e))
}

/// `x` in exponent form with at most three significant digits, trailing zeros dropped:
/// `5e-5`, `8.33e-5`.
pub fn three_digits_exp(x: f64) -> String {
    let s = format!("{x:.2e}");
    match s.split_once('e') {
        Some((m, e)) if m.contains('.') => {
            format!("{}e{e}", m.trim_end_matches('0').trim_end_matches('.'))
        }
        _ => s,
    }
}

/// A fraction as a percentage of two significant digits ([`two_digits`] of 100·x):
/// `0.35 %`, `264 %`, `4.3·10⁵ %`; `∞` or [`NONE`] where it is not finite.
pub fn percent(fraction: f64) -> String {
    let p = 100.0 * fraction;
    if p.is_finite() {
        format!("{} %", two_digits(p))
    } else {
        two_digits(p)
    }
}

/// A fraction someone gave (a target, a rate asked for) as a percentage with the digits it
/// was given in ([`six_digits`] of 100·x): `5 %`, `0.5 %`.
pub fn percent_given(fraction: f64) -> String {
    format!("{} %", six_digits(100.0 * fraction))
}

/// A fraction as a percentage with `decimals` decimals and no space: `1.307%`. For the
/// console lines of a run, which align line under line.
pub fn percent_fixed(fraction: f64, decimals: usize) -> String {
    format!("{:.decimals$}%", 100.0 * fraction)
}

/// A pole as `-90`, or a complex one as `-50 ± 20i` (its conjugate is written with it:
/// write the member with `im ≥ 0` only), each part with [`six_digits`].
pub fn pole(p: Complex64) -> String {
    if p.im == 0.0 {
        six_digits(p.re)
    } else {
        format!("{} ± {}i", six_digits(p.re), six_digits(p.im.abs()))
    }
}

/// The decimal exponent of `x` once rounded to two significant digits (9.96 → 1).
fn exponent(x: f64) -> i32 {
    // Read from the formatted number, so that the rounding decides it (log10 of 0.001 may
    // floor to −4).
    let s = format!("{x:.1e}");
    s.rsplit('e')
        .next()
        .and_then(|e| e.parse().ok())
        .unwrap_or(0)
}

/// An exponent such as `-7` in superscript digits: `⁻⁷`.
fn superscript(e: &str) -> String {
    e.chars()
        .map(|c| match c {
            '-' => '⁻',
            '0' => '⁰',
            '1' => '¹',
            '2' => '²',
            '3' => '³',
            '4' => '⁴',
            '5' => '⁵',
            '6' => '⁶',
            '7' => '⁷',
            '8' => '⁸',
            '9' => '⁹',
            other => other,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn six_digits_drop_trailing_zeros_and_go_exponent_at_the_ends() {
        assert_eq!(six_digits(0.0), "0");
        assert_eq!(six_digits(-0.0), "0");
        assert_eq!(six_digits(1.0 / 30.0), "0.0333333");
        assert_eq!(six_digits(24300.0), "24300");
        assert_eq!(six_digits(-79.87991), "-79.8799");
        assert_eq!(six_digits(1.37174211e-6), "1.37174e-6");
        assert_eq!(six_digits(1.0e-6), "1.00000e-6");
        assert_eq!(six_digits(2.5e6), "2.50000e6");
    }

    #[test]
    fn four_digits_keep_their_zeros() {
        assert_eq!(four_digits(0.0), "0");
        assert_eq!(four_digits(0.05277373), "0.05277");
        assert_eq!(four_digits(12.5), "12.50");
        assert_eq!(four_digits(1.2345e-5), "1.234e-5");
        assert_eq!(four_digits(123456.0), "1.235e5");
    }

    #[test]
    fn two_digits_follow_the_reports_rule() {
        assert_eq!(two_digits(0.0012345), "0.0012");
        assert_eq!(two_digits(0.35), "0.35");
        assert_eq!(two_digits(1.307), "1.3");
        assert_eq!(two_digits(9.96), "10");
        assert_eq!(two_digits(32.4), "32");
        assert_eq!(two_digits(264.47), "264");
        assert_eq!(two_digits(263466.7), "2.6·10⁵");
        assert_eq!(two_digits(f64::NAN), NONE);
        assert_eq!(two_digits(f64::INFINITY), "∞");
        assert_eq!(two_digits(f64::NEG_INFINITY), "−∞");
        assert_eq!(two_digits_sci(1.04e-7), "1.0·10⁻⁷");
        assert_eq!(two_digits_sci(2.0), "2.0");
    }

    #[test]
    fn percentages() {
        assert_eq!(percent(0.0035), "0.35 %");
        assert_eq!(percent(2634.667), "2.6·10⁵ %");
        assert_eq!(percent(f64::INFINITY), "∞");
        assert_eq!(percent_given(0.05), "5 %");
        assert_eq!(percent_fixed(0.01307, 3), "1.307%");
        assert_eq!(percent_fixed(0.087, 1), "8.7%");
    }

    #[test]
    fn steps_and_poles() {
        assert_eq!(three_digits_exp(5e-5), "5e-5");
        assert_eq!(three_digits_exp(1.0 / 12000.0), "8.33e-5");
        assert_eq!(pole(Complex64::new(-90.0, 0.0)), "-90");
        assert_eq!(pole(Complex64::new(-50.0, -20.0)), "-50 ± 20i");
    }
}
