//! Parquet rows with polars: only the planned columns are projected, and the file is read in
//! row slices (polars 0.55 has no batched reader; a slice decodes only the row groups it
//! overlaps), so memory follows the chunk size, not the file size.

use std::fs::File;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};

use polars::prelude::{
    Column, DataFrame, DataType, FileMetadataRef, ParquetReader, PolarsError, SerReader, TimeUnit,
};

use crate::error::{Place, Result, SessionError};
use crate::read::parquet_checksum::verify_page_checksums;
use crate::read::rows::{Accumulator, ColumnPlan, ColumnRole, RowProblem, parse_field};
use crate::read::{RowSource, STEP_ROWS, find_columns};
use fluxcal_model::MAX_READING_NT;

const NUMERIC: &str = "a numeric column (float or integer)";
const TIME: &str = "seconds (float or integer), a Datetime column, or ISO-8601 strings";

pub(crate) struct ParquetSource {
    file: PathBuf,
    handle: File,
    metadata: FileMetadataRef,
    names: Vec<String>,
    roles: Vec<ColumnRole>,
    rows_total: usize,
    /// Next row to read.
    offset: usize,
    size: u64,
    /// Checked values of rows `offset − (buffer length − buffer_used) .. offset`, column-wise:
    /// one or more whole row groups, handed out a chunk at a time.
    buffer: Vec<Vec<f64>>,
    buffer_used: usize,
    /// Rows before this were found to need the row reader: not decoded for the buffer again.
    rows_path_until: usize,
}

impl ParquetSource {
    pub fn open(path: &Path, mut handle: File, size: u64, plan: &ColumnPlan) -> Result<Self> {
        let file = path.to_path_buf();
        let (metadata, header) = guarded(path, || {
            let clone = handle.try_clone().map_err(PolarsError::from)?;
            let mut reader = ParquetReader::new(clone);
            let schema = reader.schema()?;
            let names: Vec<String> = schema.iter_names().map(|n| n.to_string()).collect();
            Ok((reader.get_metadata()?.clone(), names))
        })?;
        find_columns(path, &header, &plan.names)?;
        verify_page_checksums(path, &handle, &metadata, &plan.names)?;
        // Reading the metadata moved the cursor; each slice re-maps the file anyway.
        let _ = std::io::Seek::rewind(&mut handle);
        Ok(ParquetSource {
            file,
            handle,
            rows_total: metadata.num_rows,
            metadata,
            names: plan.names.clone(),
            roles: plan.roles.clone(),
            offset: 0,
            size,
            buffer: Vec::new(),
            buffer_used: 0,
            rows_path_until: 0,
        })
    }

    fn buffered_rows(&self) -> usize {
        self.buffer.first().map_or(0, Vec::len) - self.buffer_used
    }

    /// Rows from `offset` to the end of its row group, extended by whole groups to at least
    /// `STEP_ROWS` (or to the file's end), so that no row group is decoded twice; `STEP_ROWS`
    /// when the footer's groups do not add up to its row count.
    fn aligned_rows(&self) -> usize {
        let groups = &self.metadata.row_groups;
        let rest = self.rows_total - self.offset;
        if groups.iter().map(|g| g.num_rows()).sum::<usize>() != self.rows_total {
            return STEP_ROWS.min(rest);
        }
        let mut end = 0;
        for group in groups {
            end += group.num_rows();
            if end > self.offset && end - self.offset >= STEP_ROWS {
                break;
            }
        }
        (end.max(self.offset + 1) - self.offset).min(rest)
    }

    /// Decodes `rows` rows from `offset` into the buffer if every value passes the checks (times
    /// after `last_time`); `false`, with nothing consumed, if one does not.
    fn buffer_plain(&mut self, rows: usize, last_time: Option<f64>) -> Result<bool> {
        let frame = self.read_slice(rows)?;
        if frame.height() != rows {
            return Ok(false);
        }
        let mut last_time = last_time.unwrap_or(f64::NEG_INFINITY);
        let mut columns = std::mem::take(&mut self.buffer);
        columns.resize_with(self.names.len(), Vec::new);
        for ((name, &role), out) in self.names.iter().zip(&self.roles).zip(&mut columns) {
            out.clear();
            let column = frame
                .column(name)
                .map_err(|e| polars_error(&self.file, &e))?;
            if !append_plain(column, role, out, &mut last_time) {
                columns.iter_mut().for_each(Vec::clear);
                self.buffer = columns;
                self.buffer_used = 0;
                return Ok(false);
            }
        }
        self.buffer = columns;
        self.buffer_used = 0;
        self.offset += rows;
        Ok(true)
    }

    /// Reads `rows` rows from `offset` and offers them to `acc` one by one: the path that drops
    /// rows with nulls and names a bad value's row.
    fn offer_rows(&mut self, acc: &mut Accumulator, rows: usize) -> Result<()> {
        let frame = self.read_slice(rows)?;
        let mut cells = Vec::with_capacity(self.names.len());
        for (name, &role) in self.names.iter().zip(&self.roles) {
            let column = frame
                .column(name)
                .map_err(|e| polars_error(&self.file, &e))?;
            cells.push(column_cells(&self.file, name, role, column, cells.len())?);
        }
        let first_row = self.offset;
        if frame.height() == 0 {
            // A corrupt footer can promise rows the file does not hold.
            return Err(SessionError::Parquet {
                file: self.file.clone(),
                message: format!(
                    "the file says it has {} rows, but no row from {} on could be read; is it truncated?",
                    self.rows_total,
                    first_row + 1
                ),
            });
        }
        self.offset += frame.height();
        for r in 0..frame.height() {
            let at = Place::Row((first_row + r + 1) as u64);
            acc.push_row(at, |i, _| {
                cells
                    .get_mut(i)
                    .and_then(|c| c.get_mut(r))
                    .map_or(Err(RowProblem::Missing), |cell| {
                        std::mem::replace(cell, Err(RowProblem::Missing))
                    })
            })?;
        }
        Ok(())
    }

    fn read_slice(&self, rows: usize) -> Result<DataFrame> {
        guarded(&self.file, || {
            let clone = self.handle.try_clone().map_err(PolarsError::from)?;
            let mut reader = ParquetReader::new(clone);
            reader.set_metadata(self.metadata.clone());
            reader
                .with_columns(Some(self.names.clone()))
                .with_slice(Some((self.offset, rows)))
                .finish()
        })
    }
}

impl RowSource for ParquetSource {
    fn fill(&mut self, acc: &mut Accumulator, max_rows: usize) -> Result<bool> {
        while acc.rows() < max_rows {
            if self.buffered_rows() > 0 {
                let take = (max_rows - acc.rows()).min(self.buffered_rows());
                let start = self.buffer_used;
                let first_row = self.offset - self.buffered_rows();
                let columns: Vec<&[f64]> = self
                    .buffer
                    .iter()
                    .map(|c| c.get(start..start + take).unwrap_or_default())
                    .collect();
                acc.push_checked_columns(&columns, Place::Row((first_row + take) as u64));
                self.buffer_used += take;
                continue;
            }
            if self.offset >= self.rows_total {
                return Ok(false);
            }
            // Whole row groups, checked column-wise, go through the buffer; a slice with a value
            // the checks refuse is read again in the rows asked for and offered row by row.
            if self.offset >= self.rows_path_until {
                let aligned = self.aligned_rows();
                if self.buffer_plain(aligned, acc.last_time())? {
                    continue;
                }
                self.rows_path_until = self.offset + aligned;
            }
            let rows = (max_rows - acc.rows())
                .clamp(1, STEP_ROWS)
                .min(self.rows_total - self.offset);
            self.offer_rows(acc, rows)?;
        }
        Ok(true)
    }

    fn bytes_done(&self) -> u64 {
        let fraction = if self.rows_total == 0 {
            1.0
        } else {
            self.offset as f64 / self.rows_total as f64
        };
        (self.size as f64 * fraction.min(1.0)) as u64
    }

    fn bytes_total(&self) -> u64 {
        self.size
    }
}

impl ParquetSource {
    /// The whole file's planned columns, read a row group (or several small ones) at a time and
    /// checked column by column, or `None` as soon as a value is one the row reader must see (a
    /// null, a non-finite or out-of-range value, a time out of order, a time held as text), so
    /// that it drops or names the row. The values are the row reader's bit for bit: the same cast
    /// to `f64` and the same conversion of Datetime ticks.
    pub(crate) fn read_plain(
        mut self,
        progress: &mut dyn FnMut(u64, u64),
    ) -> Result<Option<Vec<Vec<f64>>>> {
        if self.rows_total == 0 {
            return Ok(None);
        }
        let mut columns: Vec<Vec<f64>> = self
            .roles
            .iter()
            .map(|_| Vec::with_capacity(self.rows_total))
            .collect();
        let mut last_time = None;
        while self.offset < self.rows_total {
            let rows = self.aligned_rows();
            if !self.buffer_plain(rows, last_time)? {
                return Ok(None);
            }
            for (out, part) in columns.iter_mut().zip(&self.buffer) {
                out.extend_from_slice(part);
            }
            last_time = self.time_index().and_then(|t| columns[t].last().copied());
            progress(self.bytes_done(), self.size);
        }
        Ok(Some(columns))
    }

    fn time_index(&self) -> Option<usize> {
        self.roles.iter().position(|r| *r == ColumnRole::Time)
    }
}

/// Appends one slice of a column to `out` if every value passes its role's checks (times also
/// strictly after `last_time`, which is updated); `false`, with `out` in an unspecified state,
/// when one does not or the type needs the row reader.
fn append_plain(
    column: &Column,
    role: ColumnRole,
    out: &mut Vec<f64>,
    last_time: &mut f64,
) -> bool {
    if column.null_count() > 0 {
        return false;
    }
    let start = out.len();
    match column.dtype() {
        DataType::Datetime(unit, _) if role == ColumnRole::Time => {
            let per_second = match unit {
                TimeUnit::Nanoseconds => 1_000_000_000,
                TimeUnit::Microseconds => 1_000_000,
                TimeUnit::Milliseconds => 1_000,
            };
            let Ok(times) = column.datetime() else {
                return false;
            };
            for array in times.physical().downcast_iter() {
                out.extend(array.values().iter().map(|&v| epoch_seconds(v, per_second)));
            }
        }
        dtype if dtype.is_primitive_numeric() => {
            let Ok(floats) = column.cast(&DataType::Float64) else {
                return false;
            };
            let Ok(floats) = floats.f64() else {
                return false;
            };
            for array in floats.downcast_iter() {
                out.extend_from_slice(array.values());
            }
        }
        // Times as text, and anything else: the row reader parses or refuses them.
        _ => return false,
    }
    let values = &out[start..];
    match role {
        ColumnRole::Number => values.iter().all(|v| v.is_finite()),
        ColumnRole::Reading => values.iter().all(|v| v.abs() <= MAX_READING_NT),
        ColumnRole::Positive => values.iter().all(|&v| v > 0.0 && v <= MAX_READING_NT),
        ColumnRole::Temperature => values
            .iter()
            .all(|&v| super::rows::plausible_temperature(v)),
        ColumnRole::Time => values.iter().all(|&t| {
            let later = t.is_finite() && t > *last_time;
            *last_time = t;
            later
        }),
    }
}

type Cell = std::result::Result<f64, RowProblem>;

/// One column of a slice as checked values: nulls are missing, floats must be finite.
fn column_cells(
    file: &Path,
    name: &str,
    role: ColumnRole,
    column: &Column,
    index: usize,
) -> Result<Vec<Cell>> {
    let unsupported = |expected: &'static str| SessionError::UnsupportedColumnType {
        file: file.to_path_buf(),
        column: name.to_owned(),
        dtype: column.dtype().to_string(),
        expected,
    };
    let dtype = column.dtype();
    if role == ColumnRole::Time {
        if let DataType::Datetime(unit, _) = dtype {
            let per_second = match unit {
                TimeUnit::Nanoseconds => 1_000_000_000,
                TimeUnit::Microseconds => 1_000_000,
                TimeUnit::Milliseconds => 1_000,
            };
            let times = column.datetime().map_err(|e| polars_error(file, &e))?;
            // Physical values are UTC-based whatever the zone label.
            return Ok(times
                .physical()
                .iter()
                .map(|v| {
                    v.map_or(Err(RowProblem::Missing), |v| {
                        Ok(epoch_seconds(v, per_second))
                    })
                })
                .collect());
        }
        if let DataType::String = dtype {
            let texts = column.str().map_err(|e| polars_error(file, &e))?;
            return Ok(texts
                .iter()
                .map(|s| {
                    s.map_or(Err(RowProblem::Missing), |s| {
                        parse_field(role, index, s.as_bytes())
                    })
                })
                .collect());
        }
    }
    if !(dtype.is_primitive_numeric()) {
        return Err(unsupported(if role == ColumnRole::Time {
            TIME
        } else {
            NUMERIC
        }));
    }
    let floats = column
        .cast(&DataType::Float64)
        .map_err(|e| polars_error(file, &e))?;
    let floats = floats.f64().map_err(|e| polars_error(file, &e))?;
    Ok(floats
        .iter()
        .map(|v| match v {
            None => Err(RowProblem::Missing),
            Some(v) if v.is_finite() => Ok(v),
            Some(v) => Err(RowProblem::NonFinite {
                column: index,
                text: v.to_string(),
            }),
        })
        .collect())
}

/// Ticks since the epoch to seconds, splitting whole seconds off first so nothing is lost to
/// the 53-bit mantissa before it must be.
fn epoch_seconds(ticks: i64, per_second: i64) -> f64 {
    ticks.div_euclid(per_second) as f64 + ticks.rem_euclid(per_second) as f64 / per_second as f64
}

/// Runs a polars call, turning its errors — and its panics on corrupt input — into ours.
pub(crate) fn guarded<T>(
    file: &Path,
    call: impl FnOnce() -> std::result::Result<T, PolarsError>,
) -> Result<T> {
    match catch_unwind(AssertUnwindSafe(call)) {
        Ok(Ok(value)) => Ok(value),
        Ok(Err(e)) => Err(polars_error(file, &e)),
        Err(_) => Err(SessionError::Parquet {
            file: file.to_path_buf(),
            message: "the Parquet reader failed on this file; is it a complete, uncorrupted Parquet file?".to_owned(),
        }),
    }
}

fn polars_error(file: &Path, error: &PolarsError) -> SessionError {
    let message = error.to_string();
    if crate::error::is_disk_full(&message) {
        return SessionError::DiskFull {
            file: file.to_path_buf(),
        };
    }
    SessionError::Parquet {
        file: file.to_path_buf(),
        message: error.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::read::SkipReport;

    #[test]
    fn ticks_to_seconds() {
        assert_eq!(epoch_seconds(1_500, 1_000), 1.5);
        assert_eq!(epoch_seconds(-500, 1_000), -0.5);
        assert_eq!(
            epoch_seconds(1_772_366_400_250_000_000, 1_000_000_000),
            1_772_366_400.25
        );
    }

    fn plan() -> ColumnPlan {
        ColumnPlan {
            names: vec!["t".into(), "x".into(), "F".into()],
            roles: vec![ColumnRole::Time, ColumnRole::Reading, ColumnRole::Positive],
        }
    }

    fn source(path: &Path) -> ParquetSource {
        let (file, size) = crate::read::open_data_file(path).unwrap();
        ParquetSource::open(path, file, size, &plan()).unwrap()
    }

    /// Every row offered one by one: the reader as it was before the column-wise paths.
    fn row_by_row(path: &Path) -> Result<(Vec<Vec<f64>>, SkipReport)> {
        let mut source = source(path);
        let mut acc = Accumulator::new(path, plan(), false);
        while source.offset < source.rows_total {
            let rows = 777.min(source.rows_total - source.offset);
            source.offer_rows(&mut acc, rows)?;
        }
        Ok((acc.take_columns(), acc.take_skipped()))
    }

    /// In chunks of `chunk` rows through `fill`, as `vector_chunks` reads.
    fn chunked(path: &Path, chunk: usize) -> Result<(Vec<Vec<f64>>, SkipReport)> {
        let mut source = source(path);
        let mut acc = Accumulator::new(path, plan(), false);
        let mut columns = vec![Vec::new(); 3];
        loop {
            let more = source.fill(&mut acc, chunk)?;
            assert!(acc.rows() <= chunk.max(STEP_ROWS));
            for (all, part) in columns.iter_mut().zip(acc.take_columns()) {
                all.extend(part);
            }
            if !more {
                break;
            }
        }
        Ok((columns, acc.take_skipped()))
    }

    fn write(path: &Path, t: &[f64], x: &[Option<f64>], f: &[f64], group: usize) {
        use polars::prelude::{IntoColumn, NamedFrom, ParquetWriter, Series};
        let columns = vec![
            Series::new("t".into(), t).into_column(),
            Series::new("x".into(), x).into_column(),
            Series::new("F".into(), f).into_column(),
        ];
        let mut frame = DataFrame::new_infer_height(columns).unwrap();
        let file = File::create(path).unwrap();
        ParquetWriter::new(file)
            .with_row_group_size(Some(group))
            .finish(&mut frame)
            .unwrap();
    }

    fn series(n: usize) -> (Vec<f64>, Vec<Option<f64>>, Vec<f64>) {
        let t = (0..n).map(|i| 100.0 + i as f64 * 0.004).collect();
        let x = (0..n).map(|i| Some((i as f64 * 0.7).sin() * 4e4)).collect();
        let f = (0..n).map(|i| 5e4 + (i % 17) as f64 * 1e-3).collect();
        (t, x, f)
    }

    #[test]
    fn the_column_wise_paths_give_the_row_reader_s_values() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("f.parquet");
        let n = 150_001;
        let (t, x, f) = series(n);
        // Row groups smaller and larger than a step, not dividing the rows.
        for group in [10_007, 100_003] {
            write(&path, &t, &x, &f, group);
            let (expected, skipped) = row_by_row(&path).unwrap();
            assert_eq!(expected[0].len(), n);
            assert_eq!(skipped.total(), 0);
            let bulk = source(&path).read_plain(&mut |_, _| {}).unwrap();
            assert_eq!(bulk.as_ref(), Some(&expected), "groups of {group}");
            for chunk in [1, 1000, 65_536, 200_000] {
                let (columns, _) = chunked(&path, chunk).unwrap();
                assert_eq!(columns, expected, "groups of {group}, chunks of {chunk}");
            }
        }
    }

    #[test]
    fn nulls_and_bad_values_go_to_the_row_reader() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("f.parquet");
        let n = 30_000;
        let (t, mut x, mut f) = series(n);
        // A null in the second row group: its row is dropped and counted, the rest kept.
        x[12_345] = None;
        write(&path, &t, &x, &f, 10_000);
        assert_eq!(source(&path).read_plain(&mut |_, _| {}).unwrap(), None);
        let (expected, skipped) = row_by_row(&path).unwrap();
        assert_eq!((expected[0].len(), skipped.total()), (n - 1, 1));
        for chunk in [999, 65_536] {
            let (columns, skipped) = chunked(&path, chunk).unwrap();
            assert_eq!(columns, expected);
            assert_eq!(skipped.total(), 1);
        }
        // A non-positive total field, and a time going back across a group boundary: errors
        // naming the row.
        x[12_345] = Some(1.0);
        f[20_001] = -1.0;
        write(&path, &t, &x, &f, 10_000);
        assert_eq!(source(&path).read_plain(&mut |_, _| {}).unwrap(), None);
        let e = chunked(&path, 65_536).unwrap_err();
        assert!(
            matches!(
                e,
                SessionError::NotPositive {
                    at: Place::Row(20_002),
                    ..
                }
            ),
            "{e}"
        );
        f[20_001] = 1.0;
        let mut t = t;
        t[10_000] = t[9_999];
        write(&path, &t, &x, &f, 10_000);
        assert_eq!(source(&path).read_plain(&mut |_, _| {}).unwrap(), None);
        let e = chunked(&path, 65_536).unwrap_err();
        assert!(
            matches!(
                e,
                SessionError::DuplicateTime {
                    at: Place::Row(10_001),
                    ..
                }
            ),
            "{e}"
        );
    }
}
