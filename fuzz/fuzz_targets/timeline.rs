//! `grasp_view::Timeline::read` over arbitrary bytes, then the page of what reads: never
//! panics, every line error names a line of the input, and the page's data is whole
//! (`grasp_view::fuzzing::timeline`).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| grasp_view::fuzzing::timeline(data));
