//! A msgpack request's frames read by `grasp_serve::FrameParser` (the `&Value`
//! deserializer into grasp-core's record and builder, a closed vocabulary) against the
//! JSON-text path it replaced, on arbitrary bytes (`grasp_serve::fuzzing::served_frames`).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| grasp_serve::fuzzing::served_frames(data));
