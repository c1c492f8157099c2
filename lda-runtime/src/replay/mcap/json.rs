//! Numbers out of JSON messages: the paths a channel's fields need ([`JsonPlan`]), and the
//! leaves of a message at those paths ([`Captured`]), read back as field values.
//!
//! serde_json walks the message without building its tree: a member on the way to a wanted
//! path is walked into, any other is skipped by serde_json unread (checked as JSON, its
//! numbers not converted). Numbers are read exactly (correctly rounded, as [`str::parse`]):
//! lda-runtime enables serde_json's `float_roundtrip`. A key given twice in an object walked
//! into (the root, and every object on the way to a wanted path) makes the message malformed,
//! an error naming the key's path: serde_json would keep one of the values silently. (In a
//! member skipped unread, a repeated key changes no value read.) For a field by joint name,
//! the first `name` entry of the joint and the first element at its index.

use std::collections::HashMap;
use std::fmt::{self, Write as _};

use serde::de::{DeserializeSeed, Deserializer, IgnoredAny, MapAccess, SeqAccess, Visitor};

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
    /// Every path walked into: a captured one with its slot, and the paths on the way to
    /// one (`a`, `a.b` for `a.b[2]`) with `None`.
    paths: HashMap<String, Option<usize>>,
    slots: usize,
    /// Whether `name` and which arrays are captured (for fields by joint name).
    names: bool,
    arrays: [bool; 3],
}

/// What a path of a message is to the plan.
#[derive(Clone, Copy)]
struct At {
    slot: Option<usize>,
    /// Its index, for an element of `name` and of each captured array.
    name: Option<usize>,
    arrays: [Option<usize>; 3],
}

impl At {
    const NOTHING: At = At {
        slot: None,
        name: None,
        arrays: [None; 3],
    };
}

impl JsonPlan {
    fn slot(&mut self, path: String) -> usize {
        self.way(&path);
        let next = self.slots;
        let slot = *self.paths.entry(path).or_insert(None).get_or_insert(next);
        if slot == next {
            self.slots += 1;
        }
        slot
    }

    /// Walks into the members on the way to `path`.
    fn way(&mut self, path: &str) {
        let ends = path
            .char_indices()
            .filter(|&(i, c)| i > 0 && matches!(c, '.' | '['));
        for (end, _) in ends {
            self.paths.entry(path[..end].to_owned()).or_insert(None);
        }
    }

    /// Captures the field `name` (a path, a stamp, or `<array>.<joint>`).
    pub(super) fn add(&mut self, name: &str) -> JsonField {
        let slot = self.slot(name.to_owned());
        let stamp = ["sec", "nanosec", "nsec"].map(|m| self.slot(format!("{name}.{m}")));
        let joint = match joint_field(name) {
            Some(JointField::Name(array, joint)) => {
                self.names = true;
                self.arrays[array as usize] = true;
                for way in ["name", array.name()] {
                    self.paths.entry(way.to_owned()).or_insert(None);
                }
                Some((array, joint))
            }
            _ => None,
        };
        JsonField { slot, stamp, joint }
    }

    /// What `path` is to the plan; `None`: skipped. The root (and a member named `""` of
    /// it, which keeps the root's path) is always walked.
    fn at(&self, path: &str) -> Option<At> {
        let way = self.paths.get(path);
        let mut at = At {
            slot: way.copied().flatten(),
            ..At::NOTHING
        };
        if self.names {
            at.name = element("name", path);
        }
        for array in Array::ALL {
            if self.arrays[array as usize] {
                at.arrays[array as usize] = element(array.name(), path);
            }
        }
        let walked = way.is_some()
            || path.is_empty()
            || at.name.is_some()
            || at.arrays.iter().any(Option::is_some);
        walked.then_some(at)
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

/// A JSON leaf captured at a wanted path.
#[derive(Debug, Clone, PartialEq)]
enum Capture {
    Absent,
    Number(f64),
    Null,
    /// Not a number: its text (shortened).
    Text(String),
}

/// A leaf of a message (booleans as numbers).
enum Leaf<'a> {
    Number(f64),
    Null,
    Text(&'a str),
}

impl Capture {
    fn of(leaf: &Leaf<'_>) -> Capture {
        match leaf {
            Leaf::Number(x) => Capture::Number(*x),
            Leaf::Null => Capture::Null,
            Leaf::Text(text) => Capture::Text(short(text)),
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

/// The leaves of the last message read at its plan's paths (buffers reused message to
/// message).
#[derive(Default)]
pub(super) struct Captured {
    captures: Vec<Capture>,
    names: Vec<(usize, String)>,
    arrays: [Vec<(usize, Capture)>; 3],
    path: String,
    /// The keys of the objects being walked: their text, and each key's span in it.
    key_text: String,
    keys: Vec<(usize, usize)>,
    /// The path of a key found twice.
    duplicate: Option<String>,
}

impl Captured {
    /// Reads a JSON message, capturing the leaves at the plan's paths; why the message is
    /// malformed.
    pub(super) fn read(&mut self, plan: &JsonPlan, data: &[u8]) -> Result<(), String> {
        let text =
            std::str::from_utf8(data).map_err(|e| format!("JSON message is not UTF-8: {e}"))?;
        self.captures.clear();
        self.captures.resize(plan.slots, Capture::Absent);
        self.names.clear();
        for array in &mut self.arrays {
            array.clear();
        }
        self.path.clear();
        self.key_text.clear();
        self.keys.clear();
        self.duplicate = None;
        let mut de = serde_json::Deserializer::from_str(text);
        let root = Node {
            plan,
            out: self,
            at: plan.at("").unwrap_or(At::NOTHING),
        };
        let result = root.deserialize(&mut de).and_then(|()| de.end());
        result.map_err(|e| match self.duplicate.take() {
            Some(key) => format!(
                "malformed JSON message: the key `{key}` appears twice ({e}); each key of an \
                 object may appear only once"
            ),
            None => format!("malformed JSON message: {e}"),
        })
    }

    /// Notes the key just appended to the path (its text from byte `from` of the path) as a
    /// key of the object whose keys start at `base`; `false` if the object has it already.
    fn new_key(&mut self, base: usize, from: usize) -> bool {
        let key = self.path.get(from..).unwrap_or("");
        let text = &self.key_text;
        let seen = self.keys[base..]
            .iter()
            .any(|&(s, e)| text.get(s..e) == Some(key));
        if seen {
            self.duplicate = Some(self.path.clone());
            return false;
        }
        let start = self.key_text.len();
        self.key_text.push_str(key);
        self.keys.push((start, self.key_text.len()));
        true
    }

    /// The leaf at `at`.
    fn leaf(&mut self, at: At, leaf: Leaf<'_>) {
        if let Some(slot) = at.slot {
            self.captures[slot] = Capture::of(&leaf);
        }
        if let (Some(k), Leaf::Text(name)) = (at.name, &leaf) {
            self.names.push((k, (*name).to_owned()));
        }
        for (array, k) in self.arrays.iter_mut().zip(at.arrays) {
            if let Some(k) = k {
                array.push((k, Capture::of(&leaf)));
            }
        }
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

/// A value at a walked path (`at`, the path in `out.path`), read by serde_json.
struct Node<'p, 'o> {
    plan: &'p JsonPlan,
    out: &'o mut Captured,
    at: At,
}

impl Node<'_, '_> {
    fn leaf<E>(self, leaf: Leaf<'_>) -> Result<(), E> {
        self.out.leaf(self.at, leaf);
        Ok(())
    }
}

impl<'de> DeserializeSeed<'de> for Node<'_, '_> {
    type Value = ();

    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_any(self)
    }
}

impl<'de> Visitor<'de> for Node<'_, '_> {
    type Value = ();

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a JSON value")
    }

    fn visit_bool<E>(self, b: bool) -> Result<(), E> {
        self.leaf(Leaf::Number(f64::from(u8::from(b))))
    }

    // Integers as the nearest f64 (`as` rounds to nearest), as `str::parse` reads them.
    fn visit_i64<E>(self, x: i64) -> Result<(), E> {
        self.leaf(Leaf::Number(x as f64))
    }

    fn visit_u64<E>(self, x: u64) -> Result<(), E> {
        self.leaf(Leaf::Number(x as f64))
    }

    fn visit_f64<E>(self, x: f64) -> Result<(), E> {
        self.leaf(Leaf::Number(x))
    }

    fn visit_str<E>(self, text: &str) -> Result<(), E> {
        self.leaf(Leaf::Text(text))
    }

    fn visit_unit<E>(self) -> Result<(), E> {
        self.leaf(Leaf::Null)
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<(), A::Error> {
        let (plan, out) = (self.plan, self.out);
        for index in 0usize.. {
            let len = out.path.len();
            let _ = write!(out.path, "[{index}]");
            let more = match plan.at(&out.path) {
                None => seq.next_element::<IgnoredAny>()?.is_some(),
                Some(at) => {
                    let out = &mut *out;
                    seq.next_element_seed(Node { plan, out, at })?.is_some()
                }
            };
            out.path.truncate(len);
            if !more {
                break;
            }
        }
        Ok(())
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<(), A::Error> {
        let (plan, out) = (self.plan, self.out);
        let (base, text) = (out.keys.len(), out.key_text.len());
        loop {
            let len = out.path.len();
            if map.next_key_seed(Key(&mut out.path))?.is_none() {
                out.keys.truncate(base);
                out.key_text.truncate(text);
                return Ok(());
            }
            let from = if len == 0 { 0 } else { len + 1 };
            if !out.new_key(base, from) {
                return Err(serde::de::Error::custom("a repeated key"));
            }
            match plan.at(&out.path) {
                None => {
                    map.next_value::<IgnoredAny>()?;
                }
                Some(at) => {
                    let out = &mut *out;
                    map.next_value_seed(Node { plan, out, at })?;
                }
            }
            out.path.truncate(len);
        }
    }
}

/// An object key, appended to the path (`a.b`; a key of the root is the path).
struct Key<'a>(&'a mut String);

impl<'de> DeserializeSeed<'de> for Key<'_> {
    type Value = ();

    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_str(self)
    }
}

impl Visitor<'_> for Key<'_> {
    type Value = ();

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("an object key")
    }

    fn visit_str<E>(self, key: &str) -> Result<(), E> {
        if !self.0.is_empty() {
            self.0.push('.');
        }
        self.0.push_str(key);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The values of `fields` in the message `text` (each a number or its error).
    fn values(fields: &[&str], text: &str) -> Result<Vec<Result<f64, String>>, String> {
        let mut plan = JsonPlan::default();
        let fields: Vec<JsonField> = fields.iter().map(|f| plan.add(f)).collect();
        let mut captured = Captured::default();
        captured.read(&plan, text.as_bytes())?;
        Ok(fields.iter().map(|f| captured.value(f)).collect())
    }

    fn number(field: &str, text: &str) -> f64 {
        match values(&[field], text) {
            Ok(v) => v[0].clone().unwrap_or_else(|e| panic!("{text}: {e}")),
            Err(e) => panic!("{text}: {e}"),
        }
    }

    #[test]
    fn json_paths() {
        let text = r#" {"a": {"b": [1, {"c": -2.5e-3}], "t": true}, "s": "x\"\u00e9\ud83d\ude00",
            "n": null, "e": {}, "l": [], "k.d": 4, "": {"r": 5}, "skip": [[{"x": 1e999}]]} "#;
        let fields = [
            "a.b[0]", "a.b[1].c", "a.t", "s", "n", "e", "l", "k.d", "r", "a.b[2]",
        ];
        let got = values(&fields, text).unwrap_or_else(|e| panic!("{e}"));
        let want: [Result<f64, String>; 10] = [
            Ok(1.0),
            Ok(-2.5e-3),
            Ok(1.0),
            Err("`x\"é😀` is not a number".into()),
            Err("missing (null)".into()),
            Err("missing (no such numeric field)".into()),
            Err("missing (no such numeric field)".into()),
            Ok(4.0),
            Ok(5.0),
            Err("missing (no such numeric field)".into()),
        ];
        assert_eq!(got, want);
    }

    #[test]
    fn json_stamps_joints_and_repeated_keys() {
        let text = r#"{"h": {"sec": 3, "nsec": 5e8}, "name": ["a", "b"], "velocity": [1, 2],
            "x": 2}"#;
        let fields = ["h", "velocity.b", "velocity.c", "x"];
        let got = values(&fields, text).unwrap_or_else(|e| panic!("{e}"));
        // `h`: 3 s + 5·10⁸ ns; `b`: joint 1 of `name`.
        assert_eq!(got[0], Ok(3.5));
        assert_eq!(got[1], Ok(2.0));
        assert_eq!(got[2], Err("missing (no joint `c` in `name`: a, b)".into()));
        assert_eq!(got[3], Ok(2.0));
        // A key repeated in an object that is read is refused, whichever value comes last.
        for text in [
            r#"{"x": 1, "x": 2}"#,
            r#"{"h": {"sec": 1, "sec": 2}, "x": 0}"#,
        ] {
            let e = values(&fields, text).map(|_| ()).unwrap_err().to_string();
            assert!(e.contains("appears twice"), "{text}: {e}");
        }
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
            "{\"a\": 01}",
            "{\"z\": [1.]}",
            "{\"a\": 1e400}",
        ] {
            let e = values(&["a"], text).err();
            assert!(
                e.as_deref()
                    .is_some_and(|e| e.starts_with("malformed JSON message: ")),
                "{text:?}: {e:?}"
            );
        }
        let e = Captured::default().read(&JsonPlan::default(), b"{\"a\": \"\xff\"}");
        assert!(e.is_err_and(|e| e.starts_with("JSON message is not UTF-8")));
        let deep = "[".repeat(10_000);
        assert!(values(&["a"], &deep).is_err());
        // A walked path deeper than serde_json's recursion limit (128).
        let path = format!("a{}", "[0]".repeat(200));
        let doc = format!("{{\"a\": {}1{}}}", "[".repeat(200), "]".repeat(200));
        let e = values(&[&path], &doc).err().unwrap_or_default();
        assert!(e.contains("recursion limit exceeded"), "{e}");
        // Skipped members are checked, not converted: any depth, any number.
        let doc = format!(
            "{{\"a\": 1, \"b\": {}1e400{}}}",
            "[".repeat(200),
            "]".repeat(200)
        );
        assert_eq!(number("a", &doc), 1.0);
    }

    #[test]
    fn json_numbers_read_as_str_parse_reads_them() {
        let mut rng = lda_test_support::rng::Lcg(0x9e37_79b9_7f4a_7c15);
        let mut next = move || rng.bits31();
        let mut texts: Vec<String> = [
            "0",
            "-0",
            "-0.0",
            "0.1",
            "1e-400",
            "-1e-400",
            "4.9e-324",
            "2.4703282292062328e-324",
            "2.2250738585072011e-308",
            "1.7976931348623157e308",
            "9007199254740993",
            "18446744073709551615",
            "18446744073709551616",
            "-9223372036854775809",
            "3.8349519697141029e-4",
            "1.7731000000000001",
            "0.30000000000000004",
        ]
        .map(str::to_owned)
        .into();
        for _ in 0..20_000 {
            let digits = (next() % 30 + 1) as usize;
            let mut t = String::new();
            if next() % 2 == 0 {
                t.push('-');
            }
            let point = (next() % (digits as u64 + 1)) as usize;
            for i in 0..digits {
                if i == point && i > 0 {
                    t.push('.');
                }
                let d = if i == 0 && digits > 1 {
                    next() % 9 + 1
                } else {
                    next() % 10
                };
                t.push(char::from(b'0' + d as u8));
            }
            if next() % 2 == 0 {
                let _ = write!(t, "e{}", (next() % 660) as i64 - 340);
            }
            texts.push(t);
        }
        for t in &texts {
            let Ok(want) = t.parse::<f64>() else {
                panic!("{t}")
            };
            if want.is_infinite() {
                continue;
            }
            let got = number("x", &format!("{{\"x\": {t}}}"));
            assert_eq!(got.to_bits(), want.to_bits(), "{t}");
        }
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
            parsed += usize::from(values(&["a", "e", "position.u"], &text).is_ok());
        }
        // Mostly malformed, some documents (numbers, literals…).
        assert!(parsed > 0);
    }
}
