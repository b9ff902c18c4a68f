//! Ctrl-C in long calls made with the GIL released. Python runs its signal handlers on
//! the main thread, between bytecodes or when C code calls `PyErr_CheckSignals`
//! ([`Python::check_signals`]); work that holds no GIL must ask for it:
//!
//! * [`interruptible`]: a search on a thread of its own, stopped through its
//!   [`Cancel`] flag when a handler raises (`grasp.plan`);
//! * [`SignalRead`], [`open`]: a file read (or opened) by a blocking system call, which a
//!   signal interrupts with `EINTR` (Python installs its handlers without `SA_RESTART`):
//!   there the handlers run, and an exception they raise ends the read
//!   (`grasp.learn(path)`, on a FIFO that stays quiet).

use grasp_plan::Cancel;
use pyo3::exceptions::{PyOSError, PyRuntimeError};
use pyo3::prelude::*;
use std::fs::File;
use std::io::{self, Read};
use std::path::Path;
use std::sync::{mpsc, Mutex};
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

/// The exception a signal handler raised during a read, kept for the caller: the reader
/// between sees an I/O error and stops.
pub(crate) type Raised = Mutex<Option<PyErr>>;

/// Runs Python's signal handlers (the GIL taken for it); an exception one raises is kept
/// in `raised` and comes back as an I/O error that ends the read.
fn check(raised: &Raised) -> io::Result<()> {
    match Python::attach(|py| py.check_signals()) {
        Ok(()) => Ok(()),
        Err(e) => {
            *raised
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner) = Some(e);
            Err(io::Error::other("interrupted by a signal"))
        }
    }
}

/// A reader whose interrupted reads run Python's signal handlers first: the read is
/// retried (by the caller, as `BufRead` users retry `Interrupted`) unless a handler
/// raised, which ends it with an error ([`Raised`] keeps the exception).
pub(crate) struct SignalRead<'a, R> {
    inner: R,
    raised: &'a Raised,
}

impl<'a, R> SignalRead<'a, R> {
    /// `inner`, its raised exceptions kept in `raised`.
    pub(crate) fn new(inner: R, raised: &'a Raised) -> Self {
        Self { inner, raised }
    }
}

impl<R: Read> Read for SignalRead<'_, R> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        match self.inner.read(buf) {
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {
                check(self.raised)?;
                Err(e)
            }
            r => r,
        }
    }
}

/// Opens `path` for reading. On Unix, an open interrupted by a signal (a FIFO waits in
/// `open` for its writer) runs Python's signal handlers and is tried again unless one
/// raised ([`Raised`] keeps the exception); `File::open` would retry by itself.
///
/// # Errors
///
/// Those of `open(2)`, or the error of [`check`] when a handler raised.
#[cfg(unix)]
pub(crate) fn open(path: &Path, raised: &Raised) -> io::Result<File> {
    use rustix::fs::{Mode, OFlags};
    loop {
        match rustix::fs::open(path, OFlags::RDONLY | OFlags::CLOEXEC, Mode::empty()) {
            Ok(fd) => return Ok(File::from(fd)),
            Err(rustix::io::Errno::INTR) => {}
            Err(e) => return Err(e.into()),
        }
        check(raised)?;
    }
}

/// Opens `path` for reading (`File::open`).
///
/// # Errors
///
/// Those of `File::open`.
#[cfg(not(unix))]
pub(crate) fn open(path: &Path, _raised: &Raised) -> io::Result<File> {
    File::open(path)
}
