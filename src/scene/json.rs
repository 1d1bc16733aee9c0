//! Strict JSON for the documents users write (scene files, pipelines): an object that names
//! the same key twice is refused, with the key's path and its line and column. Plain
//! `serde_json` keeps the last value silently, so `{"integration": {"dt": 0.1, "dt": 0.5}}`
//! would run at dt = 0.5 while its author reads 0.1.

use serde::de::{self, DeserializeSeed, Deserializer, MapAccess, SeqAccess, Visitor};
use serde_json::{Map, Number, Value};
use std::fmt;

/// Parses `text` as one JSON value; a repeated key in any object is an error that names the
/// key's path (`integration.dt`, `stages[1].set.seed`) and where the repeat stands.
pub fn parse(text: &str) -> serde_json::Result<Value> {
    let mut de = serde_json::Deserializer::from_str(text);
    let value = Strict { path: String::new() }.deserialize(&mut de)?;
    de.end()?;
    Ok(value)
}

/// A value at `path` in the document, read with duplicate keys refused.
struct Strict {
    path: String,
}

impl<'de> DeserializeSeed<'de> for Strict {
    type Value = Value;

    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Value, D::Error> {
        d.deserialize_any(self)
    }
}

impl<'de> Visitor<'de> for Strict {
    type Value = Value;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a JSON value")
    }

    fn visit_bool<E>(self, v: bool) -> Result<Value, E> {
        Ok(Value::Bool(v))
    }

    fn visit_i64<E>(self, v: i64) -> Result<Value, E> {
        Ok(Value::from(v))
    }

    fn visit_u64<E>(self, v: u64) -> Result<Value, E> {
        Ok(Value::from(v))
    }

    fn visit_f64<E: de::Error>(self, v: f64) -> Result<Value, E> {
        Number::from_f64(v)
            .map(Value::Number)
            .ok_or_else(|| E::custom(format_args!("{}: {v} is not a finite number", self.shown())))
    }

    fn visit_str<E>(self, v: &str) -> Result<Value, E> {
        Ok(Value::String(v.to_string()))
    }

    fn visit_string<E>(self, v: String) -> Result<Value, E> {
        Ok(Value::String(v))
    }

    fn visit_unit<E>(self) -> Result<Value, E> {
        Ok(Value::Null)
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Value, A::Error> {
        let mut items = Vec::new();
        while let Some(v) = seq.next_element_seed(Strict {
            path: format!("{}[{}]", self.path, items.len()),
        })? {
            items.push(v);
        }
        Ok(Value::Array(items))
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Value, A::Error> {
        let mut obj = Map::new();
        while let Some(key) = map.next_key::<String>()? {
            let path = if self.path.is_empty() {
                key.clone()
            } else {
                format!("{}.{key}", self.path)
            };
            if obj.contains_key(&key) {
                return Err(de::Error::custom(format_args!(
                    "key {path:?} appears twice; expected each key once (JSON keeps only the last, silently)"
                )));
            }
            let value = map.next_value_seed(Strict { path })?;
            obj.insert(key, value);
        }
        Ok(Value::Object(obj))
    }
}

impl Strict {
    /// The path for a message: the document itself when it is the top.
    fn shown(&self) -> &str {
        if self.path.is_empty() {
            "the document"
        } else {
            &self.path
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_document_without_repeats_reads_as_serde_json_reads_it() {
        let text = r#"{"seed": 7, "domain": {"lx": 24.5, "ly": -3}, "stages": [{"a": null, "b": [true, "x"]}],
                       "big": 18446744073709551615, "tiny": 1e-300, "order": {"z": 1, "a": 2}}"#;
        let strict = parse(text).unwrap();
        let plain: Value = serde_json::from_str(text).unwrap();
        assert_eq!(strict, plain);
        // the order of keys is kept (the scene's resolved document relies on it)
        let keys: Vec<&String> = strict["order"].as_object().unwrap().keys().collect();
        assert_eq!(keys, ["z", "a"]);
        // doubles round-trip exactly, as with plain serde_json
        assert_eq!(strict["tiny"].as_f64(), Some(1e-300));
    }

    #[test]
    fn a_repeated_key_is_refused_with_its_path_and_place() {
        for (text, path, line) in [
            ("{\"seed\": 1,\n \"seed\": 2}", "seed", 2),
            ("{\"integration\": {\"dt\": 0.1,\n\n \"dt\": 0.5}}", "integration.dt", 3),
            ("{\"stages\": [{}, {\"set\": {\"seed\": 1, \"seed\": 2}}]}", "stages[1].set.seed", 1),
        ] {
            let e = parse(text).unwrap_err().to_string();
            assert!(e.contains(&format!("key {path:?} appears twice")), "{e}");
            assert!(e.contains(&format!("line {line}")), "{e}");
        }
        // the same key in two different objects is no repeat
        assert!(parse(r#"{"a": {"x": 1}, "b": {"x": 2}}"#).is_ok());
    }

    #[test]
    fn malformed_text_is_still_refused() {
        for text in ["{", "{\"a\": 1,}", "[1, 2] 3", "", "{\"a\": 01}"] {
            assert!(parse(text).is_err(), "{text}");
        }
    }
}
