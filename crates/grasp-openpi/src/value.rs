//! The plain value type of the wire: whatever msgpack can carry, plus numpy arrays.
//!
//! The openpi protocol sends msgpack maps whose leaves may be numpy arrays in the
//! msgpack-numpy form (see [`crate::codec`]). Decoding turns such array maps into
//! [`Value::NdArray`], so a policy never sees the marker maps.

use bytes::Bytes;

use crate::codec::CodecError;

/// One decoded msgpack value.
///
/// Maps keep their entries in wire order as a vector of pairs: msgpack allows any key
/// type and duplicate keys, and keeping the order makes re-encoding byte-exact.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// msgpack nil (Python `None`).
    Nil,
    /// msgpack bool.
    Bool(bool),
    /// A signed integer, or any unsigned one up to `i64::MAX`.
    Int(i64),
    /// An unsigned integer above `i64::MAX` (msgpack `uint 64` only).
    UInt(u64),
    /// msgpack float 32 or float 64 (always widened to f64).
    Float(f64),
    /// msgpack str (valid UTF-8).
    Str(String),
    /// msgpack bin (a cheap-to-clone, possibly shared slice of the received message).
    Bin(Bytes),
    /// msgpack array (Python list or tuple).
    Array(Vec<Value>),
    /// msgpack map, entries in wire order.
    Map(Vec<(Value, Value)>),
    /// A numpy array in msgpack-numpy form.
    NdArray(NdArray),
    /// msgpack ext (type code, payload); kept opaque.
    Ext(i8, Vec<u8>),
}

impl Value {
    /// Builds a map with string keys.
    pub fn map<K: Into<String>>(entries: impl IntoIterator<Item = (K, Value)>) -> Value {
        Value::Map(
            entries
                .into_iter()
                .map(|(k, v)| (Value::Str(k.into()), v))
                .collect(),
        )
    }

    /// The value under a key of a map, where the key is a str (or a bin with the same
    /// bytes: msgpack-numpy uses bin keys). `None` for a missing key or a non-map.
    pub fn get(&self, key: &str) -> Option<&Value> {
        match self {
            Value::Map(entries) => entries.iter().find(|(k, _)| k.key_is(key)).map(|(_, v)| v),
            _ => None,
        }
    }

    /// Sets `key` (a str key) in a map, replacing an existing entry. No effect on a
    /// non-map.
    pub fn insert(&mut self, key: &str, value: Value) {
        if let Value::Map(entries) = self {
            match entries.iter_mut().find(|(k, _)| k.key_is(key)) {
                Some(slot) => slot.1 = value,
                None => entries.push((Value::Str(key.to_owned()), value)),
            }
        }
    }

    /// Removes and returns the entry under `key` of a map.
    pub fn remove(&mut self, key: &str) -> Option<Value> {
        match self {
            Value::Map(entries) => {
                let i = entries.iter().position(|(k, _)| k.key_is(key))?;
                Some(entries.remove(i).1)
            }
            _ => None,
        }
    }

    /// True when this value is a str or bin key spelling `key`.
    pub fn key_is(&self, key: &str) -> bool {
        match self {
            Value::Str(s) => s == key,
            Value::Bin(b) => b.as_ref() == key.as_bytes(),
            _ => false,
        }
    }

    /// The string of a str value.
    pub fn as_str(&self) -> Option<&str> {
        match self {
            Value::Str(s) => Some(s),
            _ => None,
        }
    }

    /// The bool of a bool value.
    pub fn as_bool(&self) -> Option<bool> {
        match self {
            Value::Bool(b) => Some(*b),
            _ => None,
        }
    }

    /// Any number as f64 (integers converted).
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            Value::Float(f) => Some(*f),
            Value::Int(i) => Some(*i as f64),
            Value::UInt(u) => Some(*u as f64),
            _ => None,
        }
    }

    /// An integer that fits in i64.
    pub fn as_i64(&self) -> Option<i64> {
        match self {
            Value::Int(i) => Some(*i),
            _ => None,
        }
    }

    /// The items of an array value.
    pub fn as_array(&self) -> Option<&[Value]> {
        match self {
            Value::Array(a) => Some(a),
            _ => None,
        }
    }

    /// The entries of a map value.
    pub fn as_map(&self) -> Option<&[(Value, Value)]> {
        match self {
            Value::Map(m) => Some(m),
            _ => None,
        }
    }

    /// The array of an ndarray value.
    pub fn as_ndarray(&self) -> Option<&NdArray> {
        match self {
            Value::NdArray(a) => Some(a),
            _ => None,
        }
    }

    /// A short name of the variant, for error messages.
    pub fn kind(&self) -> &'static str {
        match self {
            Value::Nil => "nil",
            Value::Bool(_) => "bool",
            Value::Int(_) | Value::UInt(_) => "int",
            Value::Float(_) => "float",
            Value::Str(_) => "str",
            Value::Bin(_) => "bin",
            Value::Array(_) => "array",
            Value::Map(_) => "map",
            Value::NdArray(_) => "ndarray",
            Value::Ext(..) => "ext",
        }
    }
}

impl From<bool> for Value {
    fn from(v: bool) -> Self {
        Value::Bool(v)
    }
}
impl From<i64> for Value {
    fn from(v: i64) -> Self {
        Value::Int(v)
    }
}
impl From<u32> for Value {
    fn from(v: u32) -> Self {
        Value::Int(i64::from(v))
    }
}
impl From<f64> for Value {
    fn from(v: f64) -> Self {
        Value::Float(v)
    }
}
impl From<&str> for Value {
    fn from(v: &str) -> Self {
        Value::Str(v.to_owned())
    }
}
impl From<String> for Value {
    fn from(v: String) -> Self {
        Value::Str(v)
    }
}
impl From<NdArray> for Value {
    fn from(v: NdArray) -> Self {
        Value::NdArray(v)
    }
}
impl<T: Into<Value>> From<Option<T>> for Value {
    fn from(v: Option<T>) -> Self {
        v.map_or(Value::Nil, Into::into)
    }
}
impl From<Vec<Value>> for Value {
    fn from(v: Vec<Value>) -> Self {
        Value::Array(v)
    }
}

/// Element type of an [`NdArray`]: the numpy dtypes the wire handles.
///
/// Byte order is not part of the type: [`NdArray`] always stores little-endian data
/// (numpy's `<`), which is what x86 and ARM numpy send; big-endian input (`>f4`) is
/// byte-swapped on decode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DType {
    /// `|b1`
    Bool,
    /// `|u1`
    U8,
    /// `|i1`
    I8,
    /// `<u2`
    U16,
    /// `<i2`
    I16,
    /// `<u4`
    U32,
    /// `<i4`
    I32,
    /// `<u8`
    U64,
    /// `<i8`
    I64,
    /// `<f2` (kept as raw bits)
    F16,
    /// `<f4`
    F32,
    /// `<f8`
    F64,
}

impl DType {
    /// Bytes per element.
    pub fn itemsize(self) -> usize {
        match self {
            DType::Bool | DType::U8 | DType::I8 => 1,
            DType::U16 | DType::I16 | DType::F16 => 2,
            DType::U32 | DType::I32 | DType::F32 => 4,
            DType::U64 | DType::I64 | DType::F64 => 8,
        }
    }

    /// numpy's `dtype.str` for this type, little-endian: what msgpack-numpy writes.
    pub fn numpy_str(self) -> &'static str {
        match self {
            DType::Bool => "|b1",
            DType::U8 => "|u1",
            DType::I8 => "|i1",
            DType::U16 => "<u2",
            DType::I16 => "<i2",
            DType::U32 => "<u4",
            DType::I32 => "<i4",
            DType::U64 => "<u8",
            DType::I64 => "<i8",
            DType::F16 => "<f2",
            DType::F32 => "<f4",
            DType::F64 => "<f8",
        }
    }

    /// Parses a numpy dtype string: `<f4`, `|u1`, `>i8`, `=f8`, or without the order
    /// character (`f4`). Returns the type and whether the data is big-endian.
    pub fn parse_numpy(s: &str) -> Result<(DType, bool), CodecError> {
        let unsupported = || CodecError::UnsupportedDtype(s.to_owned());
        let (big, code) = match s.as_bytes().first() {
            Some(b'<') | Some(b'=') | Some(b'|') => (false, &s[1..]),
            Some(b'>') | Some(b'!') => (true, &s[1..]),
            Some(_) => (false, s),
            None => return Err(unsupported()),
        };
        let t = match code {
            "b1" | "?" => DType::Bool,
            "u1" | "B" => DType::U8,
            "i1" | "b" => DType::I8,
            "u2" => DType::U16,
            "i2" => DType::I16,
            "u4" => DType::U32,
            "i4" => DType::I32,
            "u8" => DType::U64,
            "i8" => DType::I64,
            "f2" => DType::F16,
            "f4" => DType::F32,
            "f8" => DType::F64,
            _ => return Err(unsupported()),
        };
        Ok((t, big && t.itemsize() > 1))
    }
}

/// Rust element types that map one-to-one to a [`DType`].
pub trait Element: Copy + Sized {
    /// The dtype of this element type.
    const DTYPE: DType;
    /// Appends the little-endian bytes of `self`.
    fn put_le(self, out: &mut Vec<u8>);
    /// Reads one element from exactly `itemsize` little-endian bytes.
    fn get_le(b: &[u8]) -> Self;
    /// Widens to f64 (for [`NdArray::to_f64_vec`]).
    fn to_f64(self) -> f64;
}

macro_rules! element {
    ($t:ty, $d:expr) => {
        impl Element for $t {
            const DTYPE: DType = $d;
            fn put_le(self, out: &mut Vec<u8>) {
                out.extend_from_slice(&self.to_le_bytes());
            }
            fn get_le(b: &[u8]) -> Self {
                let mut a = [0u8; std::mem::size_of::<$t>()];
                a.copy_from_slice(b);
                <$t>::from_le_bytes(a)
            }
            fn to_f64(self) -> f64 {
                self as f64
            }
        }
    };
}
element!(u8, DType::U8);
element!(i8, DType::I8);
element!(u16, DType::U16);
element!(i16, DType::I16);
element!(u32, DType::U32);
element!(i32, DType::I32);
element!(u64, DType::U64);
element!(i64, DType::I64);
element!(f32, DType::F32);
element!(f64, DType::F64);

/// `[2, 3]`, as numpy prints a shape's list (for messages).
pub fn shape_text(shape: &[usize]) -> String {
    let dims: Vec<String> = shape.iter().map(usize::to_string).collect();
    format!("[{}]", dims.join(", "))
}

/// A numpy array: dtype, shape and the raw little-endian bytes in C order.
///
/// The bytes are a [`Bytes`]: a decoded array shares the buffer of the message it
/// came in, so a 224x224x3 image is never copied on its way to the backend.
/// The invariant `data.len() == product(shape) * dtype.itemsize()` holds for every
/// value built through [`NdArray::new`] or decoded from the wire.
#[derive(Debug, Clone, PartialEq)]
pub struct NdArray {
    dtype: DType,
    shape: Vec<usize>,
    data: Bytes,
}

impl NdArray {
    /// Wraps raw little-endian C-order bytes; checks that their length fits the shape.
    pub fn new(
        dtype: DType,
        shape: Vec<usize>,
        data: impl Into<Bytes>,
    ) -> Result<NdArray, CodecError> {
        let data = data.into();
        let expected = shape
            .iter()
            .try_fold(dtype.itemsize(), |acc, &d| acc.checked_mul(d))
            .ok_or_else(|| {
                CodecError::BadNdArray(format!("shape {} overflows", shape_text(&shape)))
            })?;
        if expected != data.len() {
            return Err(CodecError::BadNdArray(format!(
                "shape {} of {} needs {expected} bytes, data has {}",
                shape_text(&shape),
                dtype.numpy_str(),
                data.len()
            )));
        }
        Ok(NdArray { dtype, shape, data })
    }

    /// Builds an array from typed elements (C order).
    pub fn from_slice<T: Element>(shape: Vec<usize>, values: &[T]) -> Result<NdArray, CodecError> {
        let mut data = Vec::with_capacity(values.len() * T::DTYPE.itemsize());
        for &v in values {
            v.put_le(&mut data);
        }
        NdArray::new(T::DTYPE, shape, data)
    }

    /// A `[rows, cols]` f32 array with every element `fill`.
    pub fn filled_f32(rows: usize, cols: usize, fill: f32) -> NdArray {
        let mut data = Vec::with_capacity(rows * cols * 4);
        for _ in 0..rows * cols {
            data.extend_from_slice(&fill.to_le_bytes());
        }
        NdArray {
            dtype: DType::F32,
            shape: vec![rows, cols],
            data: data.into(),
        }
    }

    /// The element type.
    pub fn dtype(&self) -> DType {
        self.dtype
    }

    /// The shape (empty for a 0-d array).
    pub fn shape(&self) -> &[usize] {
        &self.shape
    }

    /// The raw little-endian bytes, C order.
    pub fn data(&self) -> &[u8] {
        &self.data
    }

    /// The elements as `T` when the dtype is exactly `T`'s.
    pub fn to_vec<T: Element>(&self) -> Option<Vec<T>> {
        (self.dtype == T::DTYPE).then(|| {
            self.data
                .chunks_exact(T::DTYPE.itemsize())
                .map(T::get_le)
                .collect()
        })
    }

    /// The elements widened to f64, for any numeric dtype except f16 (`None` then).
    pub fn to_f64_vec(&self) -> Option<Vec<f64>> {
        fn conv<T: Element>(a: &NdArray) -> Vec<f64> {
            a.data
                .chunks_exact(T::DTYPE.itemsize())
                .map(|b| T::get_le(b).to_f64())
                .collect()
        }
        Some(match self.dtype {
            DType::Bool | DType::U8 => conv::<u8>(self),
            DType::I8 => conv::<i8>(self),
            DType::U16 => conv::<u16>(self),
            DType::I16 => conv::<i16>(self),
            DType::U32 => conv::<u32>(self),
            DType::I32 => conv::<i32>(self),
            DType::U64 => conv::<u64>(self),
            DType::I64 => conv::<i64>(self),
            DType::F32 => conv::<f32>(self),
            DType::F64 => conv::<f64>(self),
            DType::F16 => return None,
        })
    }

    /// The same values as an f32 array (f32 kept as is, other numeric types converted);
    /// `None` for f16.
    pub fn to_f32_array(&self) -> Option<NdArray> {
        if self.dtype == DType::F32 {
            return Some(self.clone());
        }
        let v: Vec<f32> = self.to_f64_vec()?.into_iter().map(|x| x as f32).collect();
        NdArray::from_slice(self.shape.clone(), &v).ok()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ndarray_checks_length() {
        assert!(NdArray::new(DType::F32, vec![2, 3], vec![0; 24]).is_ok());
        assert!(NdArray::new(DType::F32, vec![2, 3], vec![0; 23]).is_err());
        assert!(NdArray::new(DType::U8, vec![usize::MAX, 2], vec![]).is_err());
        let a = NdArray::from_slice(vec![3], &[1.5f32, -2.0, 3.25]).unwrap();
        assert_eq!(a.to_vec::<f32>().unwrap(), vec![1.5, -2.0, 3.25]);
        assert_eq!(a.to_vec::<f64>(), None);
        assert_eq!(a.to_f64_vec().unwrap(), vec![1.5, -2.0, 3.25]);
        let b = NdArray::from_slice(vec![2], &[7i64, -1]).unwrap();
        assert_eq!(
            b.to_f32_array().unwrap().to_vec::<f32>().unwrap(),
            vec![7.0, -1.0]
        );
    }

    #[test]
    fn dtype_strings() {
        for t in [
            DType::Bool,
            DType::U8,
            DType::I8,
            DType::U16,
            DType::I16,
            DType::U32,
            DType::I32,
            DType::U64,
            DType::I64,
            DType::F16,
            DType::F32,
            DType::F64,
        ] {
            assert_eq!(DType::parse_numpy(t.numpy_str()).unwrap(), (t, false));
        }
        assert_eq!(DType::parse_numpy(">f4").unwrap(), (DType::F32, true));
        assert_eq!(DType::parse_numpy(">u1").unwrap(), (DType::U8, false));
        assert_eq!(DType::parse_numpy("f8").unwrap(), (DType::F64, false));
        assert!(DType::parse_numpy("|O").is_err());
        assert!(DType::parse_numpy("<c8").is_err());
        assert!(DType::parse_numpy("").is_err());
    }

    #[test]
    fn map_helpers() {
        let mut m = Value::map([("a", Value::Int(1))]);
        m.insert("b", "x".into());
        m.insert("a", Value::Int(2));
        assert_eq!(m.get("a"), Some(&Value::Int(2)));
        assert_eq!(m.remove("b"), Some(Value::Str("x".into())));
        assert_eq!(m.get("b"), None);
        let bin = Value::Map(vec![(Value::Bin(Bytes::from_static(b"k")), Value::Nil)]);
        assert_eq!(bin.get("k"), Some(&Value::Nil));
    }
}
