//! The msgpack / msgpack-numpy codec: decoding never panics, and whatever decodes
//! encodes, and decodes again to the same value (floats compared by bits, so NaN
//! equals itself); the zero-copy decoder agrees with the copying one
//! (`grasp_openpi::fuzzing::codec`).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| grasp_openpi::fuzzing::codec(data));
