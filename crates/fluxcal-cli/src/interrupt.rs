//! SIGINT and SIGTERM (Ctrl-C, `timeout`, a batch system ending the job). While a command writes
//! through a temporary file or a staging directory it holds a [`Graceful`] guard: the first signal
//! then only raises a flag, which the write loop polls ([`check`]) to fail with an "interrupted"
//! error, so the temporary files are removed as on any error. Outside such sections (reading,
//! fitting: nothing is written there) the process ends at once with the conventional status
//! 128 + signal number, saying so on standard error (`error: interrupted by SIGTERM; nothing was
//! written`); a second signal inside a section ends it at once too, naming the temporary it may
//! leave (removed by the next run into the same directory).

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
        write!(
            f,
            "interrupted by {}; the incomplete output was removed, nothing was written",
            signal_name(self.signal)
        )
    }
}

/// The signal's name as `kill -l` spells it.
pub fn signal_name(signal: i32) -> &'static str {
    match signal {
        libc::SIGINT => "SIGINT",
        libc::SIGTERM => "SIGTERM",
        _ => "a signal",
    }
}

/// What the handler writes when it ends the process at once: outside a writing section, nothing
/// was written; on a second signal inside one, a temporary may be left.
fn exit_message(signal: i32, writing: bool) -> &'static [u8] {
    match (signal, writing) {
        (libc::SIGINT, false) => b"error: interrupted by SIGINT; nothing was written\n",
        (libc::SIGTERM, false) => b"error: interrupted by SIGTERM; nothing was written\n",
        (libc::SIGINT, true) => {
            b"error: interrupted twice by SIGINT; stopped at once: a temporary .fluxcal-* file or directory may be left beside the output, and the next run there removes it\n"
        }
        (libc::SIGTERM, true) => {
            b"error: interrupted twice by SIGTERM; stopped at once: a temporary .fluxcal-* file or directory may be left beside the output, and the next run there removes it\n"
        }
        _ => b"error: interrupted by a signal\n",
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

/// Only atomics, `write` and `_exit`, all async-signal-safe.
extern "C" fn on_signal(signal: libc::c_int) {
    let first = SIGNAL
        .compare_exchange(0, signal, Ordering::SeqCst, Ordering::SeqCst)
        .is_ok();
    let writing = GRACEFUL.load(Ordering::SeqCst) > 0;
    if !first || !writing {
        let message = exit_message(signal, writing && !first);
        // SAFETY: `write` and `_exit` are async-signal-safe; the message is a static buffer.
        unsafe {
            libc::write(2, message.as_ptr().cast(), message.len());
            libc::_exit(128 + signal)
        };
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
