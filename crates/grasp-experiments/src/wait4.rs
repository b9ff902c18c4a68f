//! `wait4(2)`: a child's exit status together with its own resource usage, which std's
//! `Child::wait` drops. The crate's only `unsafe`, two libc calls: rustix and nix have no
//! `wait4`, and `getrusage(RUSAGE_CHILDREN)` gives the largest peak of every child waited so
//! far, not the one just waited (the stream driver measures several in one process).

#![allow(unsafe_code)]

/// Waits for the child `pid`, which must not have been waited yet, and returns its raw
/// wait status and its peak resident memory in KiB (`ru_maxrss`).
///
/// # Errors
/// The `wait4` failure, read from `errno` right after the call.
pub(crate) fn wait4(pid: libc::pid_t) -> std::io::Result<(i32, i64)> {
    let mut status = 0;
    // SAFETY: `rusage` is plain integers, for which all zeros is a value.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: `status` and `usage` are live and writable for the call; it writes nothing
    // else.
    let r = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    if r != pid {
        return Err(std::io::Error::last_os_error());
    }
    Ok((status, usage.ru_maxrss))
}
