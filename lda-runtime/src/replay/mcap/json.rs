//! Numbers out of JSON messages: the paths a channel's fields need ([`JsonPlan`]), and the
//! leaves of a message captured at those paths ([`Captured`]), read back as field values.

use std::borrow::Cow;
use std::collections::HashMap;
use std::fmt::Write as _;

use super::joints::{joint_field, no_joint, Array, JointField};

/// A JSON field: the capture of its path, of its `sec`/`nanosec`/`nsec` members, and the
/// joint it names (`position.<joint>`), if any.
pub(super) struct JsonField {
    slot: usize,
    stamp: [usize; 3],
    joint: Option<(Array, String)>,
}

/// The paths a JSON channel captures.
#[derive(Default)]
pub(super) struct JsonPlan {
    paths: HashMap<String, usize>,
    /// Whether `name` and which arrays are captured (for fields by joint name).
    names: bool,
    arrays: [bool; 3],
}

impl JsonPlan {
    fn slot(&mut self, path: String) -> usize {
        let next = self.paths.len();
        *self.paths.entry(path).or_insert(next)
    }

    /// Captures the field `name` (a path, a stamp, or `<array>.<joint>`).
    pub(super) fn add(&mut self, name: &str) -> JsonField {
        let slot = self.slot(name.to_owned());
        let stamp = ["sec", "nanosec", "nsec"].map(|m| self.slot(format!("{name}.{m}")));
        let joint = match joint_field(name) {
            Some(JointField::Name(array, joint)) => {
                self.names = true;
                self.arrays[array as usize] = true;
                Some((array, joint))
            }
            _ => None,
        };
        JsonField { slot, stamp, joint }
    }
}

/// A JSON leaf captured at a wanted path.
#[derive(Debug, Clone, PartialEq)]
enum Capture {
    Absent,
    Number(f64),
    Null,
    /// Not a number: its text (shortened).
    Text(String),
}

/// The leaves of the last message read at its plan's paths (buffers reused message to
/// message).
#[derive(Default)]
pub(super) struct Captured {
    captures: Vec<Capture>,
    names: Vec<(usize, String)>,
    arrays: [Vec<(usize, Capture)>; 3],
}

impl Captured {
    /// Walks a JSON message, capturing the leaves at the plan's paths; why the message is
    /// malformed.
    pub(super) fn read(&mut self, plan: &JsonPlan, data: &[u8]) -> Result<(), String> {
        let text =
            std::str::from_utf8(data).map_err(|e| format!("JSON message is not UTF-8: {e}"))?;
        self.captures.clear();
        self.captures.resize(plan.paths.len(), Capture::Absent);
        self.names.clear();
        for array in &mut self.arrays {
            array.clear();
        }
        let mut path = String::new();
        let (captures, names, arrays) = (&mut self.captures, &mut self.names, &mut self.arrays);
        let mut visit = |path: &str, leaf: walk::Leaf<'_>| {
            if let Some(&slot) = plan.paths.get(path) {
                captures[slot] = Capture::of(&leaf);
            }
            if plan.names {
                if let (Some(k), walk::Leaf::Text(name)) = (element("name", path), &leaf) {
                    names.push((k, name.to_string()));
                }
            }
            for array in Array::ALL {
                if !plan.arrays[array as usize] {
                    continue;
                }
                if let Some(k) = element(array.name(), path) {
                    arrays[array as usize].push((k, Capture::of(&leaf)));
                }
            }
        };
        walk::walk(text, &mut path, &mut visit).map_err(|e| format!("malformed JSON message: {e}"))
    }

    /// The value of `field` in the message just read; why it has none.
    pub(super) fn value(&self, field: &JsonField) -> Result<f64, String> {
        let at = |slot: usize| self.captures.get(slot).cloned().unwrap_or(Capture::Absent);
        match at(field.slot) {
            Capture::Number(x) => return Ok(x),
            Capture::Null => return Err("missing (null)".into()),
            Capture::Text(t) => return Err(format!("`{t}` is not a number")),
            Capture::Absent => {}
        }
        let [sec, nanosec, nsec] = field.stamp.map(at);
        let ns = match (nanosec, nsec) {
            (Capture::Number(ns), _) | (_, Capture::Number(ns)) => Some(ns),
            _ => None,
        };
        if let (Capture::Number(s), Some(ns)) = (sec, ns) {
            return Ok(s + ns / 1e9);
        }
        match &field.joint {
            Some((array, joint)) => self.joint(*array, joint),
            None => Err("missing (no such numeric field)".into()),
        }
    }

    /// `<array>.<joint>` of a JSON JointState.
    fn joint(&self, array: Array, joint: &str) -> Result<f64, String> {
        let Some(&(k, _)) = self.names.iter().find(|(_, n)| n == joint) else {
            return Err(no_joint(joint, self.names.iter().map(|(_, n)| n.as_str())));
        };
        let value = self.arrays[array as usize]
            .iter()
            .find(|(i, _)| *i == k)
            .map(|(_, c)| c.clone());
        match value {
            Some(Capture::Number(x)) => Ok(x),
            Some(Capture::Null) => Err("missing (null)".into()),
            Some(Capture::Text(t)) => Err(format!("`{t}` is not a number")),
            Some(Capture::Absent) | None => Err(format!(
                "missing (`{joint}` is joint {k} of `name`, `{}` has no element {k})",
                array.name()
            )),
        }
    }
}

/// The index `k` of a path `<array>[k]`.
fn element(array: &str, path: &str) -> Option<usize> {
    path.strip_prefix(array)?
        .strip_prefix('[')?
        .strip_suffix(']')?
        .parse()
        .ok()
}

impl Capture {
    fn of(leaf: &walk::Leaf<'_>) -> Capture {
        match leaf {
            walk::Leaf::Number(text) => match text.parse::<f64>() {
                Ok(x) => Capture::Number(x),
                Err(_) => Capture::Text(short(text)),
            },
            walk::Leaf::Bool(b) => Capture::Number(f64::from(u8::from(*b))),
            walk::Leaf::Null => Capture::Null,
            walk::Leaf::Text(text) => Capture::Text(short(text)),
        }
    }
}

/// A value's text for an error message: its first 40 characters.
fn short(text: &str) -> String {
    let mut out: String = text.chars().take(40).collect();
    if out.len() < text.len() {
        out.push('…');
    }
    out
}

/// A JSON walker that hands every leaf to a visitor with its path (`a.b[2].c`), decoding
/// nothing it is not asked for: numbers stay text until the visitor parses them (exactly,
/// with [`str::parse`]), which `serde_json` without `float_roundtrip` would not do.
mod walk {
    use super::*;

    /// Deeper documents are refused (the walk is recursive).
    const MAX_DEPTH: usize = 128;

    /// A leaf of a JSON document.
    pub(super) enum Leaf<'a> {
        Number(&'a str),
        Bool(bool),
        Null,
        Text(Cow<'a, str>),
    }

    /// Where and why a document is malformed.
    #[derive(Debug)]
    pub(super) struct Error {
        at: usize,
        what: &'static str,
    }

    impl std::fmt::Display for Error {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            write!(f, "{} at byte {}", self.what, self.at)
        }
    }

    /// Walks `text`, calling `visit(path, leaf)` on every leaf; `path` is a scratch buffer.
    pub(super) fn walk(
        text: &str,
        path: &mut String,
        visit: &mut dyn FnMut(&str, Leaf<'_>),
    ) -> Result<(), Error> {
        path.clear();
        let mut walker = Walker { text, at: 0 };
        walker.value(path, visit, 0)?;
        walker.space();
        if walker.at != text.len() {
            return Err(walker.error("text after the document"));
        }
        Ok(())
    }

    struct Walker<'a> {
        text: &'a str,
        at: usize,
    }

    impl<'a> Walker<'a> {
        fn error(&self, what: &'static str) -> Error {
            Error { at: self.at, what }
        }

        fn peek(&self) -> Option<u8> {
            self.text.as_bytes().get(self.at).copied()
        }

        fn space(&mut self) {
            while matches!(self.peek(), Some(b' ' | b'\t' | b'\n' | b'\r')) {
                self.at += 1;
            }
        }

        fn expect(&mut self, byte: u8, what: &'static str) -> Result<(), Error> {
            self.space();
            if self.peek() != Some(byte) {
                return Err(self.error(what));
            }
            self.at += 1;
            Ok(())
        }

        fn value(
            &mut self,
            path: &mut String,
            visit: &mut dyn FnMut(&str, Leaf<'_>),
            depth: usize,
        ) -> Result<(), Error> {
            self.space();
            let leaf = match self.peek() {
                Some(b'{') => return self.object(path, visit, depth + 1),
                Some(b'[') => return self.array(path, visit, depth + 1),
                Some(b'"') => Leaf::Text(self.string()?),
                Some(b't') => self.literal("true", Leaf::Bool(true))?,
                Some(b'f') => self.literal("false", Leaf::Bool(false))?,
                Some(b'n') => self.literal("null", Leaf::Null)?,
                Some(b'-' | b'0'..=b'9') => Leaf::Number(self.number()),
                _ => return Err(self.error("expected a value")),
            };
            visit(path, leaf);
            Ok(())
        }

        fn literal(&mut self, word: &'static str, leaf: Leaf<'a>) -> Result<Leaf<'a>, Error> {
            if !self.text[self.at..].starts_with(word) {
                return Err(self.error("expected a value"));
            }
            self.at += word.len();
            Ok(leaf)
        }

        fn number(&mut self) -> &'a str {
            let start = self.at;
            while matches!(
                self.peek(),
                Some(b'0'..=b'9' | b'-' | b'+' | b'.' | b'e' | b'E')
            ) {
                self.at += 1;
            }
            &self.text[start..self.at]
        }

        fn object(
            &mut self,
            path: &mut String,
            visit: &mut dyn FnMut(&str, Leaf<'_>),
            depth: usize,
        ) -> Result<(), Error> {
            if depth > MAX_DEPTH {
                return Err(self.error("document nested too deep"));
            }
            self.at += 1;
            self.space();
            if self.peek() == Some(b'}') {
                self.at += 1;
                return Ok(());
            }
            loop {
                self.space();
                if self.peek() != Some(b'"') {
                    return Err(self.error("expected a key"));
                }
                let key = self.string()?;
                self.expect(b':', "expected `:`")?;
                let len = path.len();
                if !path.is_empty() {
                    path.push('.');
                }
                path.push_str(&key);
                self.value(path, visit, depth)?;
                path.truncate(len);
                if self.close(b'}')? {
                    return Ok(());
                }
            }
        }

        fn array(
            &mut self,
            path: &mut String,
            visit: &mut dyn FnMut(&str, Leaf<'_>),
            depth: usize,
        ) -> Result<(), Error> {
            if depth > MAX_DEPTH {
                return Err(self.error("document nested too deep"));
            }
            self.at += 1;
            self.space();
            if self.peek() == Some(b']') {
                self.at += 1;
                return Ok(());
            }
            for index in 0usize.. {
                let len = path.len();
                let _ = write!(path, "[{index}]");
                self.value(path, visit, depth)?;
                path.truncate(len);
                if self.close(b']')? {
                    break;
                }
            }
            Ok(())
        }

        /// After a member: `true` at the closing `end`, `false` after a `,`.
        fn close(&mut self, end: u8) -> Result<bool, Error> {
            self.space();
            match self.peek() {
                Some(b',') => {
                    self.at += 1;
                    Ok(false)
                }
                Some(b) if b == end => {
                    self.at += 1;
                    Ok(true)
                }
                _ => Err(self.error("expected `,` or the end of an object or array")),
            }
        }

        /// A string (at its opening quote), unescaped.
        fn string(&mut self) -> Result<Cow<'a, str>, Error> {
            self.at += 1;
            let start = self.at;
            loop {
                match self.peek() {
                    None => return Err(self.error("unterminated string")),
                    Some(b'"') => {
                        self.at += 1;
                        return Ok(Cow::Borrowed(&self.text[start..self.at - 1]));
                    }
                    Some(b'\\') => return self.escaped(start).map(Cow::Owned),
                    Some(_) => self.at += 1,
                }
            }
        }

        /// The rest of a string with escapes, from `start` (its first character).
        fn escaped(&mut self, start: usize) -> Result<String, Error> {
            let mut out = self.text[start..self.at].to_owned();
            loop {
                let rest = &self.text[self.at..];
                let mut chars = rest.chars();
                let c = chars
                    .next()
                    .ok_or_else(|| self.error("unterminated string"))?;
                self.at += c.len_utf8();
                match c {
                    '"' => return Ok(out),
                    '\\' => out.push(self.escape()?),
                    c => out.push(c),
                }
            }
        }

        /// One escape, after its backslash.
        fn escape(&mut self) -> Result<char, Error> {
            let c = self
                .peek()
                .ok_or_else(|| self.error("unterminated string"))?;
            self.at += 1;
            Ok(match c {
                b'"' => '"',
                b'\\' => '\\',
                b'/' => '/',
                b'b' => '\u{8}',
                b'f' => '\u{c}',
                b'n' => '\n',
                b'r' => '\r',
                b't' => '\t',
                b'u' => return self.unicode(),
                _ => return Err(self.error("bad escape")),
            })
        }

        fn hex4(&mut self) -> Result<u32, Error> {
            let digits = self
                .text
                .get(self.at..self.at + 4)
                .ok_or_else(|| self.error("bad \\u escape"))?;
            let code = u32::from_str_radix(digits, 16).map_err(|_| self.error("bad \\u escape"))?;
            self.at += 4;
            Ok(code)
        }

        /// A `\u` escape (a surrogate pair as one character; a lone surrogate as U+FFFD).
        fn unicode(&mut self) -> Result<char, Error> {
            let high = self.hex4()?;
            if !(0xD800..0xDC00).contains(&high) {
                return Ok(char::from_u32(high).unwrap_or('\u{FFFD}'));
            }
            if !self.text[self.at..].starts_with("\\u") {
                return Ok('\u{FFFD}');
            }
            self.at += 2;
            let low = self.hex4()?;
            let code = 0x10000 + ((high - 0xD800) << 10) + (low.wrapping_sub(0xDC00) & 0x3FF);
            Ok(char::from_u32(code).unwrap_or('\u{FFFD}'))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn leaves(text: &str) -> Result<Vec<(String, String)>, String> {
        let mut out = Vec::new();
        let mut path = String::new();
        let mut visit = |p: &str, leaf: walk::Leaf<'_>| {
            let v = match leaf {
                walk::Leaf::Number(t) => format!("n:{t}"),
                walk::Leaf::Bool(b) => format!("b:{b}"),
                walk::Leaf::Null => "null".into(),
                walk::Leaf::Text(t) => format!("s:{t}"),
            };
            out.push((p.to_owned(), v));
        };
        walk::walk(text, &mut path, &mut visit).map_err(|e| e.to_string())?;
        Ok(out)
    }

    #[test]
    fn json_paths() {
        let got = leaves(
            r#" {"a": {"b": [1, {"c": -2.5e-3}], "t": true}, "s": "x\"\u00e9\ud83d\ude00", "n": null, "e": {}, "l": []} "#,
        );
        let want = [
            ("a.b[0]", "n:1"),
            ("a.b[1].c", "n:-2.5e-3"),
            ("a.t", "b:true"),
            ("s", "s:x\"é😀"),
            ("n", "null"),
        ];
        let want: Vec<(String, String)> = want
            .iter()
            .map(|(p, v)| ((*p).to_owned(), (*v).to_owned()))
            .collect();
        assert_eq!(got, Ok(want));
    }

    #[test]
    fn json_malformed() {
        for text in [
            "",
            "{",
            "{\"a\" 1}",
            "{\"a\":}",
            "[1,]",
            "[1 2]",
            "{\"a\":1}x",
            "\"abc",
            "tru",
            "{\"a\":\"\\q\"}",
            "{1:2}",
        ] {
            assert!(leaves(text).is_err(), "{text:?}");
        }
        let deep = "[".repeat(10_000);
        assert!(leaves(&deep).is_err());
    }

    #[test]
    fn json_random_bytes_never_panic() {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let alphabet: Vec<char> = "{}[]\":,.-+eE0123456789 tnfalsrue\\u\u{e9}\u{1f600}"
            .chars()
            .collect();
        let mut parsed = 0;
        for _ in 0..20_000 {
            let len = (next() % 40) as usize;
            let text: String = (0..len)
                .map(|_| alphabet[(next() % alphabet.len() as u64) as usize])
                .collect();
            parsed += usize::from(leaves(&text).is_ok());
        }
        // Mostly malformed, some documents (numbers, literals…).
        assert!(parsed > 0);
    }
}
