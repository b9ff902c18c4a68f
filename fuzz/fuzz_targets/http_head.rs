//! The HTTP request head parser of the policy server's port (upgrade, /healthz, API key)
//! never panics, whatever the bytes (`grasp_openpi::fuzzing::http_head`).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = grasp_openpi::fuzzing::http_head(data);
});
