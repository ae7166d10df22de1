//! The crate's error: every variant names the file and, where there is one, the line (or Parquet
//! row) and the column, and says what to do about it.

use std::fmt;
use std::io;
use std::path::PathBuf;

use fluxcal_prep::short_number as short;

use crate::read::SkipReport;

/// `std::result::Result` with [`SessionError`].
pub type Result<T> = std::result::Result<T, SessionError>;

impl SessionError {
    /// A write failure, said plainly when the disk is full (the cause's text is all that survives
    /// polars' Parquet writer, so it is what is looked at).
    pub(crate) fn write(file: &std::path::Path, message: String) -> SessionError {
        if is_disk_full(&message) {
            SessionError::DiskFull {
                file: file.to_path_buf(),
            }
        } else {
            SessionError::Write {
                file: file.to_path_buf(),
                message,
            }
        }
    }
}

/// Whether an error's text is the operating system's "no space left" (ENOSPC) or a quota's.
pub(crate) fn is_disk_full(message: &str) -> bool {
    message.contains("No space left on device")
        || message.contains("os error 28")
        || message.contains("Disk quota exceeded")
        || message.contains("os error 122")
}

/// A separator named in words.
fn separator_name(separator: char) -> &'static str {
    match separator {
        ';' => "semicolons (;)",
        '\t' => "tabs",
        '|' => "vertical bars (|)",
        _ => "another character",
    }
}

/// Where in a data file a problem is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Place {
    /// A line of a text file (CSV, XYZ), 1-based, as a text editor shows it.
    Line(u64),
    /// A data row of a Parquet file, 1-based (Parquet has no lines).
    Row(u64),
}

impl Place {
    /// The 1-based line or row number.
    pub fn number(self) -> u64 {
        match self {
            Place::Line(n) | Place::Row(n) => n,
        }
    }
}

impl fmt::Display for Place {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Place::Line(n) => write!(f, "line {n}"),
            Place::Row(n) => write!(f, "row {n}"),
        }
    }
}

/// Why a session, a data file or a session description could not be read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SessionError {
    /// The file does not exist.
    #[error(
        "{}: no such file; check the path (paths in a session file are relative to the session file's directory)",
        file.display()
    )]
    NotFound {
        /// The path as resolved.
        file: PathBuf,
    },
    /// The path names a directory.
    #[error("{}: is a directory; name a .csv, .parquet or .xyz file", file.display())]
    IsDirectory {
        /// The path.
        file: PathBuf,
    },
    /// The path names a pipe (FIFO), socket or device, not a file.
    #[error("{}: not a regular file (a pipe or device); save the data to a file and name that", file.display())]
    NotRegularFile {
        /// The path.
        file: PathBuf,
    },
    /// The file exists but could not be read.
    #[error("{}: cannot read it ({source}); check its permissions", file.display())]
    Unreadable {
        /// The path.
        file: PathBuf,
        /// What the operating system said.
        #[source]
        source: io::Error,
    },
    /// The file is empty (or only blank lines and comments).
    #[error("{}: the file is empty; expected a header of column names, then data rows", file.display())]
    EmptyFile {
        /// The path.
        file: PathBuf,
    },
    /// The file has a header but no data rows.
    #[error("{}: only a header, no data rows", file.display())]
    HeaderOnly {
        /// The path.
        file: PathBuf,
    },
    /// Every data row was dropped (missing values, or malformed rows with `skip_invalid`).
    #[error("{}: no usable rows: every data row was dropped ({skipped})", file.display())]
    NoValidRows {
        /// The path.
        file: PathBuf,
        /// Why the rows were dropped (boxed: it is the largest payload).
        skipped: Box<SkipReport>,
    },
    /// An XYZ file has data before any line of channel names.
    #[error(
        "{}: {at}: data, but no channel names before it; add a header line of names (plain, or after `/`) with one name per field",
        file.display()
    )]
    NoHeader {
        /// The path.
        file: PathBuf,
        /// The first data line.
        at: Place,
    },
    /// A line is too long to be a row of numbers (a binary file, or a missing line break).
    #[error("{}: {at}: a line longer than {limit} bytes; is this a text file with line breaks?", file.display())]
    LineTooLong {
        /// The path.
        file: PathBuf,
        /// The line.
        at: Place,
        /// The longest line accepted, bytes.
        limit: usize,
    },
    /// The header is split by another separator than the comma (a `;`- or tab-separated file).
    #[error(
        "{}: the columns are separated by {}, not commas; save the file with commas as separators",
        file.display(),
        separator_name(*separator)
    )]
    Separator {
        /// The path.
        file: PathBuf,
        /// The separator found (`;`, a tab or `|`).
        separator: char,
    },
    /// A column the session or the command names is not in the file.
    #[error("{}: no column '{column}'{}; the file has: {}", file.display(), near_name(column, available), list_names(available))]
    MissingColumn {
        /// The path.
        file: PathBuf,
        /// The column asked for.
        column: String,
        /// The columns the file has, in file order.
        available: Vec<String>,
    },
    /// The file's header has the asked-for column more than once.
    #[error("{}: the header names column '{column}' {count} times; rename the copies so the name is unique", file.display())]
    AmbiguousColumn {
        /// The path.
        file: PathBuf,
        /// The repeated name.
        column: String,
        /// How many times the header has it.
        count: usize,
    },
    /// The session description uses one data column for two roles.
    #[error(
        "{}: column '{column}' is used twice, as {first} and as {second}; every sensor component needs its own column",
        file.display()
    )]
    DuplicateColumn {
        /// The session description.
        file: PathBuf,
        /// The column used twice.
        column: String,
        /// Its first role, e.g. `sensor P1 x`.
        first: String,
        /// Its second role.
        second: String,
    },
    /// A quoted field that never ends: the record ran to the end of the file.
    #[error(
        "{}: {at}: a quote opened on this line is never closed, so the rest of the file is one field; close or remove the quote",
        file.display()
    )]
    UnclosedQuote {
        /// The path.
        file: PathBuf,
        /// The line the quote opens on.
        at: Place,
    },
    /// A row with more or fewer fields than the header.
    #[error(
        "{}: {at}: {}, but the header has {expected}; fix the row, or skip invalid rows",
        file.display(),
        fluxcal_prep::plural(*found, "field")
    )]
    FieldCount {
        /// The path.
        file: PathBuf,
        /// The row.
        at: Place,
        /// Fields in the header.
        expected: usize,
        /// Fields in this row.
        found: usize,
    },
    /// A field is not a number (or, in a time column, not a date-time either).
    #[error("{}: {at}, column '{column}': '{text}' is not {expected}; fix or remove the row", file.display())]
    Unparsable {
        /// The path.
        file: PathBuf,
        /// The row.
        at: Place,
        /// The column.
        column: String,
        /// The field's text (lossily decoded, cut to 64 characters).
        text: String,
        /// What was expected there.
        expected: &'static str,
    },
    /// A field is `NaN`, infinite or overflows an `f64`.
    #[error("{}: {at}, column '{column}': '{text}' is not a finite number; fix or remove the row", file.display())]
    NonFinite {
        /// The path.
        file: PathBuf,
        /// The row.
        at: Place,
        /// The column.
        column: String,
        /// The field's text.
        text: String,
    },
    /// A field value is finite but beyond ±[`MAX_READING_NT`](fluxcal_model::MAX_READING_NT).
    #[error(
        "{}: {at}, column '{column}': {} nT is not a magnetometer reading (beyond ±1e12 nT); fix or remove the row",
        file.display(), short(*value)
    )]
    OutOfRange {
        /// The path.
        file: PathBuf,
        /// The row.
        at: Place,
        /// The column.
        column: String,
        /// The value read.
        value: f64,
    },
    /// A probe temperature that is not finite or outside −80…+150 °C.
    #[error(
        "{}: {at}, column '{column}': {} °C is not a probe temperature (outside −80…150 °C); check the column's units (°C) or fix the row",
        file.display(), short(*value)
    )]
    TemperatureOutOfRange {
        /// The path.
        file: PathBuf,
        /// The row.
        at: Place,
        /// The column.
        column: String,
        /// The value read.
        value: f64,
    },
    /// The vector time stamps reach outside the temperature logger's record.
    #[error(
        "{}: the temperatures cover t = {} … {} s, but the vector file runs {} … {} s; log the temperatures over the whole session",
        file.display(), short(*start_s), short(*end_s), short(*vector_start_s), short(*vector_end_s)
    )]
    TemperatureSpan {
        /// The temperature logger's file.
        file: PathBuf,
        /// Its first time stamp, s.
        start_s: f64,
        /// Its last time stamp, s.
        end_s: f64,
        /// The first vector time stamp, s.
        vector_start_s: f64,
        /// The last vector time stamp, s.
        vector_end_s: f64,
    },
    /// A total-field (scalar reference) value is zero or negative.
    #[error(
        "{}: {at}, column '{column}': total field {} nT is not positive; a scalar magnetometer reads a positive magnitude",
        file.display(), short(*value)
    )]
    NotPositive {
        /// The path.
        file: PathBuf,
        /// The row.
        at: Place,
        /// The column.
        column: String,
        /// The value read.
        value: f64,
    },
    /// A time stamp equals the one before it.
    #[error(
        "{}: {at}, column '{column}': time {} s repeats the time at {previous_at}; time stamps must be strictly increasing (remove the duplicate row)",
        file.display(), short(*time)
    )]
    DuplicateTime {
        /// The path.
        file: PathBuf,
        /// The repeated row.
        at: Place,
        /// The time column.
        column: String,
        /// The time, s.
        time: f64,
        /// The earlier row with the same time.
        previous_at: Place,
    },
    /// A time stamp is earlier than the one before it.
    #[error(
        "{}: {at}, column '{column}': time {} s is before {} s at {previous_at}; time stamps must be strictly increasing (sort the file by time)",
        file.display(), short(*time), short(*previous_time)
    )]
    TimeNotIncreasing {
        /// The path.
        file: PathBuf,
        /// The row that goes back in time.
        at: Place,
        /// The time column.
        column: String,
        /// Its time, s.
        time: f64,
        /// The row before it.
        previous_at: Place,
        /// The time of the row before, s.
        previous_time: f64,
    },
    /// The session description is not valid RON.
    #[error("{}:{line}:{col}: {message}", file.display())]
    Ron {
        /// The session description.
        file: PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        col: usize,
        /// What the RON parser said.
        message: String,
    },
    /// The session description lacks a required field.
    #[error("{}:{line}:{col}: missing field '{field}'{}; see docs/formats.md for the format", file.display(), within_text(within))]
    SpecMissingField {
        /// The session description.
        file: PathBuf,
        /// 1-based line where the parser noticed.
        line: usize,
        /// 1-based column.
        col: usize,
        /// The missing field.
        field: String,
        /// The struct that lacks it, if known.
        within: Option<String>,
    },
    /// The session description parses but is not usable.
    #[error("{}: {message}", file.display())]
    InvalidSpec {
        /// The session description.
        file: PathBuf,
        /// What is wrong and how to fix it.
        message: String,
    },
    /// The file's extension is not one this crate reads.
    #[error("{}: unsupported file type '{extension}'; use .csv, .parquet or .xyz", file.display())]
    UnsupportedFormat {
        /// The path.
        file: PathBuf,
        /// The extension found (empty when there is none).
        extension: String,
    },
    /// The file is not text (binary bytes, or not UTF-8, where text is expected).
    #[error("{}: {at}: not UTF-8 text (a binary file, or another encoding); save it as UTF-8", file.display())]
    NotText {
        /// The path.
        file: PathBuf,
        /// Where the first bad bytes are.
        at: Place,
    },
    /// A Parquet column has a type this crate cannot read as numbers or times.
    #[error("{}: column '{column}' has type {dtype}; expected {expected}", file.display())]
    UnsupportedColumnType {
        /// The path.
        file: PathBuf,
        /// The column.
        column: String,
        /// Its Parquet/Arrow type.
        dtype: String,
        /// What the column's role accepts.
        expected: &'static str,
    },
    /// The Parquet reader or writer failed (a corrupt or truncated file, an I/O error).
    #[error("{}: Parquet: {message}", file.display())]
    Parquet {
        /// The path.
        file: PathBuf,
        /// What polars said.
        message: String,
    },
    /// The CSV reader failed below the record level (an I/O error while reading).
    #[error("{}: {at}: CSV: {message}", file.display())]
    Csv {
        /// The path.
        file: PathBuf,
        /// Where.
        at: Place,
        /// What the CSV reader said.
        message: String,
    },
    /// The disk (or quota) is full: nothing is wrong with the data.
    #[error("disk full writing {}: free space and run again", file.display())]
    DiskFull {
        /// The file being written.
        file: PathBuf,
    },
    /// Writing a file failed.
    #[error("{}: cannot write: {message}", file.display())]
    Write {
        /// The path.
        file: PathBuf,
        /// Why.
        message: String,
    },
    /// The caller's arguments do not make sense (not a problem of any file).
    #[error("invalid request: {message}")]
    InvalidRequest {
        /// What is wrong.
        message: String,
    },
}

/// Names as `'a', 'b', …`, cut after 40 so a 98-channel XYZ header stays readable.
/// ` (did you mean 'X'?)` when a column differs from `column` only in case or blanks.
fn near_name(column: &str, names: &[String]) -> String {
    let key = |s: &str| s.trim().to_lowercase();
    names
        .iter()
        .find(|n| key(n) == key(column))
        .map(|n| format!(" (did you mean '{n}'?)"))
        .unwrap_or_default()
}

fn list_names(names: &[String]) -> String {
    const SHOWN: usize = 40;
    if names.is_empty() {
        return "no columns".to_owned();
    }
    let mut text = names
        .iter()
        .take(SHOWN)
        .map(|n| format!("'{n}'"))
        .collect::<Vec<_>>()
        .join(", ");
    if names.len() > SHOWN {
        text.push_str(&format!(" and {} more", names.len() - SHOWN));
    }
    text
}

fn within_text(within: &Option<String>) -> String {
    within
        .as_ref()
        .map(|w| format!(" in {w}"))
        .unwrap_or_default()
}

/// Field text for a message: lossy UTF-8, at most 64 characters.
pub(crate) fn excerpt(bytes: &[u8]) -> String {
    let text = String::from_utf8_lossy(bytes);
    let mut out: String = text.chars().take(64).collect();
    if text.chars().nth(64).is_some() {
        out.push('…');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn missing_column_lists_at_most_forty_names() {
        let available: Vec<String> = (0..50).map(|i| format!("c{i}")).collect();
        let e = SessionError::MissingColumn {
            file: "a.xyz".into(),
            column: "F".into(),
            available,
        };
        let text = e.to_string();
        assert!(text.contains("a.xyz") && text.contains("'F'") && text.contains("'c39'"));
        assert!(text.contains("and 10 more") && !text.contains("'c40'"));
    }

    #[test]
    fn a_column_that_differs_only_in_case_is_suggested() {
        let e = SessionError::MissingColumn {
            file: "a.xyz".into(),
            column: "fluxa_x".into(),
            available: vec!["TIME".into(), "FLUXA_X".into()],
        };
        assert!(
            e.to_string()
                .contains("no column 'fluxa_x' (did you mean 'FLUXA_X'?); the file has"),
            "{e}"
        );
        let e = SessionError::MissingColumn {
            file: "a.csv".into(),
            column: "F".into(),
            available: vec!["x".into(), "total".into()],
        };
        assert!(!e.to_string().contains("did you mean"), "{e}");
    }

    #[test]
    fn huge_and_tiny_numbers_are_shown_in_exponent_form() {
        assert_eq!(short(1e300), "1e300");
        assert_eq!(short(-2.5e-9), "-2.5e-9");
        assert_eq!(short(49820.25), "49820.25");
        assert_eq!(short(0.0), "0");
        let e = SessionError::TimeNotIncreasing {
            file: "s.csv".into(),
            at: Place::Line(6),
            column: "t".into(),
            time: 2.0,
            previous_at: Place::Line(5),
            previous_time: 1e300,
        };
        assert!(
            e.to_string()
                .contains("time 2 s is before 1e300 s at line 5"),
            "{e}"
        );
    }

    #[test]
    fn excerpt_cuts_long_text() {
        let long = vec![b'a'; 100];
        assert_eq!(excerpt(&long).chars().count(), 65);
        assert_eq!(excerpt(b"1.2x"), "1.2x");
    }
}
