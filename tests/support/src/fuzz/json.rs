//! JSON paths and the mutations of JSON documents that do not depend on the schema: at a
//! path (set, remove, a duplicate key, a raw token in place of a value) and on the bytes
//! (truncation, a byte that is not UTF-8, byte flips).

use serde_json::{Map, Value};
use std::fmt;

/// One step of a JSON path.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Key {
    /// An object member.
    Field(String),
    /// An array element.
    Index(usize),
}

/// A JSON path, printed as the readers print it: `$.faults[0].size`.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Path(pub Vec<Key>);

impl Path {
    /// The root.
    pub fn root() -> Path {
        Path(Vec::new())
    }

    /// This path and a member.
    pub fn field(&self, name: &str) -> Path {
        let mut p = self.clone();
        p.0.push(Key::Field(name.to_string()));
        p
    }

    /// This path and an element.
    pub fn index(&self, i: usize) -> Path {
        let mut p = self.clone();
        p.0.push(Key::Index(i));
        p
    }

    /// The path without its last step (the root stays the root).
    pub fn parent(&self) -> Path {
        let mut p = self.clone();
        p.0.pop();
        p
    }

    /// The last step, if any.
    pub fn last(&self) -> Option<&Key> {
        self.0.last()
    }
}

impl fmt::Display for Path {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "$")?;
        for k in &self.0 {
            match k {
                Key::Field(name) => write!(f, ".{name}")?,
                Key::Index(i) => write!(f, "[{i}]")?,
            }
        }
        Ok(())
    }
}

/// The value at `path`, if there is one.
pub fn get<'v>(v: &'v Value, path: &Path) -> Option<&'v Value> {
    path.0.iter().try_fold(v, |v, k| match k {
        Key::Field(name) => v.get(name),
        Key::Index(i) => v.get(i),
    })
}

/// The value at `path`, mutably.
pub fn get_mut<'v>(v: &'v mut Value, path: &Path) -> Option<&'v mut Value> {
    path.0.iter().try_fold(v, |v, k| match k {
        Key::Field(name) => v.get_mut(name),
        Key::Index(i) => v.get_mut(i),
    })
}

/// Replace the value at `path`, or add it as a member of the object at its parent.
pub fn set(v: &mut Value, path: &Path, new: Value) {
    if let Some(slot) = get_mut(v, path) {
        *slot = new;
    } else if let (Some(Value::Object(m)), Some(Key::Field(name))) =
        (get_mut(v, &path.parent()), path.last())
    {
        m.insert(name.clone(), new);
    }
}

/// Remove the member or element at `path`; true if there was one.
pub fn remove(v: &mut Value, path: &Path) -> bool {
    let Some(last) = path.last() else {
        return false;
    };
    match (get_mut(v, &path.parent()), last) {
        (Some(Value::Object(m)), Key::Field(name)) => m.shift_remove(name).is_some(),
        (Some(Value::Array(a)), Key::Index(i)) if *i < a.len() => {
            a.remove(*i);
            true
        }
        _ => false,
    }
}

/// Every path in `v`, in document order, the root first.
pub fn paths(v: &Value) -> Vec<Path> {
    let mut out = Vec::new();
    collect(v, Path::root(), &mut out);
    out
}

fn collect(v: &Value, at: Path, out: &mut Vec<Path>) {
    out.push(at.clone());
    match v {
        Value::Object(m) => m.iter().for_each(|(k, x)| collect(x, at.field(k), out)),
        Value::Array(a) => a
            .iter()
            .enumerate()
            .for_each(|(i, x)| collect(x, at.index(i), out)),
        _ => {}
    }
}

/// The document as pretty JSON text.
pub fn text(v: &Value) -> String {
    serde_json::to_string_pretty(v).unwrap_or_default()
}

/// A marker string that [`with_raw`] replaces by raw JSON text.
const RAW: &str = "\u{1}raw\u{1}";

/// The document with `raw` (any text, e.g. `1e999` or `NaN`) in place of the value at `path`.
pub fn with_raw(v: &Value, path: &Path, raw: &str) -> String {
    let mut v = v.clone();
    set(&mut v, path, Value::String(RAW.to_string()));
    let marker = serde_json::to_string(RAW).unwrap_or_default();
    text(&v).replacen(&marker, raw, 1)
}

/// The document with the object at `path` given a second member named like its first one
/// (with the value `dup`): valid JSON syntax, a duplicate key.
pub fn with_duplicate_key(v: &Value, path: &Path, dup: &Value) -> Option<String> {
    let Value::Object(m) = get(v, path)? else {
        return None;
    };
    let first = m.keys().next()?.clone();
    let mut out = String::new();
    write_dup(v, &Path::root(), path, (&first, dup), &mut out);
    Some(out)
}

/// Compact JSON of `v`, with the extra member `dup` in the object at `target`.
fn write_dup(v: &Value, at: &Path, target: &Path, dup: (&str, &Value), out: &mut String) {
    match v {
        Value::Object(m) => write_object(m, at, target, dup, out),
        Value::Array(a) => {
            out.push('[');
            for (i, x) in a.iter().enumerate() {
                if i > 0 {
                    out.push(',');
                }
                write_dup(x, &at.index(i), target, dup, out);
            }
            out.push(']');
        }
        scalar => out.push_str(&scalar.to_string()),
    }
}

fn write_object(
    m: &Map<String, Value>,
    at: &Path,
    target: &Path,
    dup: (&str, &Value),
    out: &mut String,
) {
    out.push('{');
    for (i, (k, x)) in m.iter().enumerate() {
        if i > 0 {
            out.push(',');
        }
        out.push_str(&Value::String(k.clone()).to_string());
        out.push(':');
        write_dup(x, &at.field(k), target, dup, out);
    }
    if at == target {
        out.push(',');
        out.push_str(&Value::String(dup.0.to_string()).to_string());
        out.push(':');
        out.push_str(&dup.1.to_string());
    }
    out.push('}');
}

/// `bytes` cut before byte `at` (clamped so that at least the last byte goes).
pub fn truncate(bytes: &[u8], at: usize) -> Vec<u8> {
    bytes[..at.min(bytes.len().saturating_sub(1))].to_vec()
}

/// Bytes that are never valid UTF-8 at any position.
pub const NOT_UTF8: [&[u8]; 4] = [b"\xff", b"\xc0\xaf", b"\xed\xa0\x80", b"\x80"];

/// `bytes` with `bad` inserted before byte `at`.
pub fn insert(bytes: &[u8], at: usize, bad: &[u8]) -> Vec<u8> {
    let at = at.min(bytes.len());
    [&bytes[..at], bad, &bytes[at..]].concat()
}

/// `bytes` with each `(position, mask)` XORed in (positions taken modulo the length).
pub fn flip(bytes: &[u8], flips: &[(usize, u8)]) -> Vec<u8> {
    let mut out = bytes.to_vec();
    if out.is_empty() {
        return out;
    }
    for &(pos, mask) in flips {
        let n = out.len();
        out[pos % n] ^= mask.max(1);
    }
    out
}
