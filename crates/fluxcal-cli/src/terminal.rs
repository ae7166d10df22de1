//! Standard output and standard error that never panic. `println!` panics when its stream cannot
//! be written (`> /dev/full`, a closed descriptor); [`say!`] and [`tell!`] record the first failure
//! instead. A command prints its summary before its outputs take their names and calls
//! [`printed`] just before the renames: a summary that could not be printed then stops the run
//! with nothing written, like any other error.

use std::fmt;
use std::io::Write;
use std::sync::Mutex;

/// The first failure of standard output, if any.
static STDOUT_FAILURE: Mutex<Option<std::io::ErrorKind>> = Mutex::new(None);
/// Whether standard error failed (warnings were lost).
static STDERR_FAILED: Mutex<bool> = Mutex::new(false);

/// Prints a line on standard output (see the module doc).
macro_rules! say {
    ($($arg:tt)*) => {
        $crate::terminal::out(format_args!($($arg)*), true)
    };
}

/// Prints on standard output without ending the line.
macro_rules! say_part {
    ($($arg:tt)*) => {
        $crate::terminal::out(format_args!($($arg)*), false)
    };
}

/// Prints a line on standard error (warnings, errors); a failure is only recorded.
macro_rules! tell {
    ($($arg:tt)*) => {
        $crate::terminal::err(format_args!($($arg)*))
    };
}

pub(crate) use {say, say_part, tell};

/// Writes `args` (and a newline when `line`) on standard output unless it failed before.
pub fn out(args: fmt::Arguments<'_>, line: bool) {
    let mut failure = STDOUT_FAILURE.lock().unwrap_or_else(|p| p.into_inner());
    if failure.is_some() {
        return;
    }
    let mut stdout = std::io::stdout().lock();
    let written = stdout.write_fmt(args).and_then(|()| {
        if line {
            stdout.write_all(b"\n")
        } else {
            Ok(())
        }
    });
    if let Err(e) = written {
        *failure = Some(e.kind());
    }
}

/// Writes a line on standard error; a failure is recorded (and the exit status says so).
pub fn err(args: fmt::Arguments<'_>) {
    let mut stderr = std::io::stderr().lock();
    if stderr
        .write_fmt(args)
        .and_then(|()| stderr.write_all(b"\n"))
        .is_err()
    {
        *STDERR_FAILED.lock().unwrap_or_else(|p| p.into_inner()) = true;
    }
}

/// Flushes standard output and fails if anything printed so far did not reach it; call it just
/// before the outputs take their names, so a run whose summary is lost writes nothing.
pub fn printed() -> anyhow::Result<()> {
    let flushed = std::io::stdout().lock().flush();
    let mut failure = STDOUT_FAILURE.lock().unwrap_or_else(|p| p.into_inner());
    if let Err(e) = flushed
        && failure.is_none()
    {
        *failure = Some(e.kind());
    }
    match *failure {
        None => Ok(()),
        Some(kind) => anyhow::bail!(
            "cannot print the summary on standard output ({}); nothing was written: \
             redirect it to a file or a pipe that takes it",
            crate::os_words::kind_phrase(kind)
        ),
    }
}

/// After a run that succeeded: what failed on standard output or error after the outputs were
/// written, if anything.
pub fn late_failure() -> Option<String> {
    let _ = std::io::stdout().lock().flush();
    if let Some(kind) = *STDOUT_FAILURE.lock().unwrap_or_else(|p| p.into_inner()) {
        return Some(format!(
            "error: cannot print on standard output ({}); the outputs were written",
            crate::os_words::kind_phrase(kind)
        ));
    }
    STDERR_FAILED
        .lock()
        .map(|f| *f)
        .unwrap_or(true)
        .then(|| "error: cannot print on standard error; warnings were lost".to_string())
}
