//! Ctrl-C in long calls made with the GIL released. Python runs its signal handlers on
//! the main thread, between bytecodes or when C code calls `PyErr_CheckSignals`
//! ([`Python::check_signals`]); work that holds no GIL must ask for it:
//!
//! * [`interruptible`]: a search on a thread of its own, stopped through its
//!   [`Cancel`] flag when a handler raises (`grasp.plan`).

use grasp_plan::Cancel;
use pyo3::exceptions::{PyOSError, PyRuntimeError};
use pyo3::prelude::*;
use std::sync::mpsc;
use std::time::Duration;

/// How often [`interruptible`] looks at Python's signals while it waits.
const SIGNAL_POLL: Duration = Duration::from_millis(50);

/// Runs `work` on a thread of its own, the GIL released, while this thread looks at
/// Python's signals every [`SIGNAL_POLL`]. A handler that raises (Ctrl-C's raises
/// `KeyboardInterrupt`) raises `cancel`, `work` stops at its next check of the flag,
/// and the exception is returned.
///
/// # Errors
///
/// The exception a signal handler raised; `OSError` when the thread cannot start.
pub(crate) fn interruptible<T: Send>(
    py: Python<'_>,
    cancel: &Cancel,
    work: impl FnOnce() -> T + Send,
) -> PyResult<T> {
    std::thread::scope(|s| {
        let (tx, mut rx) = mpsc::channel();
        std::thread::Builder::new()
            .name("grasp-plan".into())
            .stack_size(8 << 20)
            .spawn_scoped(s, move || {
                let _ = tx.send(work());
            })
            .map_err(|e| PyOSError::new_err(format!("starting the planner's thread: {e}")))?;
        loop {
            // The receiver is not `Sync`: it goes into the GIL-free closure and back.
            let (back, got) = py.detach(move || {
                let got = rx.recv_timeout(SIGNAL_POLL);
                (rx, got)
            });
            rx = back;
            match got {
                Ok(r) => return Ok(r),
                Err(mpsc::RecvTimeoutError::Timeout) => {
                    if let Err(e) = py.check_signals() {
                        // `work` stops at its next check; the scope joins it.
                        cancel.cancel();
                        return Err(e);
                    }
                }
                // The thread panicked; the scope re-raises its panic.
                Err(mpsc::RecvTimeoutError::Disconnected) => {
                    return Err(PyRuntimeError::new_err("the planner's thread stopped"))
                }
            }
        }
    })
}
