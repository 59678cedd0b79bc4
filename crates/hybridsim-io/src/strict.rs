//! Strict JSON for scenario files: a duplicate key is an error (serde_json
//! keeps the last value silently), and a struct is read only from an object
//! (serde's derived structs also accept an array, positionally, so that
//! `"solver": [1]` would mean rtol = 1).
//!
//! [`parse`] reads bytes into a [`Value`], rejecting duplicate keys;
//! [`Strict`] deserializes typed data from a `Value`, rejecting arrays where
//! a struct is expected, at any depth. Both report through serde's error
//! type, so `serde_path_to_error` names the field.

use crate::overrides::Step;
use serde::de::{self, DeserializeSeed, Deserializer, IntoDeserializer, MapAccess, SeqAccess, Visitor};
use serde_json::{Map, Value};
use std::fmt;

/// A JSON value read with duplicate keys rejected.
struct NoDuplicates(Value);

impl<'de> de::Deserialize<'de> for NoDuplicates {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(NoDuplicatesVisitor)
    }
}

struct NoDuplicatesVisitor;

impl<'de> Visitor<'de> for NoDuplicatesVisitor {
    type Value = NoDuplicates;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a JSON value")
    }
    fn visit_bool<E>(self, v: bool) -> Result<NoDuplicates, E> {
        Ok(NoDuplicates(Value::Bool(v)))
    }
    fn visit_i64<E>(self, v: i64) -> Result<NoDuplicates, E> {
        Ok(NoDuplicates(Value::from(v)))
    }
    fn visit_u64<E>(self, v: u64) -> Result<NoDuplicates, E> {
        Ok(NoDuplicates(Value::from(v)))
    }
    fn visit_f64<E>(self, v: f64) -> Result<NoDuplicates, E> {
        Ok(NoDuplicates(Value::from(v)))
    }
    fn visit_str<E>(self, v: &str) -> Result<NoDuplicates, E> {
        Ok(NoDuplicates(Value::String(v.to_string())))
    }
    fn visit_string<E>(self, v: String) -> Result<NoDuplicates, E> {
        Ok(NoDuplicates(Value::String(v)))
    }
    fn visit_unit<E>(self) -> Result<NoDuplicates, E> {
        Ok(NoDuplicates(Value::Null))
    }
    fn visit_none<E>(self) -> Result<NoDuplicates, E> {
        Ok(NoDuplicates(Value::Null))
    }
    fn visit_some<D: Deserializer<'de>>(self, d: D) -> Result<NoDuplicates, D::Error> {
        de::Deserialize::deserialize(d)
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<NoDuplicates, A::Error> {
        let mut out = Vec::new();
        while let Some(NoDuplicates(v)) = seq.next_element()? {
            out.push(v);
        }
        Ok(NoDuplicates(Value::Array(out)))
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<NoDuplicates, A::Error> {
        let mut out = Map::new();
        while let Some(key) = map.next_key::<String>()? {
            if out.contains_key(&key) {
                return Err(de::Error::custom(format!("duplicate key `{key}`")));
            }
            let NoDuplicates(v) = map.next_value()?;
            out.insert(key, v);
        }
        Ok(NoDuplicates(Value::Object(out)))
    }
}

/// Reads one JSON document; a duplicate key at any depth is an error. The
/// error comes with the path where it is (`None` at the top level).
pub fn parse(bytes: &[u8]) -> Result<Value, (Option<String>, String)> {
    let mut de = serde_json::Deserializer::from_slice(bytes);
    let NoDuplicates(v) = serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let path = e.path().to_string();
        ((path != ".").then_some(path), e.into_inner().to_string())
    })?;
    de.end().map_err(|e| (None, e.to_string()))?;
    Ok(v)
}

/// A deserializer over a [`Value`] that reads structs only from objects.
pub struct Strict(pub Value);

type E = serde_json::Error;

impl<'de> Deserializer<'de> for Strict {
    type Error = E;

    fn deserialize_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, E> {
        match self.0 {
            Value::Array(items) => visitor.visit_seq(StrictSeq(items.into_iter())),
            Value::Object(map) => visitor.visit_map(StrictMap {
                entries: map.into_iter(),
                value: None,
            }),
            other => other.deserialize_any(visitor),
        }
    }

    fn deserialize_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        _fields: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, E> {
        match self.0 {
            Value::Object(_) => self.deserialize_any(visitor),
            other => Err(de::Error::invalid_type(
                unexpected(&other),
                &"an object with named fields",
            )),
        }
    }

    fn deserialize_option<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, E> {
        match self.0 {
            Value::Null => visitor.visit_none(),
            other => visitor.visit_some(Strict(other)),
        }
    }

    fn deserialize_newtype_struct<V: Visitor<'de>>(self, _name: &'static str, visitor: V) -> Result<V::Value, E> {
        visitor.visit_newtype_struct(self)
    }

    fn deserialize_enum<V: Visitor<'de>>(
        self,
        name: &'static str,
        variants: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, E> {
        match self.0 {
            // An externally tagged variant with content: {"variant": content}.
            Value::Object(map) if map.len() == 1 => {
                let (variant, content) = map.into_iter().next().expect("one entry");
                visitor.visit_enum(StrictEnum { variant, content })
            }
            other => other.deserialize_enum(name, variants, visitor),
        }
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string
        bytes byte_buf unit unit_struct seq tuple tuple_struct map identifier ignored_any
    }
}

fn unexpected(v: &Value) -> de::Unexpected<'_> {
    match v {
        Value::Null => de::Unexpected::Unit,
        Value::Bool(b) => de::Unexpected::Bool(*b),
        Value::Number(n) => n
            .as_f64()
            .map_or(de::Unexpected::Other("number"), de::Unexpected::Float),
        Value::String(s) => de::Unexpected::Str(s),
        Value::Array(_) => de::Unexpected::Seq,
        Value::Object(_) => de::Unexpected::Map,
    }
}

struct StrictSeq(std::vec::IntoIter<Value>);

impl<'de> SeqAccess<'de> for StrictSeq {
    type Error = E;
    fn next_element_seed<T: DeserializeSeed<'de>>(&mut self, seed: T) -> Result<Option<T::Value>, E> {
        self.0.next().map(|v| seed.deserialize(Strict(v))).transpose()
    }
    fn size_hint(&self) -> Option<usize> {
        Some(self.0.len())
    }
}

struct StrictMap {
    entries: serde_json::map::IntoIter,
    value: Option<Value>,
}

impl<'de> MapAccess<'de> for StrictMap {
    type Error = E;
    fn next_key_seed<K: DeserializeSeed<'de>>(&mut self, seed: K) -> Result<Option<K::Value>, E> {
        match self.entries.next() {
            Some((k, v)) => {
                self.value = Some(v);
                seed.deserialize(k.into_deserializer()).map(Some)
            }
            None => Ok(None),
        }
    }
    fn next_value_seed<V: DeserializeSeed<'de>>(&mut self, seed: V) -> Result<V::Value, E> {
        let v = self
            .value
            .take()
            .ok_or_else(|| de::Error::custom("a value without its key"))?;
        seed.deserialize(Strict(v))
    }
}

struct StrictEnum {
    variant: String,
    content: Value,
}

impl<'de> de::EnumAccess<'de> for StrictEnum {
    type Error = E;
    type Variant = StrictVariant;
    fn variant_seed<V: DeserializeSeed<'de>>(self, seed: V) -> Result<(V::Value, StrictVariant), E> {
        let v = seed.deserialize(self.variant.into_deserializer())?;
        Ok((v, StrictVariant(self.content)))
    }
}

struct StrictVariant(Value);

impl<'de> de::VariantAccess<'de> for StrictVariant {
    type Error = E;
    fn unit_variant(self) -> Result<(), E> {
        match self.0 {
            Value::Null => Ok(()),
            other => Err(de::Error::invalid_type(unexpected(&other), &"no content")),
        }
    }
    fn newtype_variant_seed<T: DeserializeSeed<'de>>(self, seed: T) -> Result<T::Value, E> {
        seed.deserialize(Strict(self.0))
    }
    fn tuple_variant<V: Visitor<'de>>(self, _len: usize, visitor: V) -> Result<V::Value, E> {
        Strict(self.0).deserialize_any(visitor)
    }
    fn struct_variant<V: Visitor<'de>>(self, fields: &'static [&'static str], visitor: V) -> Result<V::Value, E> {
        Strict(self.0).deserialize_struct("", fields, visitor)
    }
}

/// The outcome of [`deserialize_recovering`]: the value, if one could be
/// built, and every error met on the way as `(field path, message)`.
pub type Recovered<T> = (Option<T>, Vec<(String, String)>);

/// Deserializes `value` strictly, collecting up to `max_errors` errors
/// instead of stopping at the first, so that a file's schema mistakes are
/// reported together with the model's own checks.
///
/// The recovery is a compiler's: an unknown key with a close known name
/// (`gaurd`) is read as that name for the rest of the checks, any other
/// unknown key is dropped, and a value of the wrong type is dropped (a
/// required one ends the recovery, as nothing can stand in for it). The
/// value built from a recovered document is returned with its errors, so
/// that the caller can check the rest of the model; it must not be run.
/// Paths are dotted (`edges[2].gaurd`), relative to `value`.
pub fn deserialize_recovering<T: de::DeserializeOwned>(mut value: Value, max_errors: usize) -> Recovered<T> {
    let mut errors: Vec<(String, String)> = Vec::new();
    let mut dropped: Vec<Vec<Step>> = Vec::new();
    loop {
        let e = match serde_path_to_error::deserialize::<_, T>(Strict(value.clone())) {
            Ok(t) => return (Some(t), errors),
            Err(e) => e,
        };
        let steps: Vec<Step> = e
            .path()
            .iter()
            .filter_map(|s| match s {
                serde_path_to_error::Segment::Map { key } => Some(Step::Key(key.clone())),
                serde_path_to_error::Segment::Seq { index } => Some(Step::Index(*index)),
                _ => None,
            })
            .collect();
        let message = e.into_inner().to_string();
        if errors.len() >= max_errors {
            return (None, errors);
        }
        if let Some((unknown, expected)) = unknown_field(&message) {
            // The path names the object that holds the unknown key (or the
            // key itself, depending on where serde noticed).
            let mut object = steps.clone();
            if object.last() == Some(&Step::Key(unknown.clone())) {
                object.pop();
            }
            let mut field = object.clone();
            field.push(Step::Key(unknown.clone()));
            let hint = did_you_mean(&unknown, expected.iter().map(String::as_str));
            let list = expected.iter().map(|k| format!("`{k}`")).collect::<Vec<_>>().join(", ");
            errors.push((
                dotted(&field),
                format!("unknown field `{unknown}`{hint} (expected one of {list})"),
            ));
            let Some(Value::Object(map)) = at_mut(&mut value, &object) else {
                return (None, errors);
            };
            let Some(v) = map.remove(&unknown) else {
                return (None, errors);
            };
            // Read as the name it is close to, if that name is free.
            let close = expected
                .iter()
                .filter(|k| !map.contains_key(k.as_str()))
                .map(|k| (strsim::jaro_winkler(&unknown, k), k))
                .filter(|(score, _)| *score >= 0.8)
                .max_by(|a, b| a.0.total_cmp(&b.0));
            if let Some((_, k)) = close {
                map.insert(k.clone(), v);
            }
            continue;
        }
        if let Some(missing) = missing_field(&message) {
            let mut field = steps.clone();
            field.push(Step::Key(missing));
            if dropped.contains(&field) {
                // The value dropped for its type was required: its error
                // stands for this one, and nothing can be built.
                return (None, errors);
            }
            errors.push((dotted(&field), message));
            return (None, errors);
        }
        let message = match message.strip_prefix("unknown variant ").map(quoted) {
            Some(words) if !words.is_empty() => {
                let hint = did_you_mean(&words[0], words[1..].iter().map(String::as_str));
                let list = words[1..]
                    .iter()
                    .map(|k| format!("`{k}`"))
                    .collect::<Vec<_>>()
                    .join(", ");
                format!("unknown value `{}`{hint} (expected one of {list})", words[0])
            }
            _ => message,
        };
        errors.push((dotted(&steps), message));
        // Drop the value of the wrong type, if it is an object's field.
        let Some((Step::Key(key), parent)) = steps.split_last() else {
            return (None, errors);
        };
        let removed = match at_mut(&mut value, parent) {
            Some(Value::Object(map)) => map.remove(key).is_some(),
            _ => false,
        };
        if !removed {
            return (None, errors);
        }
        dropped.push(steps.clone());
    }
}

/// A dotted path, `.` for the document itself.
fn dotted(steps: &[Step]) -> String {
    let out = crate::overrides::dotted(steps);
    if out.is_empty() {
        ".".into()
    } else {
        out
    }
}

fn at_mut<'a>(mut v: &'a mut Value, steps: &[Step]) -> Option<&'a mut Value> {
    for s in steps {
        v = match (s, v) {
            (Step::Key(k), Value::Object(m)) => m.get_mut(k)?,
            (Step::Index(i), Value::Array(a)) => a.get_mut(*i)?,
            _ => return None,
        };
    }
    Some(v)
}

/// The words between backticks in `text`, in order.
fn quoted(text: &str) -> Vec<String> {
    text.split('`').skip(1).step_by(2).map(str::to_string).collect()
}

/// serde's "unknown field `x`, expected one of `a`, `b`" (or "expected `a`
/// or `b`", "expected `a`", "there are no fields"): the key and the known ones.
fn unknown_field(message: &str) -> Option<(String, Vec<String>)> {
    let rest = message.strip_prefix("unknown field ")?;
    let mut words = quoted(rest);
    if words.is_empty() {
        return None;
    }
    let unknown = words.remove(0);
    Some((unknown, words))
}

/// serde's "missing field `x`": the key.
fn missing_field(message: &str) -> Option<String> {
    message
        .strip_prefix("missing field ")
        .and_then(|r| quoted(r).into_iter().next())
}

/// `"; did you mean `x`?"` for the known name closest to `word`, if one is
/// close (Jaro–Winkler similarity ≥ 0.8, the measure clap uses for its own
/// suggestions), else empty.
pub fn did_you_mean<'a>(word: &str, known: impl IntoIterator<Item = &'a str>) -> String {
    known
        .into_iter()
        .map(|k| (strsim::jaro_winkler(word, k), k))
        .filter(|(score, _)| *score >= 0.8)
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .map_or_else(String::new, |(_, k)| format!("; did you mean `{k}`?"))
}
