//! CSV rows with the csv crate: one reused `ByteRecord`, fields parsed in place, only the
//! planned columns looked at.

use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use csv::{ByteRecord, Reader, ReaderBuilder, Terminator};

use crate::error::{Place, Result, SessionError};
use crate::read::rows::{Accumulator, RowProblem, parse_field};
use crate::read::{RowSource, find_columns};

/// How much of the start of a file is checked for NUL bytes, the mark of a binary file.
const SNIFF_BYTES: usize = 8192;
const UTF8_BOM: &[u8] = b"\xEF\xBB\xBF";

pub(crate) struct CsvSource {
    file: PathBuf,
    reader: Reader<File>,
    record: ByteRecord,
    /// Field index of each planned column.
    indices: Vec<usize>,
    /// Fields in the header: every row must have as many.
    width: usize,
    size: u64,
    ends_with_newline: bool,
}

impl CsvSource {
    pub fn open(path: &Path, mut handle: File, size: u64, wanted: &[String]) -> Result<Self> {
        let file = path.to_path_buf();
        refuse_binary(path, &mut handle)?;
        let ends_with_newline = last_byte(path, &mut handle)? == Some(b'\n');
        // Records end at '\n' only: the csv crate's own line count lags on CRLF and blank lines,
        // so lines are counted from the reader's position after each record (see `line_of`),
        // and a CRLF's '\r' is trimmed off the last field like any blank.
        let reader = ReaderBuilder::new()
            .has_headers(false)
            .flexible(true)
            .terminator(Terminator::Any(b'\n'))
            .buffer_capacity(1 << 16)
            .from_reader(handle);
        let mut source = CsvSource {
            file,
            reader,
            record: ByteRecord::new(),
            indices: Vec::new(),
            width: 0,
            size,
            ends_with_newline,
        };
        if !source.next_record()? {
            return Err(SessionError::EmptyFile { file: source.file });
        }
        let names = header_names(path, &source.record, source.line_of_record())?;
        source.indices = find_columns(path, &names, wanted)?;
        source.width = names.len();
        Ok(source)
    }

    /// The file, the byte offset of the first line after the header, the planned columns' field
    /// indices, the header's field count and the file's size: what the bulk reader needs.
    pub(crate) fn into_data_start(self) -> (File, u64, Vec<usize>, usize, u64) {
        let start = self.reader.position().byte();
        (
            self.reader.into_inner(),
            start,
            self.indices,
            self.width,
            self.size,
        )
    }

    /// Reads the next record that is not a blank line; `false` at the end of the file.
    fn next_record(&mut self) -> Result<bool> {
        loop {
            match self.reader.read_byte_record(&mut self.record) {
                Ok(true) => {}
                Ok(false) => return Ok(false),
                Err(e) => return Err(csv_error(&self.file, &e)),
            }
            let blank = self.record.len() == 1
                && self
                    .record
                    .get(0)
                    .is_some_and(|f| f.trim_ascii().is_empty());
            if !blank {
                return Ok(true);
            }
        }
    }

    /// The line the record just read starts on: the reader stands after its final '\n' (or at
    /// the end of a file without one); quoted fields may hold line breaks of their own.
    fn line_of_record(&self) -> Place {
        let after = self.reader.position();
        let at_unterminated_end =
            (after.byte() >= self.size && !self.ends_with_newline) || self.swallowed_the_end();
        let last_line = if at_unterminated_end {
            after.line()
        } else {
            after.line().saturating_sub(1)
        };
        let inner_breaks = self
            .record
            .as_slice()
            .iter()
            .filter(|&&b| b == b'\n')
            .count() as u64;
        Place::Line(last_line.saturating_sub(inner_breaks).max(1))
    }

    /// Whether the record just read ran to the end of the file with the file's last line break
    /// inside a field: an opening quote that is never closed.
    fn swallowed_the_end(&self) -> bool {
        self.reader.position().byte() >= self.size
            && self.ends_with_newline
            && self.record.as_slice().last() == Some(&b'\n')
    }
}

impl RowSource for CsvSource {
    fn fill(&mut self, acc: &mut Accumulator, max_rows: usize) -> Result<bool> {
        while acc.rows() < max_rows {
            if !self.next_record()? {
                return Ok(false);
            }
            let at = self.line_of_record();
            if self.swallowed_the_end() {
                return Err(SessionError::UnclosedQuote {
                    file: self.file.clone(),
                    at,
                });
            }
            // A trailing comma (an empty field after the header's last) is no extra column.
            let trailing_comma = self.record.len() == self.width + 1
                && self
                    .record
                    .get(self.width)
                    .is_some_and(|f| f.trim_ascii().is_empty());
            if self.record.len() != self.width && !trailing_comma {
                let problem = RowProblem::FieldCount {
                    expected: self.width,
                    found: self.record.len(),
                };
                acc.push_bad_row(at, problem)?;
                continue;
            }
            let (record, indices) = (&self.record, &self.indices);
            acc.push_row(at, |i, role| {
                let field = indices
                    .get(i)
                    .and_then(|&c| record.get(c))
                    .unwrap_or_default();
                parse_field(role, i, field)
            })?;
        }
        Ok(true)
    }

    fn bytes_done(&self) -> u64 {
        self.reader.position().byte()
    }

    fn bytes_total(&self) -> u64 {
        self.size
    }
}

/// The file's last byte (to tell whether its last line has a line break).
fn last_byte(path: &Path, handle: &mut File) -> Result<Option<u8>> {
    let unreadable = |source| SessionError::Unreadable {
        file: path.to_path_buf(),
        source,
    };
    let mut byte = [0u8; 1];
    let found = match handle.seek(SeekFrom::End(-1)) {
        Ok(_) => handle.read(&mut byte).map_err(unreadable)? == 1,
        Err(_) => false,
    };
    handle.seek(SeekFrom::Start(0)).map_err(unreadable)?;
    Ok(found.then_some(byte[0]))
}

/// A NUL byte near the start means binary data, not CSV text.
fn refuse_binary(path: &Path, handle: &mut File) -> Result<()> {
    let mut start = Vec::with_capacity(SNIFF_BYTES);
    let unreadable = |source| SessionError::Unreadable {
        file: path.to_path_buf(),
        source,
    };
    handle
        .by_ref()
        .take(SNIFF_BYTES as u64)
        .read_to_end(&mut start)
        .map_err(unreadable)?;
    handle.seek(SeekFrom::Start(0)).map_err(unreadable)?;
    if let Some(nul) = start.iter().position(|&b| b == 0) {
        let line = 1 + start
            .get(..nul)
            .unwrap_or_default()
            .iter()
            .filter(|&&b| b == b'\n')
            .count() as u64;
        return Err(SessionError::NotText {
            file: path.to_path_buf(),
            at: Place::Line(line),
        });
    }
    Ok(())
}

/// Header fields as trimmed, unquoted UTF-8 names, a leading byte-order mark removed.
fn header_names(path: &Path, header: &ByteRecord, at: Place) -> Result<Vec<String>> {
    header
        .iter()
        .enumerate()
        .map(|(i, field)| {
            let field = if i == 0 {
                field.strip_prefix(UTF8_BOM).unwrap_or(field)
            } else {
                field
            };
            std::str::from_utf8(field)
                .map(|s| unquote(s.trim()).to_owned())
                .map_err(|_| SessionError::NotText {
                    file: path.to_path_buf(),
                    at,
                })
        })
        .collect()
}

/// `"name"` → `name`: the csv crate leaves quotes in place when blanks precede them (`a, "b"`).
fn unquote(name: &str) -> &str {
    name.strip_prefix('"')
        .and_then(|n| n.strip_suffix('"'))
        .unwrap_or(name)
}

fn csv_error(path: &Path, error: &csv::Error) -> SessionError {
    let line = error.position().map_or(0, |p| p.line());
    SessionError::Csv {
        file: path.to_path_buf(),
        at: Place::Line(line),
        message: error.to_string(),
    }
}
