//! The record structure of an MCAP file, walked before its messages are read: every length a
//! record or chunk claims is checked against what is left of the file or chunk before the
//! `mcap` crate allocates for it. The crate checks lengths against one limit only; the walk
//! sets that limit to the largest length that fits ([`Layout::limit`]), so that a corrupt
//! length (2³⁰ bytes in a small file) is refused without allocating it.
//!
//! The walk reads record headers and chunk headers and seeks over the rest (the records of
//! uncompressed chunks are walked too). In every record with a string (header, schema,
//! channel, metadata, attachment and the summary's index and statistics records) it checks
//! every string, byte array and map length against what is left of the record (the crate
//! reserves a string's claimed length before reading it). It stops, without error, at a record that runs past
//! the end of the file: a file cut short gives its rows, then the reader's error there.

use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};

use mcap::records::op;

use super::summary::RECORD_LIMIT;

/// What the walk found.
pub(super) struct Layout {
    /// The largest record length (or chunk's uncompressed size) that fits the file.
    pub limit: usize,
    /// The byte offset of each chunk record, in file order.
    pub chunks: Vec<u64>,
}

impl Layout {
    /// The chunk that holds the byte `at` (the last one starting before it).
    pub(super) fn chunk_at(&self, at: u64) -> Option<u64> {
        self.chunks.iter().rev().find(|&&c| c < at).copied()
    }
}

/// How much an lz4 frame can expand (each byte decodes to at most 255), and zstd (a 3-byte
/// RLE block decodes to 128 KiB): a chunk claiming more is corrupt.
const LZ4_RATIO: u64 = 256;
const ZSTD_RATIO: u64 = 1 << 16;

/// The bytes before a chunk's compression name: start and end times, uncompressed size and
/// CRC, the name's length.
const CHUNK_FIXED: u64 = 8 + 8 + 8 + 4 + 4;

/// A buffered reader over the file that knows its position.
struct Walker<'f> {
    reader: BufReader<&'f File>,
    at: u64,
    size: u64,
}

impl Walker<'_> {
    fn bytes<const N: usize>(&mut self) -> Option<[u8; N]> {
        let mut buf = [0u8; N];
        self.reader.read_exact(&mut buf).ok()?;
        self.at += N as u64;
        Some(buf)
    }

    fn u64(&mut self) -> Option<u64> {
        self.bytes::<8>().map(u64::from_le_bytes)
    }

    fn skip_to(&mut self, to: u64) -> Option<()> {
        let by = i64::try_from(to.checked_sub(self.at)?).ok()?;
        self.reader.seek_relative(by).ok()?;
        self.at = to;
        Some(())
    }

    /// A record header (opcode, length) at the position, if it fits before `end`.
    fn header(&mut self, end: u64) -> Option<(u8, u64)> {
        if self.at.checked_add(9)? > end {
            return None;
        }
        let [opcode, len @ ..] = self.bytes::<9>()?;
        Some((opcode, u64::from_le_bytes(len)))
    }
}

/// Walks the records of `file` (of `size` bytes, the start magic already checked).
///
/// # Errors
/// A chunk whose header or records claim more than the chunk holds, or an uncompressed size
/// its compression cannot reach: the message names the chunk's offset.
pub(super) fn scan(file: &File, size: u64) -> Result<Layout, String> {
    let mut reader = BufReader::with_capacity(1 << 16, file);
    let mut layout = Layout {
        limit: 64,
        chunks: Vec::new(),
    };
    if reader.seek(SeekFrom::Start(8)).is_err() {
        return Ok(layout);
    }
    let mut w = Walker {
        reader,
        at: 8,
        size,
    };
    let mut largest = 0u64;
    while let Some((opcode, len)) = w.header(size) {
        let start = w.at - 9;
        if len > w.size - w.at {
            break;
        }
        let end = w.at + len;
        largest = largest.max(len);
        fields(&mut w, opcode, end).map_err(|why| format!("the record at byte {start}: {why}"))?;
        if opcode == op::CHUNK {
            layout.chunks.push(start);
            let uncompressed = chunk(&mut w, start, end)?;
            largest = largest.max(uncompressed);
        }
        if opcode == op::FOOTER || w.skip_to(end).is_none() {
            break;
        }
    }
    layout.limit = usize::try_from(largest)
        .unwrap_or(RECORD_LIMIT)
        .clamp(64, RECORD_LIMIT);
    Ok(layout)
}

/// Checks the chunk at `start` (its body up to `end`); its uncompressed size.
fn chunk(w: &mut Walker<'_>, start: u64, end: u64) -> Result<u64, String> {
    let bad = |what: String| format!("the chunk at byte {start} is corrupt: {what}");
    let cut = || bad("its header runs past its end".into());
    let body = w.at;
    if end - body < CHUNK_FIXED + 8 {
        return Err(cut());
    }
    let fixed = w.bytes::<{ CHUNK_FIXED as usize }>().ok_or_else(cut)?;
    let uncompressed = u64::from_le_bytes(fixed[16..24].try_into().map_err(|_| cut())?);
    let name_len = u64::from(u32::from_le_bytes(
        fixed[28..32].try_into().map_err(|_| cut())?,
    ));
    if name_len > end - w.at - 8 {
        return Err(cut());
    }
    let mut name = vec![0u8; usize::try_from(name_len).map_err(|_| cut())?];
    w.reader.read_exact(&mut name).map_err(|_| cut())?;
    w.at += name_len;
    let compressed = w.u64().ok_or_else(cut)?;
    let left = end - w.at;
    if compressed > left {
        return Err(bad(format!(
            "its records claim {compressed} bytes, {left} are left in it"
        )));
    }
    let ratio = match name.as_slice() {
        b"" => return records(w, w.at + compressed, &bad).map(|()| compressed),
        b"lz4" => LZ4_RATIO,
        _ => ZSTD_RATIO,
    };
    if uncompressed > compressed.saturating_mul(ratio).saturating_add(1024) {
        return Err(bad(format!(
            "it claims {uncompressed} bytes uncompressed, more than its {compressed} compressed \
             bytes can hold"
        )));
    }
    Ok(uncompressed)
}

/// Walks the records of an uncompressed chunk, up to `end`.
fn records(w: &mut Walker<'_>, end: u64, bad: &dyn Fn(String) -> String) -> Result<(), String> {
    while w.at < end {
        let Some((opcode, len)) = w.header(end) else {
            return Err(bad(format!(
                "a record header at byte {} runs past its end",
                w.at
            )));
        };
        let left = end - w.at;
        if len > left {
            return Err(bad(format!(
                "the record at byte {} (opcode {opcode:#04x}) claims {len} bytes, {left} are left \
                 in the chunk",
                w.at - 9
            )));
        }
        let record_end = w.at + len;
        fields(w, opcode, record_end)
            .map_err(|why| bad(format!("the record at byte {}: {why}", w.at - 9)))?;
        w.skip_to(record_end)
            .ok_or_else(|| bad("it cannot be read".into()))?;
    }
    Ok(())
}

/// A field of a record, for the length checks.
#[derive(Clone, Copy)]
enum Field {
    /// Fixed-size bytes.
    Fixed(u64),
    /// A u32 length, then that many bytes (a string or byte array).
    Sized,
    /// A u32 length of bytes holding pairs of strings.
    Map,
}

/// Checks the lengths in the record just begun (`opcode`, its body up to `end`).
fn fields(w: &mut Walker<'_>, opcode: u8, end: u64) -> Result<(), String> {
    use Field::{Fixed, Map, Sized};
    let layout: &[Field] = match opcode {
        op::HEADER => &[Sized, Sized],
        op::SCHEMA => &[Fixed(2), Sized, Sized, Sized],
        op::CHANNEL => &[Fixed(4), Sized, Sized, Map],
        op::METADATA => &[Sized, Map],
        // The crate reserves these records' strings too (an attachment's name claiming 4 GiB
        // in a 24-byte record aborted the run); their maps and arrays are skipped whole.
        op::ATTACHMENT => &[Fixed(16), Sized, Sized],
        op::MESSAGE_INDEX => &[Fixed(2), Sized],
        op::CHUNK_INDEX => &[Fixed(32), Sized, Fixed(8), Sized],
        op::ATTACHMENT_INDEX => &[Fixed(40), Sized, Sized],
        op::STATISTICS => &[Fixed(42), Sized],
        op::METADATA_INDEX => &[Fixed(16), Sized],
        _ => return Ok(()),
    };
    for &field in layout {
        match field {
            Fixed(n) if n > end - w.at => return Err("it ends before its fields".into()),
            Fixed(n) => w.skip_to(w.at + n).ok_or("it cannot be read")?,
            Sized => {
                let n = sized(w, end)?;
                w.skip_to(w.at + n).ok_or("it cannot be read")?;
            }
            Map => {
                let map_end = w.at + sized(w, end)?;
                while w.at < map_end {
                    for _ in 0..2 {
                        let n = sized(w, map_end)?;
                        w.skip_to(w.at + n).ok_or("it cannot be read")?;
                    }
                }
            }
        }
    }
    Ok(())
}

/// A u32 length at the position, checked against the bytes left before `end`.
fn sized(w: &mut Walker<'_>, end: u64) -> Result<u64, String> {
    if end - w.at < 4 {
        return Err("it ends in the middle of a length".into());
    }
    let n = u64::from(u32::from_le_bytes(
        w.bytes::<4>().ok_or("it cannot be read")?,
    ));
    let left = end - w.at;
    if n > left {
        return Err(format!(
            "a string or array at byte {} claims {n} bytes, {left} are left in the record",
            w.at - 4
        ));
    }
    Ok(n)
}
