//! A Python frame (a dict in the native contract) read straight into grasp-core's
//! `FrameRecord` through a serde `Deserializer` over the Python object: no
//! `json.dumps`, no JSON text. It gives the object as `json.dumps` would write it
//! (and serde_json read that text back), so a dict reads as its JSON line reads:
//! dicts are maps (keys of `str`, `int`, `float`, `bool` or `None` as `json.dumps`
//! spells them), lists and tuples arrays, `bool`, `int`, `float`, `str`, `None`; an
//! object with `tolist` (a numpy array or scalar) is what `tolist()` gives; anything
//! else is the `TypeError` `json.dumps` raised (`set is not JSON serializable`). Two
//! things differ from the text, where the text had no field to name: a NaN or an
//! infinity is `null` for the record (`objects[0].box[2]: null (a NaN or missing
//! value?)`, where the text was "not valid JSON" at a column), and a nesting deeper
//! than serde_json's limit (128) or an integer out of a double's range is the line's
//! "not valid JSON" without a column.

use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use serde::de::{self, DeserializeSeed, Deserializer, MapAccess, SeqAccess, Visitor};
use std::fmt;

/// serde_json's nesting limit, which the text path had.
const MAX_DEPTH: usize = 128;

/// Why a Python object cannot be read: the `TypeError` of `json.dumps`, or what made
/// its JSON text invalid.
#[derive(Debug)]
pub enum PyDeError {
    /// Raised by Python (`json.dumps`'s `TypeError`, or a failing `tolist`).
    Py(PyErr),
    /// The JSON text would not have parsed.
    Json(String),
}

impl fmt::Display for PyDeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PyDeError::Py(e) => write!(f, "{e}"),
            PyDeError::Json(m) => f.write_str(m),
        }
    }
}

impl std::error::Error for PyDeError {}

impl de::Error for PyDeError {
    fn custom<T: fmt::Display>(msg: T) -> Self {
        PyDeError::Json(msg.to_string())
    }
}

impl From<PyErr> for PyDeError {
    fn from(e: PyErr) -> Self {
        PyDeError::Py(e)
    }
}

/// A Python object to read (module docs), `depth` levels down.
pub struct PyDe<'a, 'py> {
    obj: &'a Bound<'py, PyAny>,
    depth: usize,
}

impl<'a, 'py> PyDe<'a, 'py> {
    /// The top of a frame.
    pub fn new(obj: &'a Bound<'py, PyAny>) -> Self {
        PyDe { obj, depth: 0 }
    }
}

/// `json.dumps`'s error for an object it cannot write.
fn not_serializable(obj: &Bound<'_, PyAny>) -> PyDeError {
    let name = obj
        .get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "object".into());
    PyDeError::Py(PyTypeError::new_err(format!(
        "{name} is not JSON serializable"
    )))
}

/// An int as serde_json reads the digits `json.dumps` writes: `i64`/`u64`, else a
/// double (out of range: not valid JSON).
fn visit_int<'de, V: Visitor<'de>>(obj: &Bound<'_, PyAny>, v: V) -> Result<V::Value, PyDeError> {
    if let Ok(i) = obj.extract::<i64>() {
        return v.visit_i64(i);
    }
    if let Ok(u) = obj.extract::<u64>() {
        return v.visit_u64(u);
    }
    let digits = obj.str()?.to_string();
    match digits.parse::<f64>() {
        Ok(x) if x.is_finite() => v.visit_f64(x),
        _ => Err(PyDeError::Json("number out of range".into())),
    }
}

impl<'de> Deserializer<'de> for PyDe<'_, '_> {
    type Error = PyDeError;

    fn deserialize_any<V: Visitor<'de>>(self, v: V) -> Result<V::Value, PyDeError> {
        let o = self.obj;
        // `json.dumps`'s order of tests.
        if let Ok(s) = o.cast::<PyString>() {
            return v.visit_str(&s.to_cow()?);
        }
        if o.is_none() {
            return v.visit_unit();
        }
        if let Ok(b) = o.cast::<PyBool>() {
            return v.visit_bool(b.is_true());
        }
        if o.cast::<PyInt>().is_ok() {
            return visit_int(o, v);
        }
        if let Ok(x) = o.cast::<PyFloat>() {
            return v.visit_f64(x.value());
        }
        let depth = self.depth + 1;
        if depth > MAX_DEPTH {
            return Err(PyDeError::Json("recursion limit exceeded".into()));
        }
        if let Ok(l) = o.cast::<PyList>() {
            let items: Vec<Bound<'_, PyAny>> = l.iter().collect();
            return v.visit_seq(Items {
                items: items.iter(),
                depth,
            });
        }
        if let Ok(t) = o.cast::<PyTuple>() {
            let items: Vec<Bound<'_, PyAny>> = t.iter().collect();
            return v.visit_seq(Items {
                items: items.iter(),
                depth,
            });
        }
        if let Ok(d) = o.cast::<PyDict>() {
            let entries: Vec<(Bound<'_, PyAny>, Bound<'_, PyAny>)> = d.iter().collect();
            return v.visit_map(Entries {
                entries: entries.iter(),
                value: None,
                depth,
            });
        }
        if o.hasattr("tolist")? {
            let l = o.call_method0("tolist")?;
            return PyDe {
                obj: &l,
                depth: self.depth,
            }
            .deserialize_any(v);
        }
        Err(not_serializable(o))
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string
        bytes byte_buf option unit unit_struct newtype_struct seq tuple
        tuple_struct map struct enum identifier ignored_any
    }
}

/// A list's or a tuple's items.
struct Items<'a, 'py> {
    items: std::slice::Iter<'a, Bound<'py, PyAny>>,
    depth: usize,
}

impl<'de> SeqAccess<'de> for Items<'_, '_> {
    type Error = PyDeError;
    fn next_element_seed<T: DeserializeSeed<'de>>(
        &mut self,
        seed: T,
    ) -> Result<Option<T::Value>, PyDeError> {
        let Some(obj) = self.items.next() else {
            return Ok(None);
        };
        seed.deserialize(PyDe {
            obj,
            depth: self.depth,
        })
        .map(Some)
    }
}

/// A dict's entries, in its order.
struct Entries<'a, 'py> {
    entries: std::slice::Iter<'a, (Bound<'py, PyAny>, Bound<'py, PyAny>)>,
    value: Option<&'a Bound<'py, PyAny>>,
    depth: usize,
}

/// A dict key as `json.dumps` writes it.
fn key_text(k: &Bound<'_, PyAny>) -> Result<String, PyDeError> {
    if let Ok(s) = k.cast::<PyString>() {
        return Ok(s.to_cow()?.into_owned());
    }
    if k.is_none() {
        return Ok("null".into());
    }
    if let Ok(b) = k.cast::<PyBool>() {
        return Ok(if b.is_true() { "true" } else { "false" }.into());
    }
    if k.cast::<PyInt>().is_ok() {
        return Ok(k.str()?.to_string());
    }
    if let Ok(x) = k.cast::<PyFloat>() {
        let x = x.value();
        return Ok(if x.is_nan() {
            "NaN".into()
        } else if x.is_infinite() {
            if x > 0.0 { "Infinity" } else { "-Infinity" }.into()
        } else {
            k.repr()?.to_string()
        });
    }
    let name = k
        .get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "object".into());
    Err(PyDeError::Py(PyTypeError::new_err(format!(
        "keys must be str, int, float, bool or None, not {name}"
    ))))
}

impl<'de> MapAccess<'de> for Entries<'_, '_> {
    type Error = PyDeError;
    fn next_key_seed<K: DeserializeSeed<'de>>(
        &mut self,
        seed: K,
    ) -> Result<Option<K::Value>, PyDeError> {
        let Some((k, v)) = self.entries.next() else {
            return Ok(None);
        };
        self.value = Some(v);
        let key = key_text(k)?;
        seed.deserialize(de::value::StringDeserializer::<PyDeError>::new(key))
            .map(Some)
    }
    fn next_value_seed<V: DeserializeSeed<'de>>(&mut self, seed: V) -> Result<V::Value, PyDeError> {
        let obj = self
            .value
            .take()
            .ok_or_else(|| PyDeError::Json("a value asked for before its key".into()))?;
        seed.deserialize(PyDe {
            obj,
            depth: self.depth,
        })
    }
}
