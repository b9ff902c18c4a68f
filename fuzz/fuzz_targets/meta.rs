//! A model's metadata names (REACT `obj_classes` / `rel_classes`, Ultralytics `names`)
//! over arbitrary bytes: never panics, errors name the key, labels agree with names
//! (`grasp_perceive::fuzzing::meta`).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| grasp_perceive::fuzzing::meta(data));
