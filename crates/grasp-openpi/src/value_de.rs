//! A serde [`Deserializer`] for a msgpack [`Value`]: a request's values read straight
//! into typed records (`grasp serve` reads the robot's frames into
//! `grasp_core::input::FrameRecord` this way), with no JSON text between.
//!
//! The value is given as the JSON data model has it: nil is unit (and `None` to an
//! option), integers are `i64` (`u64` above `i64::MAX`), floats `f64`, strings
//! borrowed, bin as bytes, arrays and maps in wire order (a key given twice is given
//! twice: a map-like target keeps the last). A one-dimensional numpy array is a
//! sequence of its numbers as `f64` (a box sent as `np.array`); any other numpy array
//! and an ext value are errors.

use crate::value::Value;
use serde::de::{
    self, DeserializeSeed, Deserializer, IntoDeserializer, MapAccess, SeqAccess, Visitor,
};
use std::fmt;

/// Why a [`Value`] could not be deserialized: a value of a kind the target does not
/// take, or one this deserializer cannot give (an ext value, a numpy array of more
/// than one dimension).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DeError(String);

impl fmt::Display for DeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for DeError {}

impl de::Error for DeError {
    fn custom<T: fmt::Display>(msg: T) -> Self {
        DeError(msg.to_string())
    }
}

impl<'de> Deserializer<'de> for &'de Value {
    type Error = DeError;

    fn deserialize_any<V: Visitor<'de>>(self, v: V) -> Result<V::Value, DeError> {
        match self {
            Value::Nil => v.visit_unit(),
            Value::Bool(b) => v.visit_bool(*b),
            Value::Int(i) => v.visit_i64(*i),
            Value::UInt(u) => v.visit_u64(*u),
            Value::Float(x) => v.visit_f64(*x),
            Value::Str(s) => v.visit_borrowed_str(s),
            Value::Bin(b) => v.visit_borrowed_bytes(b),
            Value::Array(a) => v.visit_seq(Items(a.iter())),
            Value::Map(m) => v.visit_map(Entries {
                entries: m.iter(),
                value: None,
            }),
            Value::NdArray(a) => match (a.shape().len(), a.to_f64_vec()) {
                (1, Some(x)) => v.visit_seq(Numbers(x.into_iter())),
                _ => Err(DeError(format!(
                    "a numpy array of dtype {} and shape {:?} is not a list of numbers",
                    a.dtype().numpy_str(),
                    a.shape()
                ))),
            },
            Value::Ext(code, _) => Err(DeError(format!("an ext value (type {code})"))),
        }
    }

    fn deserialize_option<V: Visitor<'de>>(self, v: V) -> Result<V::Value, DeError> {
        match self {
            Value::Nil => v.visit_none(),
            _ => v.visit_some(self),
        }
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string
        bytes byte_buf unit unit_struct newtype_struct seq tuple
        tuple_struct map struct enum identifier ignored_any
    }
}

/// An array's items.
struct Items<'de>(std::slice::Iter<'de, Value>);

impl<'de> SeqAccess<'de> for Items<'de> {
    type Error = DeError;
    fn next_element_seed<T: DeserializeSeed<'de>>(
        &mut self,
        seed: T,
    ) -> Result<Option<T::Value>, DeError> {
        self.0.next().map(|v| seed.deserialize(v)).transpose()
    }
    fn size_hint(&self) -> Option<usize> {
        Some(self.0.len())
    }
}

/// A numpy array's numbers.
struct Numbers(std::vec::IntoIter<f64>);

impl<'de> SeqAccess<'de> for Numbers {
    type Error = DeError;
    fn next_element_seed<T: DeserializeSeed<'de>>(
        &mut self,
        seed: T,
    ) -> Result<Option<T::Value>, DeError> {
        self.0
            .next()
            .map(|x| seed.deserialize(x.into_deserializer()))
            .transpose()
    }
    fn size_hint(&self) -> Option<usize> {
        Some(self.0.len())
    }
}

/// A map's entries, in wire order.
struct Entries<'de> {
    entries: std::slice::Iter<'de, (Value, Value)>,
    value: Option<&'de Value>,
}

impl<'de> MapAccess<'de> for Entries<'de> {
    type Error = DeError;
    fn next_key_seed<K: DeserializeSeed<'de>>(
        &mut self,
        seed: K,
    ) -> Result<Option<K::Value>, DeError> {
        let Some((k, v)) = self.entries.next() else {
            return Ok(None);
        };
        self.value = Some(v);
        seed.deserialize(k).map(Some)
    }
    fn next_value_seed<V: DeserializeSeed<'de>>(&mut self, seed: V) -> Result<V::Value, DeError> {
        let v = self
            .value
            .take()
            .ok_or_else(|| DeError("a map value asked for before its key".into()))?;
        seed.deserialize(v)
    }
    fn size_hint(&self) -> Option<usize> {
        Some(self.entries.len())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::value::{DType, NdArray};
    use serde::Deserialize;

    /// A value read into serde_json's `Value` is the JSON the value means: numbers,
    /// strings, arrays, maps (the last of a key twice), numpy vectors as numbers.
    #[test]
    fn reads_the_json_data_model() {
        let v = Value::map([
            ("n", Value::Nil),
            ("b", Value::Bool(true)),
            ("i", Value::Int(-3)),
            ("u", Value::UInt(u64::MAX)),
            ("x", Value::Float(0.25)),
            ("s", Value::from("cup")),
            ("a", Value::Array(vec![Value::Int(1), Value::Float(2.5)])),
            (
                "box",
                Value::NdArray(NdArray::from_slice(vec![4], &[1i32, 2, 3, 4]).unwrap()),
            ),
            ("s", Value::from("plate")),
        ]);
        let j = serde_json::Value::deserialize(&v).unwrap();
        assert_eq!(
            j,
            serde_json::json!({"n": null, "b": true, "i": -3, "u": u64::MAX, "x": 0.25,
                "s": "plate", "a": [1, 2.5], "box": [1.0, 2.0, 3.0, 4.0]})
        );
        let img = Value::NdArray(NdArray::new(DType::U8, vec![1, 1, 3], vec![0u8; 3]).unwrap());
        let e = serde_json::Value::deserialize(&img).unwrap_err();
        assert!(e.to_string().contains("shape [1, 1, 3]"), "{e}");
        assert!(Option::<u8>::deserialize(&Value::Nil).unwrap().is_none());
    }
}
