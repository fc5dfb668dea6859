//! Python values read into fm_core's configs without coercion: a bool is
//! not a number, a number not a bool, a string neither (serde's visitors
//! see exactly the Python type). Errors name the user's dotted path
//! (sequence elements 1-based, as `Scenario.set` takes them) with the value
//! given and the field's allowed values from the core's catalogue.

use fm_core::schema::{join, Rule};
use fm_core::FmError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use serde::de::{self, IntoDeserializer};

/// Deserialises `T` from the Python value `obj`, which sits at `what` in a
/// scenario (`""` for a whole one).
pub fn deserialize<T: de::DeserializeOwned>(
    obj: &Bound<'_, PyAny>,
    what: &str,
) -> Result<T, FmError> {
    serde_path_to_error::deserialize(Strict(obj.clone())).map_err(|e| {
        let keys: Vec<String> = e
            .path()
            .iter()
            .filter_map(|seg| match seg {
                serde_path_to_error::Segment::Map { key } => Some(key.clone()),
                serde_path_to_error::Segment::Seq { index } => Some((index + 1).to_string()),
                _ => None,
            })
            .collect();
        explain(obj, what, &keys, &e.into_inner().0)
    })
}

/// A deserialisation failure, in serde's words until [`explain`] rewords it.
#[derive(Debug)]
pub struct Error(String);

impl std::fmt::Display for Error {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Error {}

impl de::Error for Error {
    fn custom<M: std::fmt::Display>(msg: M) -> Self {
        Error(msg.to_string())
    }
}

/// A Python value as a serde deserializer.
struct Strict<'py>(Bound<'py, PyAny>);

impl<'de, 'py> de::Deserializer<'de> for Strict<'py> {
    type Error = Error;

    fn deserialize_any<V: de::Visitor<'de>>(self, v: V) -> Result<V::Value, Error> {
        let o = &self.0;
        if o.is_none() {
            v.visit_unit()
        } else if o.is_instance_of::<PyBool>() {
            v.visit_bool(o.is_truthy().unwrap_or(false))
        } else if o.is_instance_of::<PyInt>() {
            match (o.extract::<i64>(), o.extract::<u64>()) {
                (Ok(i), _) => v.visit_i64(i),
                (_, Ok(u)) => v.visit_u64(u),
                _ => Err(de::Error::custom("is too large an integer")),
            }
        } else if o.is_instance_of::<PyFloat>() {
            v.visit_f64(o.extract().unwrap_or(f64::NAN))
        } else if o.is_instance_of::<PyString>() {
            v.visit_string(o.extract().unwrap_or_default())
        } else if let Ok(d) = o.cast::<PyDict>() {
            // A component's `kind` leads its table (see fm_core's `kinds!`).
            let mut entries = Vec::with_capacity(d.len());
            for (k, val) in d.iter() {
                let Ok(key) = k.extract::<String>() else {
                    return Err(de::Error::custom(format!(
                        "has a key that is not a string: {}",
                        short_repr(&k)
                    )));
                };
                entries.push((key, val));
            }
            entries.sort_by_key(|(k, _)| k != "kind");
            v.visit_map(Map {
                entries: entries.into_iter(),
                value: None,
            })
        } else if o.is_instance_of::<PyList>() || o.is_instance_of::<PyTuple>() {
            let items: Vec<Bound<'py, PyAny>> = o
                .try_iter()
                .map_err(|e| de::Error::custom(e.to_string()))?
                .collect::<PyResult<_>>()
                .map_err(|e| de::Error::custom(e.to_string()))?;
            v.visit_seq(Seq(items.into_iter()))
        } else {
            let ty = o
                .get_type()
                .name()
                .map(|n| n.to_string())
                .unwrap_or_else(|_| "?".into());
            Err(de::Error::custom(format!(
                "has an unsupported type ({ty}); use numbers, booleans, strings, lists or tables"
            )))
        }
    }

    fn deserialize_option<V: de::Visitor<'de>>(self, v: V) -> Result<V::Value, Error> {
        if self.0.is_none() {
            v.visit_none()
        } else {
            v.visit_some(self)
        }
    }

    /// Unit enums (the scheme, the discretisation) are written by name.
    fn deserialize_enum<V: de::Visitor<'de>>(
        self,
        _name: &'static str,
        _variants: &'static [&'static str],
        v: V,
    ) -> Result<V::Value, Error> {
        match self.0.extract::<String>() {
            Ok(s) if self.0.is_instance_of::<PyString>() => v.visit_enum(s.into_deserializer()),
            _ => Err(de::Error::invalid_type(
                de::Unexpected::Other("a non-string"),
                &"a name",
            )),
        }
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string
        bytes byte_buf unit unit_struct newtype_struct seq tuple
        tuple_struct map struct identifier ignored_any
    }
}

struct Seq<'py>(std::vec::IntoIter<Bound<'py, PyAny>>);

impl<'de, 'py> de::SeqAccess<'de> for Seq<'py> {
    type Error = Error;
    fn next_element_seed<T: de::DeserializeSeed<'de>>(
        &mut self,
        seed: T,
    ) -> Result<Option<T::Value>, Error> {
        self.0
            .next()
            .map(|v| seed.deserialize(Strict(v)))
            .transpose()
    }
    fn size_hint(&self) -> Option<usize> {
        Some(self.0.len())
    }
}

struct Map<'py> {
    entries: std::vec::IntoIter<(String, Bound<'py, PyAny>)>,
    value: Option<Bound<'py, PyAny>>,
}

impl<'de, 'py> de::MapAccess<'de> for Map<'py> {
    type Error = Error;
    fn next_key_seed<K: de::DeserializeSeed<'de>>(
        &mut self,
        seed: K,
    ) -> Result<Option<K::Value>, Error> {
        match self.entries.next() {
            Some((k, v)) => {
                self.value = Some(v);
                seed.deserialize(k.into_deserializer()).map(Some)
            }
            None => Ok(None),
        }
    }
    fn next_value_seed<V: de::DeserializeSeed<'de>>(&mut self, seed: V) -> Result<V::Value, Error> {
        match self.value.take() {
            Some(v) => seed.deserialize(Strict(v)),
            None => Err(de::Error::custom("a value without a key")),
        }
    }
}

/// The value at `keys` below `root` (dict keys and 1-based list indices).
fn at<'py>(root: &Bound<'py, PyAny>, keys: &[String]) -> Option<Bound<'py, PyAny>> {
    let mut node = root.clone();
    for k in keys {
        node = if let Ok(d) = node.cast::<PyDict>() {
            d.get_item(k).ok().flatten()?
        } else {
            let i = k.parse::<usize>().ok()?.checked_sub(1)?;
            node.get_item(i).ok()?
        };
    }
    Some(node)
}

fn short_repr(obj: &Bound<'_, PyAny>) -> String {
    let r = obj
        .repr()
        .map(|r| r.to_string())
        .unwrap_or_else(|_| "?".into());
    if r.chars().count() > 60 {
        format!("{}...", r.chars().take(57).collect::<String>())
    } else {
        r
    }
}

/// How a value is shown in a message: numbers and strings as written,
/// sequences and tables by their size.
fn show(v: &Bound<'_, PyAny>) -> String {
    if let Ok(d) = v.cast::<PyDict>() {
        return format!("(a table of {} keys)", d.len());
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        return format!("[{} values]", v.len().unwrap_or(0));
    }
    short_repr(v)
}

fn explain(root: &Bound<'_, PyAny>, what: &str, keys: &[String], msg: &str) -> FmError {
    let mut name = what.to_string();
    for k in keys {
        name = join(&name, k);
    }
    let given = at(root, keys).map_or_else(|| "(absent)".to_string(), |v| show(&v));
    // serde's words, in the user's terms.
    let msg = msg.split(" at line ").next().unwrap_or(msg);
    if let Some(rest) = msg.strip_prefix("unknown field `") {
        let (field, known) = rest.split_once('`').unwrap_or((rest, ""));
        let known = known
            .trim_start_matches(", expected one of ")
            .trim_start_matches(", expected ")
            .replace('`', "");
        let known = if known.contains("there are no fields") || known.is_empty() {
            "none".to_string()
        } else {
            known
        };
        // The path already ends at the unknown key.
        let name = if keys.last().map(String::as_str) == Some(field) {
            name.clone()
        } else {
            join(&name, field)
        };
        return FmError::invalid(
            name,
            "(given)",
            format!("is not a known field (known: {known})"),
        );
    }
    for (prefix, field) in [
        ("unknown kind `", Some("kind")),
        ("unknown variant `", None),
    ] {
        if let Some(rest) = msg.strip_prefix(prefix) {
            let (given, known) = rest.split_once('`').unwrap_or((rest, ""));
            let known = known
                .trim_start_matches(", expected one of ")
                .replace('`', "");
            let known = known.trim_start_matches(", expected ");
            let name = field.map_or_else(|| name.clone(), |f| join(&name, f));
            return FmError::invalid(
                name,
                format!("{given:?}"),
                format!("must be one of {known}"),
            );
        }
    }
    if msg.starts_with("missing field `kind`") {
        return FmError::invalid(
            join(&name, "kind"),
            "(absent)",
            "a table here needs a `kind`",
        );
    }
    if let Some(rest) = msg.strip_prefix("invalid type: ") {
        let expected = rest.split_once(", expected ").map_or("", |(_, e)| e);
        let mut reason = format!("must be {}", in_words(expected));
        match rule_at(root, what, keys) {
            // "an integer in [lo, hi]" says the type too.
            Some(rule @ Rule::Int { .. }) => reason = rule.describe(),
            Some(Rule::Any | Rule::OneOf { .. }) | None => {}
            Some(rule) => {
                reason.push_str("; ");
                reason.push_str(&rule.describe());
            }
        }
        return FmError::invalid(name, given, reason);
    }
    if let Some(rest) = msg.strip_prefix("invalid length ") {
        return FmError::invalid(name, given, format!("has the wrong length ({rest})"));
    }
    if let Some(rest) = msg.strip_prefix("invalid value: ") {
        let expected = rest.split_once(", expected ").map_or(rest, |(_, e)| e);
        let reason = match rule_at(root, what, keys) {
            // A negative integer for a count: its range says it all.
            Some(rule @ Rule::Int { .. }) => rule.describe(),
            _ => format!("must be {}", in_words(expected)),
        };
        return FmError::invalid(name, given, reason);
    }
    FmError::invalid(name, given, msg.to_string())
}

fn in_words(expected: &str) -> String {
    match expected {
        "f64" | "f32" => "a number".into(),
        "usize" | "u64" | "u32" => "a whole number >= 0".into(),
        "i64" | "i32" => "a whole number".into(),
        "a boolean" => "true or false".into(),
        "a sequence" => "a list".into(),
        "a string" => "a string".into(),
        e if e.starts_with("struct ")
            || e.starts_with("internally tagged")
            || e.starts_with("map") =>
        {
            "a table".into()
        }
        e if e.starts_with("an array of length ") => format!("a list of {}", &e[19..]),
        e => e.to_string(),
    }
}

/// The rule of the field at `keys`, found through the schema's catalogue
/// (the kind of a slot read from the value).
fn rule_at(root: &Bound<'_, PyAny>, what: &str, keys: &[String]) -> Option<Rule> {
    let mut path: Vec<String> = what
        .split('.')
        .filter(|s| !s.is_empty())
        .map(String::from)
        .collect();
    path.extend(keys.iter().cloned());
    let (slot, field) = match path.as_slice() {
        [f] => (String::new(), f.clone()),
        [s, f, ..] if !f.chars().all(|c| c.is_ascii_digit()) => (s.clone(), f.clone()),
        [f, ..] => (String::new(), f.clone()),
        [] => return None,
    };
    let slot_value = if what.is_empty() {
        at(root, std::slice::from_ref(&slot))
    } else if what == slot {
        Some(root.clone())
    } else {
        None
    };
    let kind = slot_value
        .and_then(|v| at(&v, &["kind".to_string()]))
        .and_then(|k| k.extract::<String>().ok())
        .unwrap_or_default();
    fm_core::sim::fields_of(&slot, &kind)
        .or_else(|| fm_core::sim::fields_of("", ""))
        .and_then(|fs| fs.iter().find(|f| f.name == field))
        .map(|f| f.rule)
}
