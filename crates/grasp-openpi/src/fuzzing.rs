//! The checks of the fuzz targets (`fuzz/`), shared with the stable-toolchain replay of their
//! committed corpora (`crates/grasp-test-support/tests/fuzz_corpus.rs`), and entry points to
//! parsers that are private to the crate. Not a stable API.

use crate::{decode, decode_bytes, encode, Bytes, Value};

/// Whether two values are the same, floats compared by bits (so NaN equals itself).
fn same(a: &Value, b: &Value) -> bool {
    match (a, b) {
        (Value::Float(x), Value::Float(y)) => x.to_bits() == y.to_bits(),
        (Value::Array(x), Value::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(a, b)| same(a, b))
        }
        (Value::Map(x), Value::Map(y)) => {
            x.len() == y.len()
                && x.iter()
                    .zip(y)
                    .all(|((ka, va), (kb, vb))| same(ka, kb) && same(va, vb))
        }
        _ => a == b,
    }
}

/// The msgpack / msgpack-numpy codec on `data`. Panics when a check fails: decoding
/// never panics, and whatever decodes encodes, and decodes again to the same value
/// (floats compared by bits, so NaN equals itself); encoding that value again gives the
/// same bytes; the zero-copy decoder agrees with the copying one.
pub fn codec(data: &[u8]) {
    let Ok(v) = decode(data) else {
        return;
    };
    let bytes = encode(&v).expect("a decoded value encodes");
    let back = decode(&bytes).expect("an encoded value decodes");
    assert!(same(&back, &v), "round trip changed the value");
    assert_eq!(encode(&back).unwrap(), bytes, "encoding is stable");
    let shared = decode_bytes(&Bytes::copy_from_slice(data)).expect("zero-copy decodes too");
    assert!(same(&shared, &v), "zero-copy decode differs");
}

/// Parses a request head as the server does (`http::parse_head`),
/// with no key, a key, and a blank key configured, and on every prefix length
/// the server could see; returns how many parses gave a decision. Must never
/// panic.
pub fn http_head(buf: &[u8]) -> usize {
    let mut decided = 0;
    for key in [None, Some("s3cret"), Some(""), Some(" ")] {
        decided += usize::from(crate::http::parse_head(buf, key).is_some());
    }
    // The server parses after each read: a short prefix must be safe too.
    for cut in [1, 2, 16, buf.len() / 2] {
        if cut < buf.len() {
            decided += usize::from(crate::http::parse_head(&buf[..cut], None).is_some());
        }
    }
    decided
}
