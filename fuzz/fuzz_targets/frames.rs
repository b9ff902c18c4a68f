//! `grasp_core::input::FrameReader` over arbitrary bytes, in the format picked by the first
//! byte: never panics, every error names a line, and a native stream that reads writes back
//! with the native writer and reads again to the same frames (`grasp_core::fuzzing::frames`).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| grasp_core::fuzzing::frames(data));
