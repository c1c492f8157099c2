//! Storage of fixed length: arrays for generated code (sizes known at compile time), `Vec`
//! for the generic runtime (feature `alloc`).

/// A contiguous buffer of `T` whose length is fixed when it is made.
pub trait Buffer<T: Copy>: AsRef<[T]> + AsMut<[T]> + Clone {
    /// A buffer of `len` copies of `value`; an array has its own length, whatever `len`.
    fn filled(value: T, len: usize) -> Self;
    /// A buffer holding `s`, if `s` has a length the buffer can have.
    fn from_slice(s: &[T]) -> Option<Self>;
}

impl<T: Copy, const N: usize> Buffer<T> for [T; N] {
    #[inline]
    fn filled(value: T, _len: usize) -> Self {
        [value; N]
    }

    #[inline]
    fn from_slice(s: &[T]) -> Option<Self> {
        s.try_into().ok()
    }
}

#[cfg(feature = "alloc")]
impl<T: Copy> Buffer<T> for alloc::vec::Vec<T> {
    fn filled(value: T, len: usize) -> Self {
        alloc::vec![value; len]
    }

    fn from_slice(s: &[T]) -> Option<Self> {
        Some(s.to_vec())
    }
}
