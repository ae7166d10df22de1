//! Operating-system errors in the user's words: `No such file or directory (os error 2)` becomes
//! `no such file`, with what to do, wherever it appears in an error's chain.

use std::io::ErrorKind;

/// What an OS error kind means to the user, with the fix where there is one.
pub fn kind_words(kind: ErrorKind) -> &'static str {
    match kind {
        ErrorKind::NotFound => "no such file or directory: check the path",
        ErrorKind::PermissionDenied => "permission denied: check the file's permissions",
        ErrorKind::IsADirectory => "it is a directory: name a file",
        ErrorKind::NotADirectory => "a part of the path is a file, not a directory",
        ErrorKind::AlreadyExists => "it exists already",
        ErrorKind::StorageFull => "the disk is full: free space and run again",
        ErrorKind::QuotaExceeded => "the disk quota is exceeded: free space and run again",
        ErrorKind::ReadOnlyFilesystem => "the file system is read-only: name a writable place",
        ErrorKind::FileTooLarge => "the file is too large for its file system",
        ErrorKind::BrokenPipe => "the reader closed the pipe",
        ErrorKind::InvalidData => "the file is not valid text",
        ErrorKind::UnexpectedEof => "the file ends early (truncated?)",
        ErrorKind::Interrupted => "interrupted",
        ErrorKind::CrossesDevices => "it is on another file system",
        ErrorKind::DirectoryNotEmpty => "the directory is not empty",
        ErrorKind::InvalidFilename => "the file name is not valid here",
        ErrorKind::OutOfMemory => "out of memory",
        _ => "the operating system refused it",
    }
}

/// The phrase of [`kind_words`] before its fix: `the disk is full`.
pub fn kind_phrase(kind: ErrorKind) -> &'static str {
    let words = kind_words(kind);
    words.split_once(':').map_or(words, |(phrase, _)| phrase)
}

/// Whether `message` already says what an OS error of `kind` says (in a library's own words),
/// so the OS's text need not follow.
pub fn already_said(kind: ErrorKind, message: &str) -> bool {
    let message = message.to_lowercase();
    let synonyms: &[&str] = match kind {
        ErrorKind::NotFound => &["no such file", "not found", "does not exist"],
        ErrorKind::PermissionDenied => &["permission denied", "not writable", "not readable"],
        ErrorKind::IsADirectory => &["is a directory"],
        ErrorKind::NotADirectory => &["not a directory"],
        ErrorKind::AlreadyExists => &["exists"],
        ErrorKind::StorageFull | ErrorKind::QuotaExceeded => &["disk full", "disk is full"],
        _ => &[],
    };
    synonyms.iter().any(|s| message.contains(s))
}

/// An OS error's text (`… (os error N)`) replaced by [`kind_words`] of its kind; other text is
/// returned unchanged.
pub fn words(io: &std::io::Error) -> Option<&'static str> {
    io.raw_os_error().map(|_| kind_words(io.kind()))
}

/// `message` with every raw OS error text of `err`'s chain (also one a library error copied into
/// its own text) replaced by its words, and any bare `(os error N)` left dropped.
pub fn rewrite(message: &str, err: &anyhow::Error) -> String {
    let mut message = message.to_string();
    for cause in err.chain() {
        if let Some(io) = cause.downcast_ref::<std::io::Error>()
            && let Some(plain) = words(io)
        {
            message = message.replace(&io.to_string(), plain);
        }
    }
    strip_os_error_codes(&message)
}

/// Text such as `Is a directory (os error 21)` that reached a message through a library's own
/// wording (no `io::Error` in the chain to match), rewritten from its code.
fn strip_os_error_codes(message: &str) -> String {
    let mut out = message.to_string();
    while let Some(start) = out.find(" (os error ") {
        let Some(len) = out[start..].find(')') else {
            break;
        };
        let code: Option<i32> = out[start + " (os error ".len()..start + len].parse().ok();
        let plain = code.map(|c| kind_words(std::io::Error::from_raw_os_error(c).kind()));
        // The OS's own text precedes the code: from the last separator before it.
        let text_start = out[..start].rfind([':', '(']).map_or(0, |i| i + 1);
        let replacement = match plain {
            Some(p) => format!(" {p}"),
            None => String::new(),
        };
        let end = start + len + 1;
        if plain.is_some() {
            out.replace_range(text_start..end, &replacement);
        } else {
            out.replace_range(start..end, "");
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn raw_os_errors_become_words() {
        let io = std::io::Error::from_raw_os_error(2);
        let err = anyhow::Error::new(io).context("cannot read a.csv");
        let msg = rewrite(&format!("error: {err}: {}", err.root_cause()), &err);
        assert_eq!(
            msg,
            "error: cannot read a.csv: no such file or directory: check the path"
        );
        let copied = "error: cannot write r/x: Is a directory (os error 21)";
        let err = anyhow::anyhow!("unrelated");
        assert_eq!(
            rewrite(copied, &err),
            "error: cannot write r/x: it is a directory: name a file"
        );
    }
}
