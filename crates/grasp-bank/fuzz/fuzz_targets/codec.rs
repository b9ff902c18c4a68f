//! The msgpack / msgpack-numpy codec: decoding never panics, and whatever decodes
//! encodes, and decodes again to the same value (floats compared by bits, so NaN
//! equals itself); the zero-copy decoder agrees with the copying one.
#![no_main]

use grasp_bank::{decode, decode_bytes, encode, Bytes, Value};
use libfuzzer_sys::fuzz_target;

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

fuzz_target!(|data: &[u8]| {
    let Ok(v) = decode(data) else {
        return;
    };
    let bytes = encode(&v).expect("a decoded value encodes");
    let back = decode(&bytes).expect("an encoded value decodes");
    assert!(same(&back, &v), "round trip changed the value");
    assert_eq!(encode(&back).unwrap(), bytes, "encoding is stable");
    let shared = decode_bytes(&Bytes::copy_from_slice(data)).expect("zero-copy decodes too");
    assert!(same(&shared, &v), "zero-copy decode differs");
});
