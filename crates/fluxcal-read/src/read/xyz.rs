//! The whitespace-separated XYZ layout of airborne survey software (as in MagNav's
//! `Flt1003_sample.xyz`), streamed line by line into one reused buffer.
//!
//! - Lines whose first non-blank character is `/` are comments.
//! - The channel names are either a plain first line that is not all numbers, or — the common
//!   form — a `/` comment before the first data line: the last such comment with as many names as
//!   that line has fields (else the last comment).
//! - `*` is a missing value: a row with `*` in a needed column is dropped and counted.
//! - `LINE n` / `TIE n` marker lines between survey lines are skipped.

use std::collections::VecDeque;
use std::fs::File;
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};

use crate::error::{Place, Result, SessionError};
use crate::read::rows::{Accumulator, RowProblem, parse_field};
use crate::read::time::{FieldError, parse_time};
use crate::read::{RowSource, find_columns};

/// The longest line accepted: an XYZ row of hundreds of channels is a few kilobytes.
const MAX_LINE_BYTES: usize = 16 << 20;
/// Comment lines remembered while looking for the header.
const COMMENTS_KEPT: usize = 16;
const MISSING: &[u8] = b"*";
const UTF8_BOM: &[u8] = b"\xEF\xBB\xBF";

/// What a line is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum LineKind {
    Blank,
    Comment,
    Marker,
    Row,
}

/// One line and the byte ranges of its whitespace-separated fields.
struct LineReader {
    file: PathBuf,
    reader: BufReader<File>,
    line: Vec<u8>,
    spans: Vec<(usize, usize)>,
    line_no: u64,
    bytes_done: u64,
}

impl LineReader {
    /// Reads the next line; `false` at the end of the file.
    fn next_line(&mut self) -> Result<bool> {
        self.line.clear();
        let limit = MAX_LINE_BYTES as u64 + 1;
        let read = (&mut self.reader)
            .take(limit)
            .read_until(b'\n', &mut self.line)
            .map_err(|source| SessionError::Unreadable {
                file: self.file.clone(),
                source,
            })?;
        if read == 0 {
            return Ok(false);
        }
        self.line_no += 1;
        self.bytes_done += read as u64;
        let at = Place::Line(self.line_no);
        if self.line.len() > MAX_LINE_BYTES {
            return Err(SessionError::LineTooLong {
                file: self.file.clone(),
                at,
                limit: MAX_LINE_BYTES,
            });
        }
        if self.line_no == 1 && self.line.starts_with(UTF8_BOM) {
            self.line.drain(..UTF8_BOM.len());
        }
        if self.line.contains(&0) {
            return Err(SessionError::NotText {
                file: self.file.clone(),
                at,
            });
        }
        split_fields(&self.line, &mut self.spans);
        Ok(true)
    }

    fn field(&self, i: usize) -> &[u8] {
        self.spans
            .get(i)
            .and_then(|&(s, e)| self.line.get(s..e))
            .unwrap_or_default()
    }

    fn fields(&self) -> impl Iterator<Item = &[u8]> {
        (0..self.spans.len()).map(|i| self.field(i))
    }

    fn kind(&self) -> LineKind {
        let first = self.field(0);
        if self.spans.is_empty() {
            LineKind::Blank
        } else if first.starts_with(b"/") {
            LineKind::Comment
        } else if self.spans.len() == 2
            && (first.eq_ignore_ascii_case(b"line") || first.eq_ignore_ascii_case(b"tie"))
            && looks_like_value(self.field(1))
        {
            LineKind::Marker
        } else {
            LineKind::Row
        }
    }

    /// The names in a comment line: its fields with the leading `/` removed.
    fn comment_names(&self) -> Vec<String> {
        let mut names: Vec<String> = self
            .fields()
            .map(|f| String::from_utf8_lossy(f).into_owned())
            .collect();
        if let Some(first) = names.first_mut() {
            *first = first.trim_start_matches('/').to_owned();
            if first.is_empty() {
                names.remove(0);
            }
        }
        names
    }
}

pub(crate) struct XyzSource {
    lines: LineReader,
    /// Field index of each planned column.
    indices: Vec<usize>,
    /// Fields per row, from the header.
    width: usize,
    /// The first data line is already in the buffer (read while looking for the header).
    pending_row: bool,
    size: u64,
}

impl XyzSource {
    pub fn open(path: &Path, handle: File, size: u64, wanted: &[String]) -> Result<Self> {
        let file = path.to_path_buf();
        let mut lines = LineReader {
            file: file.clone(),
            reader: BufReader::with_capacity(1 << 16, handle),
            line: Vec::new(),
            spans: Vec::new(),
            line_no: 0,
            bytes_done: 0,
        };
        let mut comments: VecDeque<Vec<String>> = VecDeque::new();
        loop {
            if !lines.next_line()? {
                return Err(if comments.is_empty() {
                    SessionError::EmptyFile { file }
                } else {
                    SessionError::HeaderOnly { file }
                });
            }
            match lines.kind() {
                LineKind::Blank | LineKind::Marker => {}
                LineKind::Comment => {
                    let names = lines.comment_names();
                    if !names.is_empty() {
                        if comments.len() == COMMENTS_KEPT {
                            comments.pop_front();
                        }
                        comments.push_back(names);
                    }
                }
                LineKind::Row => break,
            }
        }
        let at = Place::Line(lines.line_no);
        let (header, pending_row) = if lines.fields().all(looks_like_value) {
            let fields = lines.spans.len();
            let header = comments
                .iter()
                .rev()
                .find(|names| names.len() == fields)
                .or(comments.back());
            (
                header.cloned().ok_or_else(|| SessionError::NoHeader {
                    file: file.clone(),
                    at,
                })?,
                true,
            )
        } else {
            let names: std::result::Result<Vec<String>, _> = lines
                .fields()
                .map(|f| std::str::from_utf8(f).map(str::to_owned))
                .collect();
            (
                names.map_err(|_| SessionError::NotText {
                    file: file.clone(),
                    at,
                })?,
                false,
            )
        };
        let indices = find_columns(path, &header, wanted)?;
        Ok(XyzSource {
            lines,
            indices,
            width: header.len(),
            pending_row,
            size,
        })
    }
}

impl RowSource for XyzSource {
    fn fill(&mut self, acc: &mut Accumulator, max_rows: usize) -> Result<bool> {
        while acc.rows() < max_rows {
            if self.pending_row {
                self.pending_row = false;
            } else if !self.lines.next_line()? {
                return Ok(false);
            }
            if self.lines.kind() != LineKind::Row {
                continue;
            }
            let at = Place::Line(self.lines.line_no);
            let found = self.lines.spans.len();
            if found != self.width {
                acc.push_bad_row(
                    at,
                    RowProblem::FieldCount {
                        expected: self.width,
                        found,
                    },
                )?;
                continue;
            }
            let (lines, indices) = (&self.lines, &self.indices);
            acc.push_row(at, |i, role| {
                let field = indices.get(i).map_or(&[][..], |&c| lines.field(c));
                if field == MISSING {
                    Err(RowProblem::Missing)
                } else {
                    parse_field(role, i, field)
                }
            })?;
        }
        Ok(true)
    }

    fn bytes_done(&self) -> u64 {
        self.lines.bytes_done
    }

    fn bytes_total(&self) -> u64 {
        self.size
    }
}

/// A number, a date-time or the missing marker: what a data field may be (a name may not).
fn looks_like_value(field: &[u8]) -> bool {
    field == MISSING || parse_time(field) != Err(FieldError::Unparsable)
}

/// Byte ranges of the ASCII-whitespace-separated fields of `line`.
fn split_fields(line: &[u8], spans: &mut Vec<(usize, usize)>) {
    spans.clear();
    let mut start = None;
    for (i, b) in line.iter().enumerate() {
        match (b.is_ascii_whitespace(), start) {
            (true, Some(s)) => {
                spans.push((s, i));
                start = None;
            }
            (false, None) => start = Some(i),
            _ => {}
        }
    }
    if let Some(s) = start {
        spans.push((s, line.len()));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_split_on_any_blank() {
        let mut spans = Vec::new();
        split_fields(b"  1.0\t2 *\r\n", &mut spans);
        assert_eq!(spans, vec![(2, 5), (6, 7), (8, 9)]);
        split_fields(b"", &mut spans);
        assert!(spans.is_empty());
        split_fields(b"a", &mut spans);
        assert_eq!(spans, vec![(0, 1)]);
    }

    #[test]
    fn values_and_names() {
        assert!(looks_like_value(b"-5.009"));
        assert!(looks_like_value(b"*"));
        assert!(looks_like_value(b"2020-06-29T13:50:20"));
        assert!(!looks_like_value(b"FLUXA_X"));
        assert!(!looks_like_value(b"UTM-X"));
    }
}
