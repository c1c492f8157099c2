//! Valid servo logs (CSV, Parquet, MCAP, of [`ROWS`] rows) and their structure-aware
//! mutations: CSV cells, header and rows; Parquet footer, footer length, magic, column
//! names, duplicate columns; MCAP record lengths, chunk CRCs, chunk bytes, duplicate keys in
//! JSON messages. Each mutation says what replaying it must give.

use crate::fuzz::case::Expect;
use crate::fuzz::grammar::Choices;
use crate::fuzz::json;
use crate::logs::{self, COLUMNS};
use crate::mcap_log::McapLog;

/// Rows of a generated log (20 kHz: 20 ms).
pub const ROWS: u64 = 400;

/// A log file as a mutation left it: bytes and what replaying it must give.
pub struct LogCase {
    /// The mutation and where.
    pub label: String,
    /// The file.
    pub bytes: Vec<u8>,
    /// What the replay must do.
    pub expect: Expect,
}

fn case(label: String, bytes: Vec<u8>, expect: Expect) -> LogCase {
    LogCase {
        label,
        bytes,
        expect,
    }
}

/// The CSV text of rows `values` under `header`.
fn csv_of(header: &[String], values: &[Vec<String>]) -> Vec<u8> {
    let mut text = header.join(",");
    text.push('\n');
    for row in values {
        text.push_str(&row.join(","));
        text.push('\n');
    }
    text.into_bytes()
}

/// The first `rows` rows of the valid log as CSV cells (shortest round-trip decimals).
fn cells_of(rows: u64) -> Vec<Vec<String>> {
    (0..rows)
        .map(|k| logs::row(k).iter().map(|v| format!("{v:?}")).collect())
        .collect()
}

fn header() -> Vec<String> {
    COLUMNS.iter().map(|c| c.to_string()).collect()
}

fn cells() -> Vec<Vec<String>> {
    cells_of(ROWS)
}

/// The valid CSV log.
pub fn csv() -> Vec<u8> {
    csv_rows(ROWS)
}

/// The valid CSV log of `rows` rows.
pub fn csv_rows(rows: u64) -> Vec<u8> {
    csv_of(&header(), &cells_of(rows))
}

/// One mutation of the CSV log.
pub fn csv_case(c: &mut Choices) -> LogCase {
    let (h, mut rows) = (header(), cells());
    let r = c.range(1, ROWS as usize - 2);
    let col = c.below(COLUMNS.len());
    let bad = |label: String, bytes| case(format!("csv {label}"), bytes, Expect::invalid(&[]));
    match c.below(14) {
        0 => case("csv valid".into(), csv(), Expect::Valid),
        1 => bad("header only".into(), csv_of(&h, &[])),
        2 => bad("empty file".into(), Vec::new()),
        3 => {
            let raw = *c.pick(&["NaN", "inf", "-inf", "1e999", "", "abc", "0x10", "1,5"]);
            rows[r][col] = raw.to_string();
            bad(
                format!("cell `{raw}` at row {r} column {col}"),
                csv_of(&h, &rows),
            )
        }
        4 => {
            // One huge input: the run stops (status 4) where an estimate stops being finite,
            // or every estimate it writes is finite (the bad sample near the end).
            let u = COLUMNS.iter().position(|&n| n == "u").unwrap_or(4);
            let x = *c.pick(&["1e308", "-1e308", "1.7976931348623157e308"]);
            rows[r][u] = x.to_string();
            let label = format!("csv u = {x} at row {r}");
            case(label, csv_of(&h, &rows), Expect::Unknown)
        }
        5 => {
            rows[r][0] = rows[r - 1][0].clone();
            bad(format!("time repeated at row {r}"), csv_of(&h, &rows))
        }
        6 => {
            rows.swap(r, r + 1);
            bad(format!("time backwards at row {r}"), csv_of(&h, &rows))
        }
        7 => {
            rows[r].pop();
            bad(format!("short row {r}"), csv_of(&h, &rows))
        }
        8 => {
            let mut h2 = h.clone();
            h2.push(h[col].clone());
            rows.iter_mut().for_each(|row| row.push("0.5".into()));
            bad(format!("duplicate column `{}`", h[col]), csv_of(&h2, &rows))
        }
        9 => {
            rows.remove(r);
            case(
                format!("csv row {r} deleted"),
                csv_of(&h, &rows),
                Expect::Valid,
            )
        }
        10 => {
            let text = String::from_utf8_lossy(&csv()).replace('\n', "\r\n");
            case("csv CRLF".into(), text.into_bytes(), Expect::Valid)
        }
        11 => {
            let bytes = csv();
            let at = c.below(bytes.len());
            let b = *c.pick(&json::NOT_UTF8);
            bad(
                format!("not UTF-8 at byte {at}"),
                json::insert(&bytes, at, b),
            )
        }
        12 => {
            // A time stamp 0.1 µs after the one before (the gap of one step).
            let t: f64 = rows[r - 1][0].parse().unwrap_or(0.0);
            rows[r][0] = format!("{:?}", t + 1e-7);
            let label = format!("csv time step 0.1 µs at row {r}");
            case(label, csv_of(&h, &rows), Expect::Unknown)
        }
        _ => flips("csv", c, &csv()),
    }
}

/// One to eight byte flips or insertions or deletions: validity unknown.
fn flips(kind: &str, c: &mut Choices, bytes: &[u8]) -> LogCase {
    let mut out = bytes.to_vec();
    let mut what = Vec::new();
    for _ in 0..c.range(1, 8) {
        let at = c.below(out.len().max(1));
        match c.below(3) {
            0 if !out.is_empty() => {
                out[at] ^= c.range(1, 255) as u8;
                what.push(format!("flip@{at}"));
            }
            1 => {
                out.insert(at.min(out.len()), c.below(256) as u8);
                what.push(format!("insert@{at}"));
            }
            _ if at < out.len() => {
                out.remove(at);
                what.push(format!("delete@{at}"));
            }
            _ => {}
        }
    }
    case(
        format!("{kind} bytes {}", what.join(",")),
        out,
        Expect::Unknown,
    )
}

/// A Parquet file of `rows` rows under `columns` (lda-runtime's writer), in memory.
fn parquet_of(columns: &[&str], rows: u64, row: impl Fn(u64) -> Vec<f64>) -> Vec<u8> {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let path = dir.path().join("log.parquet");
    let names: Vec<String> = columns.iter().map(|c| c.to_string()).collect();
    let mut w = lda_runtime::replay::parquet::ParquetWriter::create(&path, &names)
        .unwrap_or_else(|e| panic!("{e}"));
    for k in 0..rows {
        w.write_row(&row(k)).unwrap_or_else(|e| panic!("{e}"));
    }
    w.finish().unwrap_or_else(|e| panic!("{e}"));
    std::fs::read(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// The valid Parquet log.
pub fn parquet() -> Vec<u8> {
    parquet_rows(ROWS)
}

/// The valid Parquet log of `rows` rows.
pub fn parquet_rows(rows: u64) -> Vec<u8> {
    parquet_of(&COLUMNS, rows, |k| logs::row(k).to_vec())
}

/// The footer's length (the 4 bytes before the closing `PAR1`).
fn footer_len(bytes: &[u8]) -> usize {
    let n = bytes.len();
    let raw = bytes.get(n.saturating_sub(8)..n.saturating_sub(4));
    raw.map_or(0, |b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize)
}

/// One mutation of the Parquet log.
pub fn parquet_case(c: &mut Choices, valid: &[u8]) -> LogCase {
    let n = valid.len();
    let bad = |label: String, bytes| case(format!("parquet {label}"), bytes, Expect::invalid(&[]));
    match c.below(10) {
        0 => case("parquet valid".into(), valid.to_vec(), Expect::Valid),
        1 => {
            let at = c.below(n);
            bad(format!("truncated at {at}"), valid[..at].to_vec())
        }
        2 => {
            // A footer byte changed: the metadata's Thrift, its lengths and offsets.
            let len = footer_len(valid).min(n - 8);
            let at = n - 8 - len + c.below(len.max(1));
            let mut out = valid.to_vec();
            out[at] ^= c.range(1, 255) as u8;
            case(format!("parquet footer byte {at}"), out, Expect::Unknown)
        }
        3 => {
            let mut out = valid.to_vec();
            let len = *c.pick(&[0u32, 1, u32::MAX, 0x7fff_ffff, n as u32]);
            out[n - 8..n - 4].copy_from_slice(&len.to_le_bytes());
            bad(format!("footer length {len}"), out)
        }
        4 => {
            let mut out = valid.to_vec();
            out[n - 1] = b'X';
            bad("end magic".into(), out)
        }
        5 => {
            let mut cols = COLUMNS.to_vec();
            let col = c.range(1, cols.len() - 1);
            cols.push(COLUMNS[col]);
            let bytes = parquet_of(&cols, ROWS, |k| [&logs::row(k)[..], &[0.5]].concat());
            bad(format!("duplicate column `{}`", COLUMNS[col]), bytes)
        }
        6 => bad(
            "no rows".into(),
            parquet_of(&COLUMNS, 0, |k| logs::row(k).to_vec()),
        ),
        7 => {
            let (r, col) = (c.below(ROWS as usize) as u64, c.range(1, COLUMNS.len() - 1));
            let x = *c.pick(&[f64::NAN, f64::INFINITY, 1e308]);
            let bytes = parquet_of(&COLUMNS, ROWS, |k| {
                let mut row = logs::row(k).to_vec();
                if k == r {
                    row[col] = x;
                }
                row
            });
            // 1e308 is finite: refused only where an estimate stops being finite.
            let label = format!("parquet {x:?} at row {r} column {}", COLUMNS[col]);
            let expect = match x.is_finite() {
                true => Expect::Unknown,
                false => Expect::invalid(&[]),
            };
            case(label, bytes, expect)
        }
        8 => {
            let mut cols = COLUMNS.to_vec();
            let col = c.below(cols.len());
            cols[col] = "renamed";
            let bytes = parquet_of(&cols, ROWS, |k| logs::row(k).to_vec());
            let label = format!("parquet column `{}` renamed", COLUMNS[col]);
            case(label, bytes, Expect::invalid(&[COLUMNS[col]]))
        }
        _ => flips("parquet", c, valid),
    }
}

/// The MCAP topic of the log's JSON messages.
pub const TOPIC: &str = "/servo";

/// The valid MCAP log: one JSON message per row on [`TOPIC`] (every column a field), in
/// lz4 chunks with CRCs and a summary; `message` gives a row's text where it is `Some`.
fn mcap_of(message: impl Fn(u64) -> Option<String>) -> Vec<u8> {
    mcap_of_rows(ROWS, message)
}

fn mcap_of_rows(rows: u64, message: impl Fn(u64) -> Option<String>) -> Vec<u8> {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let path = dir.path().join("log.mcap");
    let mut log = McapLog::create(&path);
    for k in 0..rows {
        let t = 1_000_000_000 + k * 50_000;
        match message(k) {
            Some(text) => log.json_text(TOPIC, t, &text),
            None => {
                let row = logs::row(k);
                let fields: Vec<(&str, f64)> = COLUMNS.iter().copied().zip(row).collect();
                log.json(TOPIC, t, &fields)
            }
        };
    }
    log.finish();
    std::fs::read(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// The valid MCAP log.
pub fn mcap() -> Vec<u8> {
    mcap_rows(ROWS)
}

/// The valid MCAP log of `rows` rows.
pub fn mcap_rows(rows: u64) -> Vec<u8> {
    mcap_of_rows(rows, |_| None)
}

/// An MCAP record: its opcode, where its length field is, where its body starts and ends.
struct Record {
    op: u8,
    len_at: usize,
    body: std::ops::Range<usize>,
}

/// The records of an MCAP file (after the 8-byte magic, to the footer).
fn records(bytes: &[u8]) -> Vec<Record> {
    let mut out = Vec::new();
    let mut at = 8;
    while at + 9 <= bytes.len() {
        let op = bytes[at];
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap_or([0; 8]));
        let start = at + 9;
        let Some(end) = start
            .checked_add(len as usize)
            .filter(|&e| e <= bytes.len())
        else {
            break;
        };
        out.push(Record {
            op,
            len_at: at + 1,
            body: start..end,
        });
        at = end;
    }
    out
}

/// Chunk records (opcode 6).
const CHUNK: u8 = 0x06;

/// One mutation of the MCAP log.
pub fn mcap_case(c: &mut Choices, valid: &[u8]) -> LogCase {
    let recs = records(valid);
    let chunks: Vec<&Record> = recs.iter().filter(|r| r.op == CHUNK).collect();
    let bad = |label: String, bytes| case(format!("mcap {label}"), bytes, Expect::invalid(&[]));
    match c.below(9) {
        0 => case("mcap valid".into(), valid.to_vec(), Expect::Valid),
        1 if !recs.is_empty() => {
            // A record claims more bytes than the file has (up to 2^62).
            let r = &recs[c.below(recs.len())];
            let len = 1u64 << c.range(24, 62);
            let mut out = valid.to_vec();
            out[r.len_at..r.len_at + 8].copy_from_slice(&len.to_le_bytes());
            bad(
                format!("record op {:#x} at {} claims {len} bytes", r.op, r.len_at),
                out,
            )
        }
        2 if !chunks.is_empty() => {
            // The chunk's uncompressed CRC (after start, end, uncompressed size) changed.
            let r = chunks[c.below(chunks.len())];
            let mut out = valid.to_vec();
            out[r.body.start + 24] ^= c.range(1, 255) as u8;
            bad(format!("chunk CRC at {}", r.body.start + 24), out)
        }
        3 if !chunks.is_empty() => {
            // A byte of the chunk's compressed records: the CRC no longer matches.
            let r = chunks[c.below(chunks.len())];
            let start = r.body.start + 40;
            let at = start + c.below(r.body.end.saturating_sub(start).max(1));
            let mut out = valid.to_vec();
            out[at.min(r.body.end - 1)] ^= c.range(1, 255) as u8;
            bad(format!("chunk byte {at}"), out)
        }
        4 => {
            let at = c.below(valid.len());
            let label = format!("mcap truncated at {at}");
            case(label, valid[..at].to_vec(), Expect::Unknown)
        }
        5 => {
            let r = c.below(ROWS as usize) as u64;
            let col = c.range(1, COLUMNS.len() - 1);
            let bytes = mcap_of(|k| (k == r).then(|| duplicated(k, col)));
            bad(
                format!("duplicate key `{}` at message {r}", COLUMNS[col]),
                bytes,
            )
        }
        6 => {
            let r = c.below(ROWS as usize) as u64;
            let col = c.range(1, COLUMNS.len() - 1);
            let raw = *c.pick(&["null", "\"NaN\"", "1e308", "true", "{}"]);
            let bytes = mcap_of(|k| (k == r).then(|| replaced(k, col, raw)));
            let label = format!("mcap `{raw}` for {} at message {r}", COLUMNS[col]);
            // A boolean reads as 0/1 (models/mappings/README.md); 1e308 is finite.
            let expect = match raw {
                "true" => Expect::Valid,
                "1e308" => Expect::Unknown,
                _ => Expect::invalid(&[]),
            };
            case(label, bytes, expect)
        }
        _ => flips("mcap", c, valid),
    }
}

/// Row `k` as a JSON object with the field `col` given twice (the second one different).
fn duplicated(k: u64, col: usize) -> String {
    let mut text = replaced(k, usize::MAX, "");
    text.pop();
    format!(
        "{text},\"{}\":{:?}}}",
        COLUMNS[col],
        logs::row(k)[col] + 1.0
    )
}

/// Row `k` as a JSON object with the field `col`'s value the raw text `raw`.
fn replaced(k: u64, col: usize, raw: &str) -> String {
    let row = logs::row(k);
    let fields: Vec<String> = COLUMNS
        .iter()
        .enumerate()
        .map(|(i, name)| match i == col {
            true => format!("\"{name}\":{raw}"),
            false => format!("\"{name}\":{:?}", row[i]),
        })
        .collect();
    format!("{{{}}}", fields.join(","))
}
