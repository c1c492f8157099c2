//! A small decoder of ROS 2 CDR messages (plain XCDR1, as `rmw` writes them to rosbag2 and
//! MCAP): the two message types the MCAP reader decodes, `sensor_msgs/msg/JointState` and
//! `std_msgs/msg/Float64`.
//!
//! A message starts with a 4-byte encapsulation header: `0x00 0x00` (big-endian) or
//! `0x00 0x01` (little-endian), then two option bytes that are ignored. Primitives are aligned
//! to their size relative to the byte after the header; a string is a `u32` length that counts
//! its NUL, then its bytes; a sequence is a `u32` count then its elements (an empty sequence
//! has no padding, as in Fast-CDR and Foxglove's reader). Every read is bounds-checked: any
//! bytes give a value or a [`CdrError`], never a panic, and a count is checked against the
//! bytes left before anything is allocated.

/// Why a CDR message could not be decoded.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub(crate) enum CdrError {
    /// Fewer than the 4 bytes of the encapsulation header.
    #[error("CDR message of {0} bytes: too short for its 4-byte encapsulation header")]
    NoHeader(usize),
    /// An encapsulation other than plain CDR (e.g. parameter lists, XCDR2).
    #[error(
        "CDR encapsulation {0:#04x} {1:#04x} is not plain CDR (0x00 0x00 big-endian or 0x00 0x01 little-endian)"
    )]
    BadHeader(u8, u8),
    /// The message ends before a field.
    #[error(
        "CDR message truncated: `{field}` needs {need} bytes at offset {at}, the message has {len}"
    )]
    Truncated {
        /// The field being read.
        field: &'static str,
        /// Its offset (after the header).
        at: usize,
        /// The bytes it needs.
        need: usize,
        /// The bytes after the header.
        len: usize,
    },
    /// A string without its NUL, or not UTF-8.
    #[error("CDR string `{field}` at offset {at} is not NUL-terminated UTF-8")]
    BadString {
        /// The field being read.
        field: &'static str,
        /// Its offset (after the header).
        at: usize,
    },
}

/// A decoded `sensor_msgs/msg/JointState`. Its vectors are reused from message to message
/// ([`JointState::decode`] clears them), so that decoding allocates only while they grow.
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct JointState {
    /// `header.stamp.sec`.
    pub sec: i32,
    /// `header.stamp.nanosec`.
    pub nanosec: u32,
    /// `name`.
    pub name: Vec<String>,
    /// `position`.
    pub position: Vec<f64>,
    /// `velocity`.
    pub velocity: Vec<f64>,
    /// `effort`.
    pub effort: Vec<f64>,
}

impl JointState {
    /// Decodes `bytes` (header included) into `self`.
    ///
    /// # Errors
    /// The bytes are not a CDR `JointState` ([`CdrError`]).
    pub fn decode(&mut self, bytes: &[u8]) -> Result<(), CdrError> {
        let mut r = Reader::new(bytes)?;
        self.sec = r.i32("header.stamp.sec")?;
        self.nanosec = r.u32("header.stamp.nanosec")?;
        r.skip_string("header.frame_id")?;
        r.strings("name", &mut self.name)?;
        r.f64s("position", &mut self.position)?;
        r.f64s("velocity", &mut self.velocity)?;
        r.f64s("effort", &mut self.effort)?;
        Ok(())
    }
}

/// Decodes a `std_msgs/msg/Float64` (`bytes` with its header): its `data`.
///
/// # Errors
/// The bytes are not a CDR `Float64` ([`CdrError`]).
pub(crate) fn decode_float64(bytes: &[u8]) -> Result<f64, CdrError> {
    Reader::new(bytes)?.f64("data")
}

/// A bounds-checked cursor over the bytes after the encapsulation header.
struct Reader<'a> {
    data: &'a [u8],
    pos: usize,
    little: bool,
}

impl<'a> Reader<'a> {
    fn new(bytes: &'a [u8]) -> Result<Self, CdrError> {
        let (header, data) = bytes
            .split_first_chunk::<4>()
            .ok_or(CdrError::NoHeader(bytes.len()))?;
        let little = match (header[0], header[1]) {
            (0x00, 0x00) => false,
            (0x00, 0x01) => true,
            (a, b) => return Err(CdrError::BadHeader(a, b)),
        };
        Ok(Reader {
            data,
            pos: 0,
            little,
        })
    }

    /// The next `n` bytes, after padding to `align` (a power of two).
    fn take(&mut self, field: &'static str, align: usize, n: usize) -> Result<&'a [u8], CdrError> {
        let data = self.data;
        let truncated = |at| CdrError::Truncated {
            field,
            at,
            need: n,
            len: data.len(),
        };
        let at = self
            .pos
            .checked_next_multiple_of(align)
            .ok_or(truncated(self.pos))?;
        let end = at.checked_add(n).ok_or(truncated(at))?;
        let bytes = data.get(at..end).ok_or(truncated(at))?;
        self.pos = end;
        Ok(bytes)
    }

    fn array<const N: usize>(&mut self, field: &'static str) -> Result<[u8; N], CdrError> {
        let bytes = self.take(field, N, N)?;
        let mut out = [0u8; N];
        out.copy_from_slice(bytes);
        if !self.little {
            out.reverse();
        }
        Ok(out)
    }

    fn u32(&mut self, field: &'static str) -> Result<u32, CdrError> {
        self.array::<4>(field).map(u32::from_le_bytes)
    }

    fn i32(&mut self, field: &'static str) -> Result<i32, CdrError> {
        self.array::<4>(field).map(i32::from_le_bytes)
    }

    fn f64(&mut self, field: &'static str) -> Result<f64, CdrError> {
        self.array::<8>(field).map(f64::from_le_bytes)
    }

    /// A sequence count, checked against the bytes left (each element takes at least
    /// `min_size` bytes) so that a corrupt count allocates nothing.
    fn count(&mut self, field: &'static str, min_size: usize) -> Result<usize, CdrError> {
        let at = self.pos;
        let count = usize::try_from(self.u32(field)?).unwrap_or(usize::MAX);
        let left = self.data.len().saturating_sub(self.pos);
        if count.saturating_mul(min_size) > left {
            return Err(CdrError::Truncated {
                field,
                at,
                need: count.saturating_mul(min_size),
                len: self.data.len(),
            });
        }
        Ok(count)
    }

    /// A string's bytes without its NUL.
    fn string_bytes(&mut self, field: &'static str) -> Result<&'a [u8], CdrError> {
        let at = self.pos;
        let len = usize::try_from(self.u32(field)?).unwrap_or(usize::MAX);
        let bytes = self.take(field, 1, len)?;
        match bytes.split_last() {
            Some((0, text)) => Ok(text),
            // Some writers put an empty string as a zero length.
            None => Ok(bytes),
            Some(_) => Err(CdrError::BadString { field, at }),
        }
    }

    fn skip_string(&mut self, field: &'static str) -> Result<(), CdrError> {
        self.string_bytes(field).map(|_| ())
    }

    fn strings(&mut self, field: &'static str, out: &mut Vec<String>) -> Result<(), CdrError> {
        out.clear();
        // A string takes at least its 4-byte length.
        for _ in 0..self.count(field, 4)? {
            let at = self.pos;
            let bytes = self.string_bytes(field)?;
            let text = std::str::from_utf8(bytes).map_err(|_| CdrError::BadString { field, at })?;
            out.push(text.to_owned());
        }
        Ok(())
    }

    fn f64s(&mut self, field: &'static str, out: &mut Vec<f64>) -> Result<(), CdrError> {
        out.clear();
        let count = self.count(field, 8)?;
        if count == 0 {
            return Ok(());
        }
        let bytes = self.take(field, 8, count.saturating_mul(8))?;
        out.extend(bytes.chunks_exact(8).map(|chunk| {
            let mut b = [0u8; 8];
            b.copy_from_slice(chunk);
            if !self.little {
                b.reverse();
            }
            f64::from_le_bytes(b)
        }));
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A JointState encoded by hand (big- or little-endian), independent of the reader.
    fn encode(little: bool, js: &JointState) -> Vec<u8> {
        let mut out = vec![0x00, u8::from(little), 0x00, 0x00];
        let pad = |out: &mut Vec<u8>, n: usize| {
            while !(out.len() - 4).is_multiple_of(n) {
                out.push(0);
            }
        };
        let word = |out: &mut Vec<u8>, b: [u8; 4]| {
            pad(out, 4);
            out.extend(if little { b } else { [b[3], b[2], b[1], b[0]] });
        };
        let string = |out: &mut Vec<u8>, s: &str| {
            let n = u32::try_from(s.len() + 1).unwrap_or(u32::MAX);
            word(out, n.to_le_bytes());
            out.extend(s.as_bytes());
            out.push(0);
        };
        let count = |n: usize| u32::try_from(n).unwrap_or(u32::MAX).to_le_bytes();
        let doubles = |out: &mut Vec<u8>, v: &[f64]| {
            word(out, count(v.len()));
            if !v.is_empty() {
                pad(out, 8);
            }
            for x in v {
                out.extend(if little {
                    x.to_le_bytes()
                } else {
                    x.to_be_bytes()
                });
            }
        };
        word(&mut out, js.sec.to_le_bytes());
        word(&mut out, js.nanosec.to_le_bytes());
        string(&mut out, "base");
        word(&mut out, count(js.name.len()));
        for name in &js.name {
            string(&mut out, name);
        }
        doubles(&mut out, &js.position);
        doubles(&mut out, &js.velocity);
        doubles(&mut out, &js.effort);
        out
    }

    fn sample() -> JointState {
        JointState {
            sec: -3,
            nanosec: 999_999_999,
            name: vec!["shoulder".into(), "elbow".into(), "w".into()],
            position: vec![0.1, -2.5e-300, f64::MAX],
            velocity: vec![],
            effort: vec![1.0, 2.0, 3.0],
        }
    }

    #[test]
    fn joint_state_both_endiannesses() {
        for little in [true, false] {
            let bytes = encode(little, &sample());
            let mut js = JointState::default();
            assert_eq!(js.decode(&bytes), Ok(()));
            assert_eq!(js, sample(), "little = {little}");
        }
    }

    #[test]
    fn float64() {
        let mut bytes = vec![0, 1, 0, 0];
        bytes.extend(1.25f64.to_le_bytes());
        assert_eq!(decode_float64(&bytes), Ok(1.25));
        let mut bytes = vec![0, 0, 0, 0];
        bytes.extend((-7.5f64).to_be_bytes());
        assert_eq!(decode_float64(&bytes), Ok(-7.5));
    }

    #[test]
    fn every_truncation_is_an_error() {
        let bytes = encode(true, &sample());
        let mut js = JointState::default();
        for len in 0..bytes.len() {
            assert!(js.decode(&bytes[..len]).is_err(), "len {len}");
        }
    }

    #[test]
    fn bad_headers() {
        assert_eq!(decode_float64(&[0, 1]), Err(CdrError::NoHeader(2)));
        assert_eq!(
            decode_float64(&[0, 3, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]),
            Err(CdrError::BadHeader(0, 3))
        );
    }

    #[test]
    fn huge_counts_allocate_nothing() {
        let mut bytes = encode(true, &JointState::default());
        // The name count: after the header, sec, nanosec, and "base\0" (8 + 4 + 5, padded to 20).
        let at = 4 + 20;
        bytes[at..at + 4].copy_from_slice(&u32::MAX.to_le_bytes());
        let mut js = JointState::default();
        assert!(matches!(js.decode(&bytes), Err(CdrError::Truncated { .. })));
    }

    /// Random bytes (a fixed sequence), with valid headers half of the time: never a
    /// panic.
    #[test]
    fn random_bytes_never_panic() {
        let mut rng = lda_test_support::rng::Lcg(0x9e37_79b9_7f4a_7c15);
        let mut next = move || rng.bits31();
        let mut js = JointState::default();
        let good = encode(true, &sample());
        for i in 0..20_000 {
            let len = (next() % 160) as usize;
            let mut bytes: Vec<u8> = (0..len).map(|_| next() as u8).collect();
            if i % 2 == 0 && len >= 2 {
                bytes[0] = 0;
                bytes[1] = (next() % 2) as u8;
            }
            if i % 3 == 0 {
                // A valid message with a few bytes flipped.
                bytes = good.clone();
                for _ in 0..3 {
                    let at = (next() as usize) % bytes.len();
                    bytes[at] = next() as u8;
                }
            }
            let _ = js.decode(&bytes);
            let _ = decode_float64(&bytes);
        }
    }
}
