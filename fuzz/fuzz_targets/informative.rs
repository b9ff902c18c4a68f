//! `grasp_perceive::informative::InformativeTable::parse` over arbitrary bytes, then a
//! selection with the table: never panics, errors name a line, the selection keeps the
//! frame's relations only (`grasp_perceive::fuzzing::informative`).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| grasp_perceive::fuzzing::informative(data));
