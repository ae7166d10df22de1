//! The fast path for reading a whole CSV file: blocks of lines are parsed on every core and
//! concatenated in file order, so the values are those of the row-by-row reader, whatever the
//! thread count.
//!
//! It takes only plain rows — no quotes, every field a finite number (positive where asked), the
//! header's field count, times strictly increasing. At the first row it cannot take it gives up
//! and the caller reads the file again row by row (`csv.rs`), whose errors and skip counts name
//! the exact line and column: the fast path never decides what is wrong, only that all is right.

use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;

use rayon::prelude::*;

use crate::error::{Result, SessionError};
use crate::read::csv::CsvSource;
use crate::read::rows::{ColumnPlan, ColumnRole};
use crate::read::time::parse_time;
use fluxcal_model::MAX_READING_NT;

/// Bytes read per step; each step's complete lines are split into `PARTS` pieces.
const BLOCK_BYTES: usize = 4 << 20;
/// Pieces per step: more than the cores, so that uneven pieces still balance.
const PARTS: usize = 8;

/// What a header field is for: not read, or the planned column `index` with its role.
#[derive(Clone, Copy)]
enum Slot {
    Unused,
    Column(usize, ColumnRole),
}

/// The file's layout below the header, from the opened row-by-row source.
pub(crate) struct Layout {
    /// One slot per header field.
    slots: Vec<Slot>,
    /// Planned columns.
    width: usize,
    time: Option<usize>,
}

impl Layout {
    fn new(plan: &ColumnPlan, indices: &[usize], header_width: usize) -> Self {
        let mut slots = vec![Slot::Unused; header_width];
        for (i, (&field, &role)) in indices.iter().zip(&plan.roles).enumerate() {
            if let Some(slot) = slots.get_mut(field) {
                *slot = Slot::Column(i, role);
            }
        }
        Layout {
            slots,
            width: plan.roles.len(),
            time: plan.roles.iter().position(|r| *r == ColumnRole::Time),
        }
    }
}

/// The planned columns of a CSV file, or `None` when some row is not plain (read it row by row).
pub(crate) fn read_plain(
    path: &Path,
    source: CsvSource,
    plan: &ColumnPlan,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<Option<Vec<Vec<f64>>>> {
    let (handle, start, indices, header_width, total) = source.into_data_start();
    let layout = Layout::new(plan, &indices, header_width);
    let mut reader = DataReader::new(path, handle, start)?;
    let mut columns: Vec<Vec<f64>> = vec![Vec::new(); layout.width];
    let mut done = start;
    let mut spare = Vec::new();
    // Each piece's values, kept from block to block: fresh buffers of this size come from the
    // system each time and cost a page fault per 4 KiB, as much as the parsing itself.
    let mut parsed: Vec<Vec<Vec<f64>>> = vec![vec![Vec::new(); layout.width]; PARTS];
    let mut current = reader.next_block(Vec::new())?;
    while let Some(block) = current {
        // The next block is read while this one is parsed.
        let (next, plain) = rayon::join(
            || reader.next_block(std::mem::take(&mut spare)),
            || -> bool {
                split_lines(&block)
                    .par_iter()
                    .zip(parsed.par_iter_mut())
                    .map(|(piece, values)| parse_piece(piece, &layout, values))
                    .collect::<Vec<bool>>()
                    .into_iter()
                    .all(|ok| ok)
            },
        );
        if !plain {
            return Ok(None);
        }
        done += block.len() as u64;
        if columns.first().is_some_and(|c| c.capacity() == 0) {
            reserve_for_file(&mut columns, &parsed, block.len(), total);
        }
        for piece in &parsed {
            for (column, values) in columns.iter_mut().zip(piece) {
                column.extend_from_slice(values);
            }
        }
        progress(done, total);
        spare = block;
        current = next?;
    }
    let rows = columns.first().map_or(0, Vec::len);
    let increasing = layout
        .time
        .and_then(|t| columns.get(t))
        .is_none_or(|t| t.windows(2).all(|w| w[0] < w[1]));
    Ok((rows > 0 && increasing).then_some(columns))
}

/// Room for the whole file, estimated from the first block's rows per byte (+2 %), so the
/// columns are not copied as they grow.
fn reserve_for_file(
    columns: &mut [Vec<f64>],
    first: &[Vec<Vec<f64>>],
    block_bytes: usize,
    total: u64,
) {
    let rows: usize = first.iter().map(|p| p.first().map_or(0, Vec::len)).sum();
    if rows == 0 || block_bytes == 0 {
        return;
    }
    let estimate = (total as f64 / block_bytes as f64 * rows as f64 * 1.02) as usize;
    for column in columns {
        column.reserve(estimate.min(1 << 32));
    }
}

/// The data bytes of the file a block at a time, each block ending after a line break (or at
/// the end of the file).
struct DataReader<'a> {
    path: &'a Path,
    handle: File,
    /// The partial line after the last block.
    carry: Vec<u8>,
    at_end: bool,
}

impl<'a> DataReader<'a> {
    fn new(path: &'a Path, mut handle: File, start: u64) -> Result<Self> {
        handle
            .seek(SeekFrom::Start(start))
            .map_err(|source| SessionError::Unreadable {
                file: path.to_path_buf(),
                source,
            })?;
        Ok(DataReader {
            path,
            handle,
            carry: Vec::new(),
            at_end: false,
        })
    }

    /// The next block of whole lines in `buffer` (reused), `None` after the last.
    fn next_block(&mut self, mut buffer: Vec<u8>) -> Result<Option<Vec<u8>>> {
        buffer.clear();
        buffer.reserve(BLOCK_BYTES + self.carry.len());
        buffer.append(&mut self.carry);
        loop {
            if self.at_end {
                return Ok((!buffer.is_empty()).then_some(buffer));
            }
            let read = (&mut self.handle)
                .take(BLOCK_BYTES as u64)
                .read_to_end(&mut buffer)
                .map_err(|source| SessionError::Unreadable {
                    file: self.path.to_path_buf(),
                    source,
                })?;
            self.at_end = read < BLOCK_BYTES;
            if self.at_end {
                continue;
            }
            // A line longer than a block: read on.
            if let Some(last) = memchr::memrchr(b'\n', &buffer) {
                self.carry
                    .extend_from_slice(buffer.get(last + 1..).unwrap_or_default());
                buffer.truncate(last + 1);
                return Ok(Some(buffer));
            }
        }
    }
}

/// `bytes` cut into `PARTS` pieces of about equal size, each ending after a line break.
fn split_lines(bytes: &[u8]) -> Vec<&[u8]> {
    let mut pieces = Vec::with_capacity(PARTS);
    let mut rest = bytes;
    for k in (1..=PARTS).rev() {
        let target = rest.len() / k;
        let cut = if k == 1 {
            rest.len()
        } else {
            rest.get(target..)
                .and_then(|tail| memchr::memchr(b'\n', tail))
                .map_or(rest.len(), |i| target + i + 1)
        };
        let (piece, tail) = rest.split_at(cut.min(rest.len()));
        pieces.push(piece);
        rest = tail;
    }
    pieces
}

/// The planned columns of a piece of whole lines into `columns` (emptied first, one per planned
/// column); `false` at the first row that is not plain.
fn parse_piece(piece: &[u8], layout: &Layout, columns: &mut [Vec<f64>]) -> bool {
    columns.iter_mut().for_each(Vec::clear);
    let mut row = vec![0.0; layout.width];
    let mut pos = 0;
    while let Some(rest) = piece.get(pos..).filter(|r| !r.is_empty()) {
        // Blank lines (a CRLF's '\r' included) are no rows, as in the csv reader.
        let lead = blanks(rest);
        match rest.get(lead) {
            None => break,
            Some(b'\n') => {
                pos += lead + 1;
                continue;
            }
            Some(_) => {}
        }
        let Some(used) = parse_line(rest, layout, &mut row) else {
            return false;
        };
        pos += used;
        for (column, &v) in columns.iter_mut().zip(&row) {
            column.push(v);
        }
    }
    true
}

/// The planned values of the plain line at the start of `text` into `row`, and the bytes it
/// takes with its line break; `None` if it is not plain.
fn parse_line(text: &[u8], layout: &Layout, row: &mut [f64]) -> Option<usize> {
    let mut pos = 0;
    let last = layout.slots.len().checked_sub(1)?;
    for (field, slot) in layout.slots.iter().enumerate() {
        let rest = text.get(pos..)?;
        let used = match *slot {
            Slot::Unused => skip_field(rest)?,
            Slot::Column(i, ColumnRole::Time) => {
                let end = skip_field(rest)?;
                *row.get_mut(i)? = parse_time(rest.get(..end)?).ok()?;
                end
            }
            Slot::Column(i, role) => {
                let (v, end) = number_field(rest)?;
                // Anything unusual goes to the row reader, which names it.
                if !v.is_finite()
                    || (role.is_reading() && v.abs() > MAX_READING_NT)
                    || (role == ColumnRole::Positive && v <= 0.0)
                    || (role == ColumnRole::Temperature && !super::rows::plausible_temperature(v))
                {
                    return None;
                }
                *row.get_mut(i)? = v;
                end
            }
        };
        pos += used;
        // A field ends at a comma, the last one at the line break or the end of the text.
        match text.get(pos) {
            Some(b',') if field < last => pos += 1,
            Some(b'\n') if field == last => return Some(pos + 1),
            None if field == last => return Some(pos),
            // A trailing comma: an empty field after the last, as the row reader allows.
            Some(b',') if field == last => {
                let rest = text.get(pos + 1..)?;
                let lead = blanks(rest);
                return match rest.get(lead) {
                    Some(b'\n') => Some(pos + 1 + lead + 1),
                    None => Some(pos + 1 + lead),
                    _ => None,
                };
            }
            _ => return None,
        }
    }
    None
}

/// ASCII blanks other than the line break at the start of `text` (what `trim_ascii` removes).
fn blanks(text: &[u8]) -> usize {
    text.iter()
        .take_while(|&&b| b != b'\n' && b.is_ascii_whitespace())
        .count()
}

/// A number at the start of `rest`, blanks around it allowed, and the bytes it takes up to the
/// next comma or line break: the value `parse_number` gives the trimmed field, in one pass.
fn number_field(rest: &[u8]) -> Option<(f64, usize)> {
    let lead = blanks(rest);
    let (v, len) = fast_float2::parse_partial::<f64, _>(rest.get(lead..)?).ok()?;
    let after = lead + len;
    Some((v, after + blanks(rest.get(after..)?)))
}

/// Bytes up to the next comma or line break; `None` on a quote (quoted fields are the csv
/// reader's).
fn skip_field(rest: &[u8]) -> Option<usize> {
    let end = memchr::memchr3(b',', b'\n', b'"', rest).unwrap_or(rest.len());
    (rest.get(end) != Some(&b'"')).then_some(end)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn layout(header_width: usize, indices: &[usize], roles: &[ColumnRole]) -> Layout {
        let plan = ColumnPlan {
            names: (0..roles.len()).map(|i| format!("c{i}")).collect(),
            roles: roles.to_vec(),
        };
        Layout::new(&plan, indices, header_width)
    }

    /// `parse_piece` into buffers that already hold values, as they do from the second block on.
    fn parsed(piece: &[u8], layout: &Layout) -> Option<Vec<Vec<f64>>> {
        let mut columns = vec![vec![-1.0; 3]; layout.width];
        parse_piece(piece, layout, &mut columns).then_some(columns)
    }

    #[test]
    fn plain_lines_parse_like_the_row_reader() {
        use ColumnRole::{Number, Positive, Time};
        let l = layout(4, &[3, 1, 0], &[Positive, Number, Time]);
        assert_eq!(
            parsed(
                b"0.5, -2e3 ,skip, 7\r\n\n  \r\n1970-01-01T00:00:01Z,4,\xff,8",
                &l,
            ),
            Some(vec![vec![7.0, 8.0], vec![-2000.0, 4.0], vec![0.5, 1.0]])
        );
    }

    #[test]
    fn anything_unusual_gives_up() {
        use ColumnRole::{Number, Positive};
        let l = layout(2, &[0, 1], &[Number, Positive]);
        for bad in [
            &b"1,2,3"[..],
            b"1",
            b"1,",
            b"1,2,3,",
            b"1,2,,",
            b"\"1\",2",
            b"1,0",
            b"1,-1",
            b"NaN,1",
            b"1,inf",
            b"1e,2",
            b"1 2,3",
            b"x,1",
            b",1",
        ] {
            assert_eq!(parsed(bad, &l), None, "{:?}", String::from_utf8_lossy(bad));
        }
        // A trailing comma is an empty field after the last, not a column.
        assert_eq!(
            parsed(b"1,2,\n3,4, \r\n5,6,", &l),
            Some(vec![vec![1.0, 3.0, 5.0], vec![2.0, 4.0, 6.0]])
        );
        let skipped = layout(2, &[1], &[Number]);
        assert_eq!(parsed(b"a\"b,1", &skipped), None);
        assert_eq!(parsed(b"ab,1", &skipped), Some(vec![vec![1.0]]));
    }

    #[test]
    fn pieces_end_at_line_breaks_and_cover_everything() {
        let text = b"1,2\n3,4\n5,6\n7,8\n9,10\n11";
        let pieces = split_lines(text);
        assert_eq!(pieces.len(), PARTS);
        assert_eq!(pieces.concat(), text.to_vec());
        for (i, piece) in pieces.iter().enumerate() {
            let more_follow = pieces
                .get(i + 1..)
                .is_some_and(|r| r.iter().any(|p| !p.is_empty()));
            assert!(!more_follow || piece.ends_with(b"\n"), "{i}");
        }
    }
}
