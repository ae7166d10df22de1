//! SIGINT and SIGTERM (Ctrl-C, `timeout`, a batch system ending the job). While a command writes
//! through a temporary file or a staging directory it holds a [`Graceful`] guard: the first signal
//! then only raises a flag, which the write loop polls ([`check`]) to fail with an "interrupted"
//! error, so the temporary files are removed as on any error. Outside such sections, or on a
//! second signal, the process ends at once with the conventional status 128 + signal number.

use std::sync::atomic::{AtomicI32, AtomicUsize, Ordering};

/// The first signal received (0 for none).
static SIGNAL: AtomicI32 = AtomicI32::new(0);
/// How many [`Graceful`] guards are alive.
static GRACEFUL: AtomicUsize = AtomicUsize::new(0);

/// A command was stopped by a signal before its output was complete.
#[derive(Debug)]
pub struct Interrupted {
    signal: i32,
}

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let name = match self.signal {
            libc::SIGINT => "SIGINT",
            libc::SIGTERM => "SIGTERM",
            _ => "a signal",
        };
        write!(
            f,
            "interrupted by {name}; the incomplete output was removed"
        )
    }
}

impl std::error::Error for Interrupted {}

/// The signal that interrupted the run, if any.
pub fn signal() -> Option<i32> {
    match SIGNAL.load(Ordering::SeqCst) {
        0 => None,
        s => Some(s),
    }
}

/// Fails with [`Interrupted`] once a signal has arrived.
pub fn check() -> Result<(), Interrupted> {
    match signal() {
        None => Ok(()),
        Some(signal) => Err(Interrupted { signal }),
    }
}

/// While alive, a signal is only recorded, for [`check`] to report.
#[must_use = "the guard acts only while it is alive"]
pub struct Graceful(());

impl Graceful {
    /// Enters a section that polls [`check`].
    pub fn new() -> Graceful {
        GRACEFUL.fetch_add(1, Ordering::SeqCst);
        Graceful(())
    }
}

impl Drop for Graceful {
    fn drop(&mut self) {
        GRACEFUL.fetch_sub(1, Ordering::SeqCst);
    }
}

/// Only atomics and `_exit`, both async-signal-safe.
extern "C" fn on_signal(signal: libc::c_int) {
    let first = SIGNAL
        .compare_exchange(0, signal, Ordering::SeqCst, Ordering::SeqCst)
        .is_ok();
    if !first || GRACEFUL.load(Ordering::SeqCst) == 0 {
        // SAFETY: `_exit` is async-signal-safe and ends the process without running any code.
        unsafe { libc::_exit(128 + signal) };
    }
}

/// Installs the handler for SIGINT and SIGTERM; call once at start-up.
pub fn install() {
    #[cfg(unix)]
    // SAFETY: `on_signal` is async-signal-safe (atomics and `_exit` only); called before any
    // thread exists.
    unsafe {
        let handler = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
        libc::signal(libc::SIGINT, handler);
        libc::signal(libc::SIGTERM, handler);
    }
}
