//! The floating-point types the kernel runs in: `f64` (the host, the generic runtime) and
//! `f32` (targets without a double-precision unit).
//!
//! The transcendental functions come from `libm`, never from `std`, so that the host and a
//! `no_std` target compute the same bits for the same type.

use core::cmp::Ordering;
use core::fmt::Debug;
use core::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign};

/// A floating-point type of the kernel: IEEE arithmetic plus what the observers need.
pub trait Real:
    Copy
    + Default
    + PartialEq
    + PartialOrd
    + Debug
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + DivAssign
    + 'static
{
    /// 0.
    const ZERO: Self;
    /// 1.
    const ONE: Self;
    /// Not a number.
    const NAN: Self;
    /// +∞.
    const INFINITY: Self;
    /// −∞.
    const NEG_INFINITY: Self;

    /// The nearest value of this type to `v` (a literal of the kernel's code).
    fn from_f64(v: f64) -> Self;
    /// This value as `f64` (exact).
    fn to_f64(self) -> f64;
    /// `n` as this type (a sample or step count).
    fn from_u64(n: u64) -> Self;
    /// |x|.
    fn abs(self) -> Self;
    /// Whether x is NaN.
    fn is_nan(self) -> bool;
    /// Whether x is neither infinite nor NaN.
    fn is_finite(self) -> bool;
    /// The IEEE total order (for choosing stencils deterministically).
    fn total_cmp(&self, other: &Self) -> Ordering;
    /// The smaller of two non-NaN values (as the type's `min`).
    fn min(self, other: Self) -> Self;
    /// The larger of two non-NaN values (as the type's `max`).
    fn max(self, other: Self) -> Self;
    /// The exponent `n` if x is an integer with |n| ≤ 64 (a power computed by products).
    fn small_integer(self) -> Option<i32>;
    /// x^y (libm).
    fn pow(self, y: Self) -> Self;
    /// sin x (libm).
    fn sin(self) -> Self;
    /// (sin x, cos x) in one argument reduction (libm; the same bits as [`Real::sin`] and
    /// [`Real::cos`]).
    fn sincos(self) -> (Self, Self);
    /// cos x (libm).
    fn cos(self) -> Self;
    /// tan x (libm).
    fn tan(self) -> Self;
    /// eˣ (libm).
    fn exp(self) -> Self;
    /// ln x (libm).
    fn ln(self) -> Self;
    /// √x (libm).
    fn sqrt(self) -> Self;
}

macro_rules! real {
    ($t:ident, $pow:ident, $sin:ident, $sincos:ident, $cos:ident, $tan:ident, $exp:ident, $log:ident, $sqrt:ident) => {
        impl Real for $t {
            const ZERO: Self = 0.0;
            const ONE: Self = 1.0;
            const NAN: Self = $t::NAN;
            const INFINITY: Self = $t::INFINITY;
            const NEG_INFINITY: Self = $t::NEG_INFINITY;

            #[inline]
            fn from_f64(v: f64) -> Self {
                v as $t
            }
            #[inline]
            fn to_f64(self) -> f64 {
                f64::from(self)
            }
            #[inline]
            fn from_u64(n: u64) -> Self {
                n as $t
            }
            #[inline]
            fn abs(self) -> Self {
                $t::abs(self)
            }
            #[inline]
            fn is_nan(self) -> bool {
                $t::is_nan(self)
            }
            #[inline]
            fn is_finite(self) -> bool {
                $t::is_finite(self)
            }
            #[inline]
            fn total_cmp(&self, other: &Self) -> Ordering {
                $t::total_cmp(self, other)
            }
            #[inline]
            fn min(self, other: Self) -> Self {
                $t::min(self, other)
            }
            #[inline]
            fn max(self, other: Self) -> Self {
                $t::max(self, other)
            }
            #[inline]
            fn small_integer(self) -> Option<i32> {
                (self == (self as i32) as $t && $t::abs(self) <= 64.0).then_some(self as i32)
            }
            #[inline]
            fn pow(self, y: Self) -> Self {
                libm::$pow(self, y)
            }
            #[inline]
            fn sin(self) -> Self {
                libm::$sin(self)
            }
            #[inline]
            fn sincos(self) -> (Self, Self) {
                libm::$sincos(self)
            }
            #[inline]
            fn cos(self) -> Self {
                libm::$cos(self)
            }
            #[inline]
            fn tan(self) -> Self {
                libm::$tan(self)
            }
            #[inline]
            fn exp(self) -> Self {
                libm::$exp(self)
            }
            #[inline]
            fn ln(self) -> Self {
                libm::$log(self)
            }
            #[inline]
            fn sqrt(self) -> Self {
                libm::$sqrt(self)
            }
        }
    };
}

real!(f64, pow, sin, sincos, cos, tan, exp, log, sqrt);
real!(f32, powf, sinf, sincosf, cosf, tanf, expf, logf, sqrtf);
