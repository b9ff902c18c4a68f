//! msgpack with openpi's msgpack-numpy arrays, both directions.
//!
//! The openpi policy-server wire (openpi `packages/openpi-client/.../msgpack_numpy.py`)
//! is plain msgpack in which every numpy array travels as a 4-entry map
//!
//! ```text
//! { b"__ndarray__": True, b"data": <bin: raw bytes, C order>, b"dtype": "<f4", b"shape": [..] }
//! ```
//!
//! The keys of that inner map are msgpack **bin** (`0xc4`), not str: Python's unpacker
//! runs with `raw=False`, so only a bin key compares equal to `b"__ndarray__"` and a map
//! with str keys would reach numpy code as a plain dict. [`encode`] therefore writes bin
//! keys; [`decode`] accepts bin keys and, leniently, str keys too (other ports of the
//! protocol differ there). `dtype` is written as a str. numpy scalars
//! (`{b"__npgeneric__": True, b"data": item, b"dtype": ..}`) decode to their plain item.
//!
//! Integers are written in the smallest form, unsigned forms for non-negative values,
//! as Python's `msgpack` does, floats as float 64 and str/bin in the smallest length
//! form, so a decoded Python message re-encodes to the same bytes.
//!
//! No pickle exists on this wire and none is ever used: object, void and complex
//! dtypes are refused ([`CodecError::UnsupportedDtype`]), as msgpack-numpy does.
//!
//! Why hand-written rather than `rmpv` / `rmp`: measured against an `rmpv` port of
//! this module (`read_value_ref` then conversion, array data still zero-copy with
//! `Bytes::slice_ref`; `write_value_ref` from a borrowed tree), interleaved in one
//! release process, rmpv decoded the benchmark observation (224x224x3 u8 + state)
//! 1.5x slower (1.48 us against 0.98 us) and encoded a reply 2.5x slower (0.50 us
//! against 0.20 us), because every message is built twice, as rmpv's tree and as
//! [`Value`]; rmp's marker writers alone still encoded a reply 1.6x slower. rmpv also
//! reads the reserved byte `0xc1` as nil instead of refusing it, and its errors carry
//! no byte offset. The msgpack-numpy layer, [`Value`] and zero-copy slicing would
//! stay ours either way.

use bytes::{Bytes, BytesMut};

use crate::value::{DType, NdArray, Value};

/// Why a message could not be decoded or encoded.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CodecError {
    /// The input ended inside a value.
    #[error("msgpack: input ends inside a value at byte {0}")]
    Truncated(usize),
    /// Bytes remain after the first complete value.
    #[error("msgpack: {0} trailing bytes after the value")]
    TrailingBytes(usize),
    /// A byte that starts no msgpack value (`0xc1`).
    #[error("msgpack: invalid marker byte 0x{marker:02x} at byte {offset}")]
    InvalidMarker {
        /// The byte.
        marker: u8,
        /// Where it is.
        offset: usize,
    },
    /// A str that is not UTF-8.
    #[error("msgpack: str at byte {0} is not valid UTF-8")]
    InvalidUtf8(usize),
    /// Nesting deeper than the decoder's limit.
    #[error("msgpack: nesting deeper than {0} levels")]
    TooDeep(usize),
    /// A value too long for msgpack (over 2^32 - 1 bytes or items).
    #[error("msgpack: a value of {0} bytes or items is too long to encode")]
    TooLong(usize),
    /// A `__ndarray__` map that does not describe a valid array.
    #[error("msgpack-numpy: bad array: {0}")]
    BadNdArray(String),
    /// A numpy dtype the wire does not handle (object, void, complex, strings...).
    #[error("msgpack-numpy: unsupported dtype {0:?}")]
    UnsupportedDtype(String),
}

/// Maximum nesting of arrays and maps: deeper input is refused
/// ([`CodecError::TooDeep`]) before it can exhaust the stack.
const MAX_DEPTH: usize = 64;

/// Decodes one msgpack value that must span the whole input (bin values are
/// copied out of `bytes`).
pub fn decode(bytes: &[u8]) -> Result<Value, CodecError> {
    run_decoder(bytes, None)
}

/// Decodes a received message without copying: bin values and array data are
/// slices sharing `bytes`' buffer.
pub fn decode_bytes(bytes: &Bytes) -> Result<Value, CodecError> {
    run_decoder(bytes, Some(bytes))
}

fn run_decoder(bytes: &[u8], shared: Option<&Bytes>) -> Result<Value, CodecError> {
    let mut d = Decoder {
        buf: bytes,
        shared,
        pos: 0,
    };
    let v = d.value(0)?;
    if d.pos != bytes.len() {
        return Err(CodecError::TrailingBytes(bytes.len() - d.pos));
    }
    Ok(v)
}

/// A buffer the encoder appends to: `Vec<u8>`, or `BytesMut` (which lets a caller
/// reuse one allocation across messages).
pub trait EncodeBuf {
    /// Appends bytes.
    fn put(&mut self, bytes: &[u8]);
    /// Appends one byte.
    fn push(&mut self, byte: u8) {
        self.put(&[byte]);
    }
    /// Reserves room for `n` more bytes.
    fn reserve(&mut self, n: usize);
}

impl EncodeBuf for Vec<u8> {
    fn put(&mut self, bytes: &[u8]) {
        self.extend_from_slice(bytes);
    }
    fn push(&mut self, byte: u8) {
        Vec::push(self, byte);
    }
    fn reserve(&mut self, n: usize) {
        Vec::reserve(self, n);
    }
}

impl EncodeBuf for BytesMut {
    fn put(&mut self, bytes: &[u8]) {
        self.extend_from_slice(bytes);
    }
    fn reserve(&mut self, n: usize) {
        BytesMut::reserve(self, n);
    }
}

/// Encodes a value.
pub fn encode(value: &Value) -> Result<Vec<u8>, CodecError> {
    let mut out = Vec::new();
    encode_into(value, &mut out)?;
    Ok(out)
}

/// Encodes a value, appending to `out` (reserving the whole size first).
pub fn encode_into<O: EncodeBuf>(value: &Value, out: &mut O) -> Result<(), CodecError> {
    out.reserve(size_hint(value));
    put_value(value, out)
}

fn put_value<O: EncodeBuf>(value: &Value, out: &mut O) -> Result<(), CodecError> {
    match value {
        Value::Nil => out.push(0xc0),
        Value::Bool(b) => out.push(if *b { 0xc3 } else { 0xc2 }),
        Value::Int(i) => put_int(*i, out),
        Value::UInt(u) => put_uint(*u, out),
        Value::Float(f) => {
            out.push(0xcb);
            out.put(&f.to_be_bytes());
        }
        Value::Str(s) => put_str(s, out)?,
        Value::Bin(b) => put_bin(b, out)?,
        Value::Array(items) => {
            put_len(items.len(), 0x90, 0xdc, 0xdd, out)?;
            for v in items {
                put_value(v, out)?;
            }
        }
        Value::Map(entries) => {
            put_len(entries.len(), 0x80, 0xde, 0xdf, out)?;
            for (k, v) in entries {
                put_value(k, out)?;
                put_value(v, out)?;
            }
        }
        Value::NdArray(a) => put_ndarray(a, out)?,
        Value::Ext(t, data) => put_ext(*t, data, out)?,
    }
    Ok(())
}

fn size_hint(v: &Value) -> usize {
    match v {
        Value::Str(s) => s.len() + 5,
        Value::Bin(b) => b.len() + 5,
        Value::Array(a) => 5 + a.iter().map(size_hint).sum::<usize>(),
        Value::Map(m) => {
            5 + m
                .iter()
                .map(|(k, v)| size_hint(k) + size_hint(v))
                .sum::<usize>()
        }
        Value::NdArray(a) => a.data().len() + 48 + 9 * a.shape().len(),
        Value::Ext(_, d) => d.len() + 6,
        _ => 9,
    }
}

fn put_uint<O: EncodeBuf>(u: u64, out: &mut O) {
    if u < 0x80 {
        out.push(u as u8);
    } else if u <= 0xff {
        out.put(&[0xcc, u as u8]);
    } else if u <= 0xffff {
        out.push(0xcd);
        out.put(&(u as u16).to_be_bytes());
    } else if u <= 0xffff_ffff {
        out.push(0xce);
        out.put(&(u as u32).to_be_bytes());
    } else {
        out.push(0xcf);
        out.put(&u.to_be_bytes());
    }
}

fn put_int<O: EncodeBuf>(i: i64, out: &mut O) {
    if i >= 0 {
        put_uint(i as u64, out);
    } else if i >= -32 {
        out.push(i as i8 as u8);
    } else if i >= i64::from(i8::MIN) {
        out.put(&[0xd0, i as i8 as u8]);
    } else if i >= i64::from(i16::MIN) {
        out.push(0xd1);
        out.put(&(i as i16).to_be_bytes());
    } else if i >= i64::from(i32::MIN) {
        out.push(0xd2);
        out.put(&(i as i32).to_be_bytes());
    } else {
        out.push(0xd3);
        out.put(&i.to_be_bytes());
    }
}

/// Writes a length header: fix form (`fix | n` below 16), 16-bit or 32-bit form.
fn put_len<O: EncodeBuf>(
    n: usize,
    fix: u8,
    m16: u8,
    m32: u8,
    out: &mut O,
) -> Result<(), CodecError> {
    if n < 16 {
        out.push(fix | n as u8);
    } else if n <= 0xffff {
        out.push(m16);
        out.put(&(n as u16).to_be_bytes());
    } else if n <= 0xffff_ffff {
        out.push(m32);
        out.put(&(n as u32).to_be_bytes());
    } else {
        return Err(CodecError::TooLong(n));
    }
    Ok(())
}

fn put_str<O: EncodeBuf>(s: &str, out: &mut O) -> Result<(), CodecError> {
    let n = s.len();
    if n < 32 {
        out.push(0xa0 | n as u8);
    } else if n <= 0xff {
        out.put(&[0xd9, n as u8]);
    } else if n <= 0xffff {
        out.push(0xda);
        out.put(&(n as u16).to_be_bytes());
    } else if n <= 0xffff_ffff {
        out.push(0xdb);
        out.put(&(n as u32).to_be_bytes());
    } else {
        return Err(CodecError::TooLong(n));
    }
    out.put(s.as_bytes());
    Ok(())
}

fn put_bin<O: EncodeBuf>(b: &[u8], out: &mut O) -> Result<(), CodecError> {
    let n = b.len();
    if n <= 0xff {
        out.put(&[0xc4, n as u8]);
    } else if n <= 0xffff {
        out.push(0xc5);
        out.put(&(n as u16).to_be_bytes());
    } else if n <= 0xffff_ffff {
        out.push(0xc6);
        out.put(&(n as u32).to_be_bytes());
    } else {
        return Err(CodecError::TooLong(n));
    }
    out.put(b);
    Ok(())
}

fn put_ext<O: EncodeBuf>(t: i8, data: &[u8], out: &mut O) -> Result<(), CodecError> {
    let n = data.len();
    match n {
        1 => out.push(0xd4),
        2 => out.push(0xd5),
        4 => out.push(0xd6),
        8 => out.push(0xd7),
        16 => out.push(0xd8),
        _ if n <= 0xff => out.put(&[0xc7, n as u8]),
        _ if n <= 0xffff => {
            out.push(0xc8);
            out.put(&(n as u16).to_be_bytes());
        }
        _ if n <= 0xffff_ffff => {
            out.push(0xc9);
            out.put(&(n as u32).to_be_bytes());
        }
        _ => return Err(CodecError::TooLong(n)),
    }
    out.push(t as u8);
    out.put(data);
    Ok(())
}

/// The msgpack-numpy form: a map of 4 with bin keys, in the order Python writes them.
fn put_ndarray<O: EncodeBuf>(a: &NdArray, out: &mut O) -> Result<(), CodecError> {
    out.push(0x84);
    put_bin(b"__ndarray__", out)?;
    out.push(0xc3);
    put_bin(b"data", out)?;
    put_bin(a.data(), out)?;
    put_bin(b"dtype", out)?;
    put_str(a.dtype().numpy_str(), out)?;
    put_bin(b"shape", out)?;
    put_len(a.shape().len(), 0x90, 0xdc, 0xdd, out)?;
    for &d in a.shape() {
        put_uint(d as u64, out);
    }
    Ok(())
}

struct Decoder<'a> {
    buf: &'a [u8],
    /// The same bytes as a shared buffer, for zero-copy bin values.
    shared: Option<&'a Bytes>,
    pos: usize,
}

impl<'a> Decoder<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], CodecError> {
        if self.buf.len() - self.pos < n {
            return Err(CodecError::Truncated(self.pos));
        }
        let s = &self.buf[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    fn byte(&mut self) -> Result<u8, CodecError> {
        Ok(self.take(1)?[0])
    }

    fn be<const N: usize>(&mut self) -> Result<[u8; N], CodecError> {
        let mut a = [0u8; N];
        a.copy_from_slice(self.take(N)?);
        Ok(a)
    }

    fn len8(&mut self) -> Result<usize, CodecError> {
        Ok(usize::from(self.byte()?))
    }
    fn len16(&mut self) -> Result<usize, CodecError> {
        Ok(usize::from(u16::from_be_bytes(self.be()?)))
    }
    fn len32(&mut self) -> Result<usize, CodecError> {
        Ok(u32::from_be_bytes(self.be()?) as usize)
    }

    /// Every item takes at least one byte: a declared count beyond the remaining input
    /// is truncated input, and checking it first keeps a hostile header from making us
    /// reserve gigabytes.
    fn check_count(&self, n: usize) -> Result<(), CodecError> {
        if n > self.buf.len() - self.pos {
            Err(CodecError::Truncated(self.pos))
        } else {
            Ok(())
        }
    }

    fn str(&mut self, n: usize) -> Result<Value, CodecError> {
        let at = self.pos;
        let b = self.take(n)?;
        std::str::from_utf8(b)
            .map(|s| Value::Str(s.to_owned()))
            .map_err(|_| CodecError::InvalidUtf8(at))
    }

    fn ext(&mut self, n: usize) -> Result<Value, CodecError> {
        let t = self.byte()? as i8;
        Ok(Value::Ext(t, self.take(n)?.to_vec()))
    }

    fn value(&mut self, depth: usize) -> Result<Value, CodecError> {
        let at = self.pos;
        let m = self.byte()?;
        Ok(match m {
            0x00..=0x7f => Value::Int(i64::from(m)),
            0x80..=0x8f => self.map(usize::from(m & 0x0f), depth)?,
            0x90..=0x9f => self.array(usize::from(m & 0x0f), depth)?,
            0xa0..=0xbf => self.str(usize::from(m & 0x1f))?,
            0xc0 => Value::Nil,
            0xc1 => {
                return Err(CodecError::InvalidMarker {
                    marker: m,
                    offset: at,
                })
            }
            0xc2 => Value::Bool(false),
            0xc3 => Value::Bool(true),
            0xc4..=0xc6 => {
                let n = match m {
                    0xc4 => self.len8()?,
                    0xc5 => self.len16()?,
                    _ => self.len32()?,
                };
                let start = self.pos;
                let b = self.take(n)?;
                Value::Bin(match self.shared {
                    Some(src) => src.slice(start..start + n),
                    None => Bytes::copy_from_slice(b),
                })
            }
            0xc7 => {
                let n = self.len8()?;
                self.ext(n)?
            }
            0xc8 => {
                let n = self.len16()?;
                self.ext(n)?
            }
            0xc9 => {
                let n = self.len32()?;
                self.ext(n)?
            }
            0xca => Value::Float(f64::from(f32::from_be_bytes(self.be()?))),
            0xcb => Value::Float(f64::from_be_bytes(self.be()?)),
            0xcc => Value::Int(i64::from(self.byte()?)),
            0xcd => Value::Int(i64::from(u16::from_be_bytes(self.be()?))),
            0xce => Value::Int(i64::from(u32::from_be_bytes(self.be()?))),
            0xcf => {
                let u = u64::from_be_bytes(self.be()?);
                i64::try_from(u).map_or(Value::UInt(u), Value::Int)
            }
            0xd0 => Value::Int(i64::from(self.byte()? as i8)),
            0xd1 => Value::Int(i64::from(i16::from_be_bytes(self.be()?))),
            0xd2 => Value::Int(i64::from(i32::from_be_bytes(self.be()?))),
            0xd3 => Value::Int(i64::from_be_bytes(self.be()?)),
            0xd4 => self.ext(1)?,
            0xd5 => self.ext(2)?,
            0xd6 => self.ext(4)?,
            0xd7 => self.ext(8)?,
            0xd8 => self.ext(16)?,
            0xd9 => {
                let n = self.len8()?;
                self.str(n)?
            }
            0xda => {
                let n = self.len16()?;
                self.str(n)?
            }
            0xdb => {
                let n = self.len32()?;
                self.str(n)?
            }
            0xdc => {
                let n = self.len16()?;
                self.array(n, depth)?
            }
            0xdd => {
                let n = self.len32()?;
                self.array(n, depth)?
            }
            0xde => {
                let n = self.len16()?;
                self.map(n, depth)?
            }
            0xdf => {
                let n = self.len32()?;
                self.map(n, depth)?
            }
            0xe0..=0xff => Value::Int(i64::from(m as i8)),
        })
    }

    fn array(&mut self, n: usize, depth: usize) -> Result<Value, CodecError> {
        if depth >= MAX_DEPTH {
            return Err(CodecError::TooDeep(MAX_DEPTH));
        }
        self.check_count(n)?;
        let mut items = Vec::with_capacity(n);
        for _ in 0..n {
            items.push(self.value(depth + 1)?);
        }
        Ok(Value::Array(items))
    }

    fn map(&mut self, n: usize, depth: usize) -> Result<Value, CodecError> {
        if depth >= MAX_DEPTH {
            return Err(CodecError::TooDeep(MAX_DEPTH));
        }
        self.check_count(n.saturating_mul(2))?;
        let mut entries = Vec::with_capacity(n);
        for _ in 0..n {
            let k = self.value(depth + 1)?;
            let v = self.value(depth + 1)?;
            entries.push((k, v));
        }
        // msgpack-numpy's object_hook: a map holding the marker key is an array.
        if entries.iter().any(|(k, _)| k.key_is("__ndarray__")) {
            // Encoded, an array writes its shape as a list one level down (even one
            // that came as a bare integer): that level must be allowed too, or the
            // array would decode here and not once re-encoded.
            if depth + 1 >= MAX_DEPTH {
                return Err(CodecError::TooDeep(MAX_DEPTH));
            }
            return ndarray_from_entries(entries).map(Value::NdArray);
        }
        if entries.iter().any(|(k, _)| k.key_is("__npgeneric__")) {
            return entries
                .into_iter()
                .find(|(k, _)| k.key_is("data"))
                .map(|(_, v)| v)
                .ok_or_else(|| CodecError::BadNdArray("numpy scalar without data".into()));
        }
        Ok(Value::Map(entries))
    }
}

fn ndarray_from_entries(entries: Vec<(Value, Value)>) -> Result<NdArray, CodecError> {
    let (mut data, mut dtype, mut shape) = (None, None, None);
    for (k, v) in entries {
        if k.key_is("data") {
            data = Some(v);
        } else if k.key_is("dtype") {
            dtype = Some(v);
        } else if k.key_is("shape") {
            shape = Some(v);
        }
    }
    let bad = |m: &str| CodecError::BadNdArray(m.to_owned());
    let data = match data.ok_or_else(|| bad("no data"))? {
        Value::Bin(b) => b,
        other => return Err(bad(&format!("data is {}, not bin", other.kind()))),
    };
    let dtype_s = match dtype.ok_or_else(|| bad("no dtype"))? {
        Value::Str(s) => s,
        Value::Bin(b) => String::from_utf8(b.to_vec()).map_err(|_| bad("dtype is not UTF-8"))?,
        other => return Err(bad(&format!("dtype is {}, not str", other.kind()))),
    };
    let (dt, big_endian) = DType::parse_numpy(&dtype_s)?;
    let dim = |v: &Value| match v {
        Value::Int(i) if *i >= 0 => usize::try_from(*i).map_err(|_| bad("shape too large")),
        _ => Err(bad("shape entries must be non-negative integers")),
    };
    let shape = match shape.ok_or_else(|| bad("no shape"))? {
        Value::Array(items) => items.iter().map(dim).collect::<Result<Vec<_>, _>>()?,
        v @ Value::Int(_) => vec![dim(&v)?],
        other => return Err(bad(&format!("shape is {}, not array", other.kind()))),
    };
    if big_endian {
        let mut swapped = data.to_vec();
        for c in swapped.chunks_exact_mut(dt.itemsize()) {
            c.reverse();
        }
        return NdArray::new(dt, shape, swapped);
    }
    NdArray::new(dt, shape, data)
}

#[cfg(test)]
mod tests {
    //! Byte strings below were produced with Python 3.11, msgpack 1.2.4, numpy 1.26.4 and
    //! openpi-client 0.1.2 (`from openpi_client import msgpack_numpy`), as
    //! `msgpack_numpy.packb(obj).hex()` for the `obj` given in each test.
    use super::*;

    fn unhex(s: &str) -> Vec<u8> {
        let s: String = s.split_whitespace().collect();
        (0..s.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
            .collect()
    }

    /// `{'observation/state': np.array([0.5, -1.0], np.float32), 'prompt': 'pick'}`.
    const STATE_PROMPT: &str =
        "82b16f62736572766174696f6e2f737461746584c40b5f5f6e6461727261795f5fc3c40464617461c4080000\
        003f000080bfc4056474797065a33c6634c40573686170659102a670726f6d7074a47069636b";

    #[test]
    fn decodes_python_observation() {
        let b = unhex(STATE_PROMPT);
        let v = decode(&b).unwrap();
        let state = v.get("observation/state").unwrap().as_ndarray().unwrap();
        assert_eq!(state.dtype(), DType::F32);
        assert_eq!(state.shape(), &[2]);
        assert_eq!(state.to_vec::<f32>().unwrap(), vec![0.5, -1.0]);
        assert_eq!(v.get("prompt").unwrap().as_str(), Some("pick"));
        assert_eq!(
            encode(&v).unwrap(),
            b,
            "re-encoding must give Python's bytes"
        );
    }

    /// `{'img': np.arange(12, dtype=np.uint8).reshape(2, 2, 3), 'i': np.array([[1, -2]], np.int32),
    ///   'l': np.array([3], np.int64), 'd': np.array([0.25], np.float64), 'b': np.array([True, False])}`
    const DTYPES: &str =
        "85a3696d6784c40b5f5f6e6461727261795f5fc3c40464617461c40c000102030405060708090a0bc4056474\
        797065a37c7531c405736861706593020203a16984c40b5f5f6e6461727261795f5fc3c40464617461c40801\
        000000feffffffc4056474797065a33c6934c4057368617065920102a16c84c40b5f5f6e6461727261795f5f\
        c3c40464617461c4080300000000000000c4056474797065a33c6938c40573686170659101a16484c40b5f5f\
        6e6461727261795f5fc3c40464617461c408000000000000d03fc4056474797065a33c6638c4057368617065\
        9101a16284c40b5f5f6e6461727261795f5fc3c40464617461c4020100c4056474797065a37c6231c4057368\
        6170659102";

    #[test]
    fn decodes_python_dtypes() {
        let b = unhex(DTYPES);
        let v = decode(&b).unwrap();
        let img = v.get("img").unwrap().as_ndarray().unwrap();
        assert_eq!((img.dtype(), img.shape()), (DType::U8, &[2usize, 2, 3][..]));
        assert_eq!(img.data(), (0u8..12).collect::<Vec<_>>().as_slice());
        let i = v.get("i").unwrap().as_ndarray().unwrap();
        assert_eq!(i.shape(), &[1, 2]);
        assert_eq!(i.to_vec::<i32>().unwrap(), vec![1, -2]);
        let l = v.get("l").unwrap().as_ndarray().unwrap();
        assert_eq!(l.to_vec::<i64>().unwrap(), vec![3]);
        let d = v.get("d").unwrap().as_ndarray().unwrap();
        assert_eq!(d.to_vec::<f64>().unwrap(), vec![0.25]);
        let bo = v.get("b").unwrap().as_ndarray().unwrap();
        assert_eq!((bo.dtype(), bo.data()), (DType::Bool, &[1u8, 0][..]));
        assert_eq!(encode(&v).unwrap(), b);
    }

    /// `{'n': None, 't': True, 'f': False, 'ints': [0, 127, 128, 255, 256, 65536, 2**32, -1,
    ///   -32, -33, -129, -32769, -2**31 - 1, 2**64 - 1], 'x': 1.5, 's': 'é' * 20,
    ///   'bin': b'\x00\x01', 'nested': {'a': [{'b': ()}]}, 'g': np.float32(2.5), 5: 'int key'}`
    /// packed with `strict_types=False` defaults (tuple -> array).
    const SCALARS: &str =
        "8aa16ec0a174c3a166c2a4696e74739e007fcc80ccffcd0100ce00010000cf0000000100000000ffe0d0dfd1\
        ff7fd2ffff7fffd3ffffffff7fffffffcfffffffffffffffffa178cb3ff8000000000000a173d928c3a9c3a9\
        c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9a362696ec4020001\
        a66e657374656481a1619181a16290a16783c40d5f5f6e7067656e657269635f5fc3c40464617461cb400400\
        0000000000c4056474797065a33c663405a7696e74206b6579";

    #[test]
    fn decodes_python_scalars() {
        let b = unhex(SCALARS);
        let v = decode(&b).unwrap();
        assert_eq!(v.get("n"), Some(&Value::Nil));
        assert_eq!(v.get("t"), Some(&Value::Bool(true)));
        assert_eq!(v.get("f"), Some(&Value::Bool(false)));
        let ints: Vec<Value> = [
            0i64,
            127,
            128,
            255,
            256,
            65536,
            1 << 32,
            -1,
            -32,
            -33,
            -129,
            -32769,
            -(1 << 31) - 1,
        ]
        .into_iter()
        .map(Value::Int)
        .chain([Value::UInt(u64::MAX)])
        .collect();
        assert_eq!(v.get("ints").unwrap().as_array().unwrap(), ints.as_slice());
        assert_eq!(v.get("x"), Some(&Value::Float(1.5)));
        assert_eq!(v.get("s").unwrap().as_str().unwrap(), "é".repeat(20));
        assert_eq!(v.get("bin"), Some(&Value::Bin(Bytes::from_static(&[0, 1]))));
        let inner = v
            .get("nested")
            .unwrap()
            .get("a")
            .unwrap()
            .as_array()
            .unwrap();
        assert_eq!(inner[0].get("b"), Some(&Value::Array(vec![])));
        // numpy scalars decode to their item (np.float32(2.5).item() == 2.5).
        assert_eq!(v.get("g"), Some(&Value::Float(2.5)));
        let m = v.as_map().unwrap();
        assert_eq!(m[9], (Value::Int(5), Value::Str("int key".into())));
    }

    #[test]
    fn rejects_bad_input() {
        assert!(matches!(decode(&[]), Err(CodecError::Truncated(0))));
        assert!(matches!(
            decode(&[0xc1]),
            Err(CodecError::InvalidMarker { .. })
        ));
        assert!(matches!(
            decode(&[0xc0, 0xc0]),
            Err(CodecError::TrailingBytes(1))
        ));
        // A str8 declaring 5 bytes with 2 present.
        assert!(matches!(
            decode(&[0xd9, 5, b'a', b'b']),
            Err(CodecError::Truncated(_))
        ));
        // An array32 claiming 4 billion items must fail fast, not allocate.
        assert!(matches!(
            decode(&[0xdd, 0xff, 0xff, 0xff, 0xff]),
            Err(CodecError::Truncated(_))
        ));
        assert!(matches!(
            decode(&[0xa2, 0xff, 0xfe]),
            Err(CodecError::InvalidUtf8(1))
        ));
        let deep: Vec<u8> = std::iter::repeat_n(0x91, 100).chain([0xc0]).collect();
        assert!(matches!(decode(&deep), Err(CodecError::TooDeep(64))));
        // JSON is not msgpack: '{' (0x7b) is a fixint, then trailing bytes.
        assert!(decode(b"{\"a\": 1}").is_err());
    }

    #[test]
    fn rejects_bad_arrays() {
        let arr = |data: Value, dtype: &str, shape: Value| {
            let v = Value::Map(vec![
                (
                    Value::Bin(Bytes::from_static(b"__ndarray__")),
                    Value::Bool(true),
                ),
                (Value::Bin(Bytes::from_static(b"data")), data),
                (
                    Value::Bin(Bytes::from_static(b"dtype")),
                    Value::Str(dtype.into()),
                ),
                (Value::Bin(Bytes::from_static(b"shape")), shape),
            ]);
            decode(&encode(&v).unwrap())
        };
        let shape = |d: &[i64]| Value::Array(d.iter().map(|&x| Value::Int(x)).collect());
        assert!(arr(Value::Bin(vec![0; 8].into()), "<f4", shape(&[2])).is_ok());
        assert!(matches!(
            arr(Value::Bin(vec![0; 7].into()), "<f4", shape(&[2])),
            Err(CodecError::BadNdArray(_))
        ));
        assert!(matches!(
            arr(Value::Bin(vec![0; 8].into()), "|O", shape(&[1])),
            Err(CodecError::UnsupportedDtype(_))
        ));
        assert!(matches!(
            arr(Value::Bin(vec![0; 8].into()), "<f4", shape(&[-2])),
            Err(CodecError::BadNdArray(_))
        ));
        assert!(matches!(
            arr(Value::Str("x".into()), "<f4", shape(&[1])),
            Err(CodecError::BadNdArray(_))
        ));
        // Big-endian input is swapped to little-endian.
        let be = arr(
            Value::Bin(vec![0x3f, 0x80, 0, 0].into()),
            ">f4",
            shape(&[1]),
        )
        .unwrap();
        assert_eq!(be.as_ndarray().unwrap().to_vec::<f32>().unwrap(), vec![1.0]);
        // str keys are accepted too.
        let v = Value::map([
            ("__ndarray__", Value::Bool(true)),
            ("data", Value::Bin(vec![7].into())),
            ("dtype", Value::Str("|u1".into())),
            ("shape", shape(&[1])),
        ]);
        let d = decode(&encode(&v).unwrap()).unwrap();
        assert_eq!(d.as_ndarray().unwrap().data(), &[7]);
    }

    #[test]
    fn encodes_ndarray_with_bin_keys() {
        let a = NdArray::from_slice(vec![2], &[0.5f32, -1.0]).unwrap();
        let v = Value::map([("observation/state", a.into()), ("prompt", "pick".into())]);
        assert_eq!(encode(&v).unwrap(), unhex(STATE_PROMPT));
    }

    #[test]
    fn roundtrips_large_and_ext() {
        let img = NdArray::new(DType::U8, vec![224, 224, 3], vec![9; 224 * 224 * 3]).unwrap();
        let long: Vec<Value> = (0..70_000).map(Value::Int).collect();
        let v = Value::map([
            ("img", img.into()),
            ("long", Value::Array(long)),
            ("ext", Value::Ext(-1, vec![1, 2, 3, 4])),
            ("ext3", Value::Ext(3, vec![1, 2, 3])),
            ("s", Value::Str("x".repeat(300))),
            ("f", Value::Float(f64::MIN_POSITIVE)),
        ]);
        let bytes = encode(&v).unwrap();
        assert_eq!(decode(&bytes).unwrap(), v);
        // Zero-copy decoding gives the same value, its array sharing the buffer.
        let shared = Bytes::from(bytes);
        let z = decode_bytes(&shared).unwrap();
        assert_eq!(z, v);
        let data = z.get("img").unwrap().as_ndarray().unwrap().data().as_ptr() as usize;
        let range = shared.as_ptr() as usize..shared.as_ptr() as usize + shared.len();
        assert!(range.contains(&data), "array data points into the message");
        let mut buf = BytesMut::new();
        encode_into(&v, &mut buf).unwrap();
        assert_eq!(&buf[..], &shared[..]);
    }

    /// Whatever decodes must encode and decode again to the same value (the
    /// `codec` fuzz target's property): an array whose `shape` is a bare integer,
    /// as deep as the limit allows, re-encodes its shape as a list one level deeper.
    #[test]
    fn deepest_array_with_scalar_shape_round_trips() {
        let nested = |levels: usize| {
            let mut b: Vec<u8> = std::iter::repeat_n(0x91, levels).collect();
            b.push(0x84);
            for (k, v) in [
                (&b"__ndarray__"[..], &[0xc3][..]),
                (b"data", &[0xc4, 1, 7]),
                (b"dtype", &[0xa3, b'|', b'u', b'1']),
                (b"shape", &[0x01]),
            ] {
                b.extend([0xc4, k.len() as u8]);
                b.extend(k);
                b.extend(v);
            }
            b
        };
        for levels in [MAX_DEPTH - 2, MAX_DEPTH - 1] {
            if let Ok(v) = decode(&nested(levels)) {
                let again = decode(&encode(&v).unwrap());
                assert_eq!(
                    again,
                    Ok(v),
                    "decode, encode, decode must give the same value"
                );
            }
        }
        // One level less still decodes: the bound moved by the shape's level only.
        assert!(decode(&nested(MAX_DEPTH - 2)).is_ok());
        assert_eq!(
            decode(&nested(MAX_DEPTH - 1)),
            Err(CodecError::TooDeep(MAX_DEPTH))
        );
    }
}
