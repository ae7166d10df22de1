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
use crate::read::rows::{Accumulator, ColumnPlan, ColumnRole, RowProblem, parse_field};
use crate::read::{RowSource, STEP_ROWS, find_columns};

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
        })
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
            if self.offset >= self.rows_total {
                return Ok(false);
            }
            let rows = (max_rows - acc.rows())
                .clamp(1, STEP_ROWS)
                .min(self.rows_total - self.offset);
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

    #[test]
    fn ticks_to_seconds() {
        assert_eq!(epoch_seconds(1_500, 1_000), 1.5);
        assert_eq!(epoch_seconds(-500, 1_000), -0.5);
        assert_eq!(
            epoch_seconds(1_772_366_400_250_000_000, 1_000_000_000),
            1_772_366_400.25
        );
    }
}
