//! grasp-plan's PDDL reader on arbitrary text (domain, problem and plan separated by NUL
//! bytes): never panics, diagnostics have positions, a domain prints and reads back equal,
//! and a tightly bounded plan() never panics (`grasp_plan::fuzzing::pddl`).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| grasp_plan::fuzzing::pddl(data));
