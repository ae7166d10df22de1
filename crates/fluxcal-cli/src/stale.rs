//! The temporaries of a run that was killed (`kill -9`, a power cut) before it could remove them:
//! `.fluxcal-<pid>-<random>.tmp` files (an output being written) and `.fluxcal-staging-<pid>-<random>`
//! directories (a report or simulated session being staged). A later run writing into the same
//! directory removes them, safely: only names of exactly this form, and only when the process
//! `<pid>` no longer exists (a live process, or one we cannot signal, keeps its files).

use std::path::Path;

/// The prefix of this process's staging directories.
pub fn staging_prefix() -> String {
    format!(".fluxcal-staging-{}-", std::process::id())
}

/// Removes the stale temporaries in `dir` (see the module doc); returns how many were removed.
/// Errors (unreadable directory, a file that vanished) are ignored: cleaning is a courtesy.
pub fn remove_stale(dir: &Path) -> usize {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    let mut removed = 0;
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(name) = name.to_str() else { continue };
        let Ok(kind) = entry.file_type() else {
            continue;
        };
        let path = entry.path();
        let ok = match owner(name) {
            Some((pid, Kind::File)) if kind.is_file() && is_dead(pid) => {
                std::fs::remove_file(&path).is_ok()
            }
            Some((pid, Kind::Staging)) if kind.is_dir() && is_dead(pid) => {
                std::fs::remove_dir_all(&path).is_ok()
            }
            _ => false,
        };
        removed += usize::from(ok);
    }
    removed
}

#[derive(Debug, PartialEq)]
enum Kind {
    File,
    Staging,
}

/// The owning pid of one of our temporary names, or `None` for any other name.
fn owner(name: &str) -> Option<(u32, Kind)> {
    let (rest, kind) = match name.strip_prefix(".fluxcal-staging-") {
        Some(rest) => (rest, Kind::Staging),
        None => (
            name.strip_prefix(".fluxcal-")?.strip_suffix(".tmp")?,
            Kind::File,
        ),
    };
    let (pid, random) = rest.split_once('-')?;
    let plausible = !pid.is_empty()
        && pid.bytes().all(|b| b.is_ascii_digit())
        && !random.is_empty()
        && random.bytes().all(|b| b.is_ascii_alphanumeric());
    if !plausible {
        return None;
    }
    Some((pid.parse().ok()?, kind))
}

/// Whether no process `pid` exists. Our own pid and anything we cannot tell count as alive.
fn is_dead(pid: u32) -> bool {
    if pid == std::process::id() || pid == 0 {
        return false;
    }
    #[cfg(unix)]
    {
        let Ok(pid) = libc::pid_t::try_from(pid) else {
            return false;
        };
        // SAFETY: signal 0 only checks for existence and permission; nothing is sent.
        let r = unsafe { libc::kill(pid, 0) };
        r != 0 && std::io::Error::last_os_error().raw_os_error() == Some(libc::ESRCH)
    }
    #[cfg(not(unix))]
    {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_our_names_are_recognised() {
        assert_eq!(owner(".fluxcal-123-aB9xYz.tmp"), Some((123, Kind::File)));
        assert_eq!(
            owner(".fluxcal-staging-77-Q1w2e3"),
            Some((77, Kind::Staging))
        );
        for other in [
            ".fluxcal-aB9xYz.tmp",
            ".fluxcal-123-.tmp",
            ".fluxcal-123-ab.tmp.bak",
            ".fluxcal-12a-ab.tmp",
            ".fluxcal-staging-",
            ".fluxcal-staging-x-1",
            "fluxcal-123-ab.tmp",
            "cal.json",
            ".fluxcal-123-a/b.tmp",
        ] {
            assert_eq!(owner(other), None, "{other}");
        }
    }

    #[test]
    fn our_own_process_is_alive() {
        assert!(!is_dead(std::process::id()));
        assert!(!is_dead(0));
    }
}
