//! The MOTChallenge det.txt reader over arbitrary bytes: never panics, errors name a line,
//! what parses is finite with w, h >= 0, and the streaming reader agrees with the text parser
//! (`grasp_track::fuzzing::det`).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| grasp_track::fuzzing::det(data));
