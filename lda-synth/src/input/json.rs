//! JSON text to a [`serde_json::Value`], refusing an object key given twice (serde_json's own
//! `Value` keeps the last value of a repeated key silently). Errors keep serde_json's line and
//! column; nesting stays bounded by serde_json's recursion limit (128).

use serde::de::{self, DeserializeSeed, MapAccess, SeqAccess, Visitor};
use serde_json::{Map, Number, Value};
use std::fmt;

/// A key given twice in one object.
#[derive(Debug)]
pub struct Duplicate {
    /// JSON path of the second occurrence (`$.parameters.c`).
    pub path: String,
    /// The key.
    pub key: String,
}

/// A parse failure: serde_json's error (with its position) and, for a repeated key, which.
#[derive(Debug)]
pub struct Error {
    /// The error, at its line and column.
    pub json: serde_json::Error,
    /// Set when the error is a repeated key.
    pub duplicate: Option<Duplicate>,
}

/// Parse `text` as one JSON value.
pub fn parse(text: &str) -> Result<Value, Error> {
    let mut state = State::default();
    let mut de = serde_json::Deserializer::from_str(text);
    let value = Seed { state: &mut state }
        .deserialize(&mut de)
        .and_then(|v| de.end().map(|()| v));
    value.map_err(|json| Error {
        json,
        duplicate: state.duplicate,
    })
}

/// One step of a JSON path.
enum Step {
    Key(String),
    Index(usize),
}

/// The path to the value being read, and the repeated key once found.
#[derive(Default)]
struct State {
    path: Vec<Step>,
    duplicate: Option<Duplicate>,
}

impl State {
    /// `$.a.b[2]` (the form serde_path_to_error's paths take in messages) with `key` added.
    fn path_with(&self, key: &str) -> String {
        let mut s = String::from("$");
        for step in &self.path {
            match step {
                Step::Key(k) => {
                    s.push('.');
                    s.push_str(k);
                }
                Step::Index(i) => s.push_str(&format!("[{i}]")),
            }
        }
        s.push('.');
        s.push_str(key);
        s
    }
}

/// Builds one value, recursing through arrays and objects with the path kept in `state`.
struct Seed<'a> {
    state: &'a mut State,
}

impl<'de> DeserializeSeed<'de> for Seed<'_> {
    type Value = Value;

    fn deserialize<D: de::Deserializer<'de>>(self, d: D) -> Result<Value, D::Error> {
        d.deserialize_any(self)
    }
}

impl<'de> Visitor<'de> for Seed<'_> {
    type Value = Value;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a JSON value")
    }

    fn visit_bool<E>(self, v: bool) -> Result<Value, E> {
        Ok(Value::Bool(v))
    }

    fn visit_i64<E>(self, v: i64) -> Result<Value, E> {
        Ok(Value::Number(v.into()))
    }

    fn visit_u64<E>(self, v: u64) -> Result<Value, E> {
        Ok(Value::Number(v.into()))
    }

    fn visit_f64<E>(self, v: f64) -> Result<Value, E> {
        // JSON has no NaN or infinity; serde_json's own Value does the same.
        Ok(Number::from_f64(v).map_or(Value::Null, Value::Number))
    }

    fn visit_str<E>(self, v: &str) -> Result<Value, E> {
        Ok(Value::String(v.to_owned()))
    }

    fn visit_string<E>(self, v: String) -> Result<Value, E> {
        Ok(Value::String(v))
    }

    fn visit_unit<E>(self) -> Result<Value, E> {
        Ok(Value::Null)
    }

    fn visit_none<E>(self) -> Result<Value, E> {
        Ok(Value::Null)
    }

    fn visit_some<D: de::Deserializer<'de>>(self, d: D) -> Result<Value, D::Error> {
        d.deserialize_any(self)
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Value, A::Error> {
        let mut out = Vec::new();
        loop {
            self.state.path.push(Step::Index(out.len()));
            let next = seq.next_element_seed(Seed {
                state: &mut *self.state,
            })?;
            self.state.path.pop();
            match next {
                Some(v) => out.push(v),
                None => return Ok(Value::Array(out)),
            }
        }
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Value, A::Error> {
        let mut out = Map::new();
        while let Some(key) = map.next_key::<String>()? {
            if out.contains_key(&key) {
                let message = format!("duplicate key `{key}`");
                self.state.duplicate = Some(Duplicate {
                    path: self.state.path_with(&key),
                    key,
                });
                return Err(de::Error::custom(message));
            }
            self.state.path.push(Step::Key(key.clone()));
            let value = map.next_value_seed(Seed {
                state: &mut *self.state,
            })?;
            self.state.path.pop();
            out.insert(key, value);
        }
        Ok(Value::Object(out))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn duplicate(text: &str) -> (String, String, usize, usize) {
        match parse(text) {
            Ok(v) => panic!("accepted {text}: {v}"),
            Err(Error {
                json,
                duplicate: Some(d),
            }) => (d.path, d.key, json.line(), json.column()),
            Err(e) => panic!("not a duplicate: {}", e.json),
        }
    }

    #[test]
    fn values_are_those_of_serde_json() {
        let text = r#"{"b": [1, -2, 3.5, "x", null, true, {"z": []}], "a": {"c": 1e300}}"#;
        let ours = parse(text).unwrap_or_else(|e| panic!("{}", e.json));
        let theirs: Value = serde_json::from_str(text).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(ours, theirs);
        // Key order is kept (preserve_order), as serde_json's.
        assert_eq!(ours.to_string(), theirs.to_string());
        assert!(ours.to_string().starts_with(r#"{"b":"#));
    }

    #[test]
    fn a_repeated_key_is_refused_at_its_path_and_line() {
        let (path, key, line, _) = duplicate("{\n \"p\": {\n  \"c\": 1,\n  \"c\": 2\n }\n}");
        assert_eq!((path.as_str(), key.as_str(), line), ("$.p.c", "c", 4));
        let (path, _, line, col) = duplicate(r#"[0, {"a": [{"x": 1, "y": 2, "x": 3}]}]"#);
        assert_eq!((path.as_str(), line), ("$[1].a[0].x", 1));
        // serde_json's column: just after the repeated key.
        let at = r#"[0, {"a": [{"x": 1, "y": 2, "x""#.len();
        assert_eq!(col, at);
        // The same key in different objects is fine.
        assert!(parse(r#"{"a": {"k": 1}, "b": {"k": 2}, "k": 3}"#).is_ok());
    }

    #[test]
    fn syntax_errors_and_deep_nesting_are_errors() {
        for bad in ["", "{", "[1,]", "{\"a\" 1}", "[1] 2", "nul"] {
            let e = parse(bad)
                .err()
                .unwrap_or_else(|| panic!("accepted {bad:?}"));
            assert!(e.duplicate.is_none(), "{bad:?}");
        }
        // serde_json's recursion limit, no stack overflow.
        let deep = "[".repeat(100_000) + &"]".repeat(100_000);
        let e = parse(&deep)
            .err()
            .unwrap_or_else(|| panic!("accepted deep nesting"));
        assert!(e.json.to_string().contains("recursion limit"), "{}", e.json);
        let deep = "{\"a\":".repeat(100_000) + "1" + &"}".repeat(100_000);
        assert!(parse(&deep).is_err());
    }
}
