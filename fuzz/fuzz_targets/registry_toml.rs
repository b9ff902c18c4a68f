//! The skill registry's TOML reader never panics; for a registry it accepts, the
//! built-in backends read their options without panicking (times that overflow a
//! `Duration` and the like), and each skill's metadata encodes and reads back
//! (`grasp_bank::fuzzing::registry_toml`).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| grasp_bank::fuzzing::registry_toml(data));
