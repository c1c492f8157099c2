//! The functions of the model expression language, as the expression evaluator, the
//! generic runtime and generated code all compute them.
//!
//! One definition per function is what makes the three agree bit for bit: `a^b` with an
//! integral exponent $|b| \le 64$ is the exact product by repeated squaring (as a compiler
//! would expand `x*x`), everything else is `libm`.

use crate::Real;

/// `a^b`: for an integral exponent with |b| ≤ 64 the product by repeated squaring (the
/// reciprocal of it for b < 0), otherwise `pow`.
#[inline]
pub fn powr<R: Real>(a: R, b: R) -> R {
    match b.small_integer() {
        Some(n) if n < 0 => R::ONE / powi(a, n.unsigned_abs()),
        Some(n) => powi(a, n.unsigned_abs()),
        None => a.pow(b),
    }
}

/// `x^n` by repeated squaring, in a fixed order of operations.
#[inline]
pub fn powi<R: Real>(x: R, n: u32) -> R {
    let (mut acc, mut base, mut n) = (R::ONE, x, n);
    loop {
        if n & 1 == 1 {
            acc *= base;
        }
        n >>= 1;
        if n == 0 {
            return acc;
        }
        base *= base;
    }
}

/// `sign(x)`: ±1 for nonzero `x`; zeros and NaN are returned unchanged.
#[inline]
pub fn sign<R: Real>(x: R) -> R {
    if x == R::ZERO || x.is_nan() {
        x
    } else if x > R::ZERO {
        R::ONE
    } else {
        -R::ONE
    }
}

/// Clamps `x` to `[-|limit|, |limit|]`, propagating NaN.
#[inline]
pub fn sat<R: Real>(x: R, limit: R) -> R {
    let limit = limit.abs();
    if x.is_nan() || limit.is_nan() {
        R::NAN
    } else if x > limit {
        limit
    } else if x < -limit {
        -limit
    } else {
        x
    }
}

/// Minimum of two, NaN if either is NaN.
#[inline]
pub fn min2<R: Real>(a: R, b: R) -> R {
    if a.is_nan() || b.is_nan() {
        R::NAN
    } else {
        a.min(b)
    }
}

/// Maximum of two, NaN if either is NaN.
#[inline]
pub fn max2<R: Real>(a: R, b: R) -> R {
    if a.is_nan() || b.is_nan() {
        R::NAN
    } else {
        a.max(b)
    }
}

/// sin x.
#[inline]
pub fn sin<R: Real>(x: R) -> R {
    x.sin()
}

/// (sin x, cos x), bit for bit [`sin`] and [`cos`], in one argument reduction.
#[inline]
pub fn sincos<R: Real>(x: R) -> (R, R) {
    x.sincos()
}

/// cos x.
#[inline]
pub fn cos<R: Real>(x: R) -> R {
    x.cos()
}

/// tan x.
#[inline]
pub fn tan<R: Real>(x: R) -> R {
    x.tan()
}

/// eˣ.
#[inline]
pub fn exp<R: Real>(x: R) -> R {
    x.exp()
}

/// ln x (NaN for x < 0).
#[inline]
pub fn ln<R: Real>(x: R) -> R {
    x.ln()
}

/// √x (NaN for x < 0).
#[inline]
pub fn sqrt<R: Real>(x: R) -> R {
    x.sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integral_powers_are_products_and_others_libm() {
        assert_eq!(powr(3.0f64, 4.0), 81.0);
        assert_eq!(powr(2.0f64, -3.0), 0.125);
        assert_eq!(powr(-2.0f64, 3.0), -8.0);
        assert_eq!(powr(5.0f64, -0.0), 1.0);
        assert_eq!(powr(2.0f64, 0.5), libm::pow(2.0, 0.5));
        assert_eq!(powr(2.0f64, 65.0), libm::pow(2.0, 65.0));
        // 1.1^3 by the product (1.1·1.1)·1.1's squaring order: acc = x, base = x², acc·base.
        let x = 1.1f64;
        assert_eq!(powr(x, 3.0).to_bits(), (x * (x * x)).to_bits());
    }

    #[test]
    fn sincos_is_sin_and_cos_bit_for_bit() {
        // libm shares the argument reduction and the kernels; sampled over many scales.
        let mut x = 1e-9f64;
        while x < 1e9 {
            for v in [x, -x, x * 1.37, -x * 0.61] {
                let (s, c) = sincos(v);
                assert_eq!(
                    (s.to_bits(), c.to_bits()),
                    (sin(v).to_bits(), cos(v).to_bits()),
                    "{v}"
                );
                let f = v as f32;
                let (sf, cf) = sincos(f);
                assert_eq!(
                    (sf.to_bits(), cf.to_bits()),
                    (sin(f).to_bits(), cos(f).to_bits()),
                    "{f}"
                );
            }
            x *= 1.01;
        }
    }

    #[test]
    fn sign_sat_min_max_keep_zeros_and_nan() {
        assert_eq!(sign(-0.0f64).to_bits(), (-0.0f64).to_bits());
        assert!(sign(f64::NAN).is_nan());
        assert_eq!((sign(-3.0f64), sign(0.5f32)), (-1.0, 1.0));
        assert_eq!(
            (sat(2.0f64, -1.5), sat(-2.0f64, 1.5), sat(0.3f64, 1.0)),
            (1.5, -1.5, 0.3)
        );
        assert!(sat(f64::NAN, 1.0).is_nan() && sat(1.0, f64::NAN).is_nan());
        assert!(min2(1.0, f64::NAN).is_nan() && max2(f64::NAN, 1.0).is_nan());
        assert_eq!((min2(1.0f64, 2.0), max2(1.0f64, 2.0)), (1.0, 2.0));
    }
}
